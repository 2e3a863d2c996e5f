//! Issue #6's bar: estimates made with automatically detected phases meet the same bars as with
//! the true phases (issue #3, test 3) — every sensor parameter within 3.5 σ of the truth, and the
//! attitude error within 4× the achievable σ wherever the true phases achieve it — and are
//! practically the same estimates.

use telemark_estimator::detect::{DetectSettings, detect};
use telemark_estimator::estimate::{
    self, HillGeometry, MlEstimate, Phases, Recording, Settings, TrackRest,
};
use telemark_estimator::sim::{self, JumpConfig, Side, SimulatedJump};
use telemark_models::SkiEuler;

fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

/// The worst attitude error over the recording, in units of the achievable σ.
fn worst_error_ratio(r: &MlEstimate, jump: &SimulatedJump) -> f64 {
    let mut worst: f64 = 0.0;
    for (k, att) in jump.attitude.iter().enumerate() {
        let (x, sigma) = (r.state(k), &r.achievable_std[k * 3..k * 3 + 3]);
        for ((estimated, truth), s) in x.iter().zip(att).zip(sigma) {
            worst = worst.max(wrap(estimated - truth).abs() / s);
        }
    }
    worst
}

#[test]
#[cfg_attr(debug_assertions, ignore = "twenty full estimates: run in release")]
fn detected_phases_give_estimates_as_good_as_true_phases() {
    let hills = [(35.0f64, 10.5f64), (37.0, 11.0), (32.0, 9.5)];
    let mut cases = 0;
    for seed in 0..5u64 {
        for side in [Side::Left, Side::Right] {
            let (gamma, alpha) = hills[seed as usize % hills.len()];
            let mut config = JumpConfig::paper_like(side, 500 + seed);
            config.hill.gamma = gamma.to_radians();
            config.hill.alpha = alpha.to_radians();
            let jump = sim::simulate(&config).expect("valid simulation");
            let hill = HillGeometry {
                gamma: config.hill.gamma,
                alpha: config.hill.alpha,
            };
            let detection = detect(
                &jump.time,
                &jump.gyro,
                &jump.accel,
                &jump.mag,
                hill,
                &DetectSettings::default(),
            )
            .expect("a clean simulated jump is detected");
            let recording = Recording::from_simulated(&jump);
            let constants = estimate::simulated_constants(&jump);
            let run = |phases: &Phases| {
                estimate::estimate(
                    &SkiEuler,
                    &recording,
                    phases,
                    &hill,
                    &constants,
                    &Settings::default(),
                )
                .expect("the estimate runs")
            };
            let detected = run(&Phases::from_times(
                &detection.phases,
                TrackRest::WindowEndingAtInrun,
            ));
            let truth_run = run(&Phases::from_simulated(&jump));
            assert!(
                detected.converged,
                "seed {seed} {side:?}: {:?}",
                detected.status
            );
            let e = &jump.errors;
            let truth: Vec<f64> = e
                .gyro_bias
                .iter()
                .chain(&e.mag_bias)
                .chain(&e.mag_scale)
                .copied()
                .collect();
            for (i, t) in truth.iter().enumerate() {
                let j = detected.nx + i;
                let sigma = detected.sigma[j].expect("a Cramér-Rao bound");
                let z = (detected.theta[j] - t) / sigma;
                assert!(
                    z.abs() <= 3.5,
                    "seed {seed} {side:?} {}: z = {z:.2}",
                    detected.names[j]
                );
                let shift = (detected.theta[j] - truth_run.theta[j]) / sigma;
                assert!(
                    shift.abs() < 0.25,
                    "{}: moved by {shift:.2} σ",
                    detected.names[j]
                );
            }
            let (ratio, ratio_truth) = (
                worst_error_ratio(&detected, &jump),
                worst_error_ratio(&truth_run, &jump),
            );
            eprintln!(
                "seed {} {side:?}: worst attitude error {ratio:.2} achievable σ (true phases {ratio_truth:.2})",
                500 + seed
            );
            assert!(
                ratio <= 4.0_f64.max(1.02 * ratio_truth),
                "seed {seed} {side:?}: {ratio:.2} σ with detected phases, {ratio_truth:.2} σ with the true ones"
            );
            cases += 1;
        }
    }
    assert_eq!(cases, 10);
}
