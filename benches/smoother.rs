//! One extended RTS smoother pass (EKF forward + RTS backward) of the ski model over simulated
//! jumps, per sample: magnetometer everywhere and pseudo attitude on the in-run.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use telemark_estimator::sim::{self, JumpConfig, Side};
use telemark_estimator::smoother::{Measurements, Noise, Problem, Smoother};
use telemark_models::{Model, SkiEuler};

fn pass(c: &mut Criterion) {
    let mut group = c.benchmark_group("smoother pass");
    for (label, ground_static) in [("45 s jump", 15.0), ("10 min recording", 565.0)] {
        let mut config = JumpConfig::paper_like(Side::Left, 3);
        config.jitter = false;
        config.timeline.ground_static = ground_static;
        let jump = sim::simulate(&config).expect("valid simulation");
        let model = SkiEuler;
        let n = jump.time.len();
        let u: Vec<f64> = jump.gyro.iter().flatten().copied().collect();
        let mut z = Measurements::new(n, model.ny());
        for k in 0..n {
            for i in 0..3 {
                z.set(k, 3 + i, jump.mag[k][i]);
            }
            if jump.time[k] < jump.phases.takeoff {
                z.set(k, 0, 0.0);
                z.set(k, 2, 0.0);
            }
            if jump.time[k] < jump.phases.transition_start {
                z.set(k, 1, -config.hill.gamma);
            }
        }
        let noise = Noise {
            p0_diag: vec![1e-9; 3],
            class: Vec::new(),
            input_std: vec![0.05; 3],
            output_std: vec![0.02, 0.02, 0.02, 1.0, 1.0, 1.0],
            input_extra_var: Vec::new(),
        };
        let field = sim::m_in(config.hill.azimuth) * nalgebra::Vector3::from(config.field_ned);
        let p = [0.0; 9];
        let problem = Problem {
            t: &jump.time,
            u: &u,
            z: &z,
            x0: &jump.attitude[0],
            p: &p,
            c: field.as_slice(),
            noise: &noise,
            noise_directions: None,
        };
        let mut smoother = Smoother::new();
        group.throughput(Throughput::Elements(n as u64));
        group.bench_function(label, |b| {
            b.iter(|| {
                smoother.run(&model, &problem).expect("smoother runs");
            })
        });
    }
    group.finish();
}

criterion_group!(benches, pass);
criterion_main!(benches);
