//! The discretisation's accuracy bar: integrating the noise-free, bias-free sampled body rates
//! of simulated jumps at 100 Hz reproduces the true attitude within 0.05° at every sample.

use telemark_estimator::sim::{self, JumpConfig, Noise, Side};
use telemark_estimator::smoother::{Measurements, Noise as SmootherNoise, Problem, Smoother};
use telemark_models::{Model, SkiEuler};

fn worst_error_deg(config: &JumpConfig) -> f64 {
    let jump = sim::simulate(config).expect("valid simulation");
    let model = SkiEuler;
    let n = jump.time.len();
    let u: Vec<f64> = jump.body_rate.iter().flatten().copied().collect();
    let z = Measurements::new(n, model.ny());
    let noise = SmootherNoise {
        p0_diag: vec![1e-12; 3],
        class: Vec::new(),
        input_std: vec![1e-9; 3],
        output_std: vec![1.0; 6],
        input_extra_var: Vec::new(),
    };
    let constants: Vec<f64> = model.constants().iter().map(|c| c.default).collect();
    let problem = Problem {
        t: &jump.time,
        u: &u,
        z: &z,
        x0: &jump.attitude[0],
        p: &[0.0; 9],
        c: &constants,
        noise: &noise,
        noise_directions: None,
    };
    let mut smoother = Smoother::new();
    let estimate = smoother
        .run(&model, &problem)
        .expect("the jump stays clear of ±90° pitch");
    let wrap = |a: f64| {
        (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
    };
    let truth = &jump.attitude;
    (0..n)
        .flat_map(|k| {
            let x = estimate.x_predicted(k);
            (0..3).map(move |i| wrap(x[i] - truth[k][i]).abs())
        })
        .fold(0.0, f64::max)
        .to_degrees()
}

#[test]
fn rk4_integration_of_sampled_rates_reproduces_the_attitude() {
    let mut configs = Vec::new();
    for side in [Side::Left, Side::Right] {
        for seed in [1, 7, 42] {
            let mut c = JumpConfig::paper_like(side, seed);
            c.errors = sim::SensorErrors::default();
            c.noise = Noise {
                gyro: 0.0,
                gyro_by_class: None,
                mag: 0.0,
                accel: 0.0,
                vibration: 0.0,
            };
            configs.push(c);
        }
    }
    for c in &configs {
        let worst = worst_error_deg(c);
        eprintln!(
            "{:?} seed {}: worst attitude error {worst:.5}°",
            c.side, c.seed
        );
        assert!(
            worst < 0.05,
            "worst attitude error {worst}° for {:?} seed {}",
            c.side,
            c.seed
        );
    }
}
