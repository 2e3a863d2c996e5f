//! What the tests of flawed recordings (issue 15) share: a simulated jump, its flawed recording,
//! the estimate and how it compares with the truth at every sample.

#![allow(dead_code, reason = "each test file uses its own part")]

use telemark_estimator::estimate::{
    self, HillGeometry, MlEstimate, Phases, Recording, Settings, Setup,
};
use telemark_estimator::sim::{FlawedJump, JumpConfig, SimulatedJump};
use telemark_models::SkiEuler;

pub fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

/// The estimator's recording of a flawed jump.
pub fn recording_of(flawed: &FlawedJump) -> Recording {
    Recording::from_flawed(flawed)
}

/// The estimation of a flawed recording of `jump` with the true phases, prepared.
pub fn setup_of(jump: &SimulatedJump, flawed: &FlawedJump, settings: &Settings) -> Setup {
    estimate::prepare(
        &SkiEuler,
        &recording_of(flawed),
        &Phases::from_simulated(jump),
        &HillGeometry::from(&jump.config.hill),
        &estimate::simulated_constants(jump),
        settings,
    )
    .expect("prepare")
}

/// Estimates a flawed recording of `jump` with the true phases.
pub fn estimate_flawed(
    jump: &SimulatedJump,
    flawed: &FlawedJump,
    settings: &Settings,
) -> MlEstimate {
    estimate::run(&SkiEuler, &setup_of(jump, flawed, settings), settings)
        .expect("the estimate runs")
}

/// The simulated jump's sample at each sample of the estimate (bridged samples included),
/// matched by time.
pub fn truth_index(jump: &SimulatedJump, r: &MlEstimate) -> Vec<usize> {
    let rate = jump.config.rate;
    r.time
        .iter()
        .map(|t| {
            let k = (t * rate).round() as usize;
            assert!(
                (jump.time[k] - t).abs() < 1e-6 / rate,
                "sample at {t} s is not on the simulated grid"
            );
            k
        })
        .collect()
}

/// Per sample of the estimate, the largest |attitude error| / achievable σ over the three angles.
pub fn error_ratios(jump: &SimulatedJump, r: &MlEstimate) -> Vec<f64> {
    truth_index(jump, r)
        .iter()
        .enumerate()
        .map(|(k, &j)| {
            (0..3)
                .map(|s| {
                    wrap(r.state(k)[s] - jump.attitude[j][s]).abs() / r.achievable_std[k * 3 + s]
                })
                .fold(0.0, f64::max)
        })
        .collect()
}

/// The true sensor parameters in θ's order after the initial states.
pub fn true_parameters(jump: &SimulatedJump) -> Vec<f64> {
    let e = &jump.errors;
    e.gyro_bias
        .iter()
        .chain(&e.mag_bias)
        .chain(&e.mag_scale)
        .copied()
        .collect()
}

/// The largest |θ̂ − θ| / σ over the sensor parameters, with its name (`inf` without a bound).
pub fn worst_parameter_z(jump: &SimulatedJump, r: &MlEstimate) -> (f64, String) {
    let mut worst = (0.0, String::new());
    for (i, t) in true_parameters(jump).iter().enumerate() {
        let j = r.nx + i;
        let z = r.sigma[j].map_or(f64::INFINITY, |s| ((r.theta[j] - t) / s).abs());
        if z > worst.0 {
            worst = (z, r.names[j].clone());
        }
    }
    worst
}

/// A paper-like jump on one of three hills.
pub fn paper_config(side: telemark_estimator::sim::Side, seed: u64) -> JumpConfig {
    let (gamma, alpha, azimuth) =
        [(35.0, 11.0, 200.0), (37.0, 10.5, 90.0), (33.0, 11.5, 315.0)][(seed % 3) as usize];
    let mut c = JumpConfig::paper_like(side, seed);
    c.hill.gamma = f64::to_radians(gamma);
    c.hill.alpha = f64::to_radians(alpha);
    c.hill.azimuth = f64::to_radians(azimuth);
    c
}

/// The achievable limit of a flawed recording (issue #3's definition): the achievable attitude
/// σ of the smoother run at the true θ (the true noise; the pseudo attitude, exact in the
/// simulator, at the floor of its σ), `N × 3` on the bridged time axis.
pub fn achievable_at_truth(
    jump: &SimulatedJump,
    flawed: &FlawedJump,
    settings: &Settings,
) -> Vec<f64> {
    use telemark_estimator::estimate::NoiseTarget;
    let setup = setup_of(jump, flawed, settings);
    let mut theta = jump.attitude[0].to_vec();
    theta.extend(true_parameters(jump));
    let noise = &jump.config.noise;
    for (a, p) in setup.noise.parameters.iter().enumerate() {
        let sigma = match &p.target {
            NoiseTarget::Inputs { classes, .. } => noise.gyro_in(classes[0]),
            NoiseTarget::Output { .. } => noise.mag,
            NoiseTarget::OutputInClasses { .. } => noise.accel,
            NoiseTarget::Pseudo { .. } => setup.bounds.lower[setup.noise.first + a].exp(),
        };
        theta.push(sigma.ln());
    }
    estimate::limit_at(&SkiEuler, &setup, &theta, &Default::default())
        .expect("information at the truth")
        .achievable_std
}

/// Per sample, the largest |attitude error| over `sigma` (`N × 3`) of the three angles.
pub fn error_ratios_against(jump: &SimulatedJump, r: &MlEstimate, sigma: &[f64]) -> Vec<f64> {
    truth_index(jump, r)
        .iter()
        .enumerate()
        .map(|(k, &j)| {
            (0..3)
                .map(|s| wrap(r.state(k)[s] - jump.attitude[j][s]).abs() / sigma[k * 3 + s])
                .fold(0.0, f64::max)
        })
        .collect()
}
