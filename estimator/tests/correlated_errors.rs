//! The σ correction for correlated measurement errors (issue 12) against a simulation with
//! known truth: simulated jumps whose magnetometer errors are a first-order autoregression
//! (integrated autocorrelation κ known in closed form) instead of white noise, estimated with
//! and without [`Settings::correlated_errors`], and the attitude's error compared with the σ
//! each reports, sample by sample.
//!
//! `cargo test --release -p telemark-estimator --test correlated_errors -- --nocapture`

use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;
use telemark_estimator::estimate::{
    self, HillGeometry, MlEstimate, Phases, Recording, Settings, prepare, simulated_constants,
};
use telemark_estimator::sim::{JumpConfig, Side, SimulatedJump, simulate};
use telemark_estimator::smoother::wrap_angle;
use telemark_models::SkiEuler;

/// The magnetometer's error per axis: `e_k = φ e_{k−1} + w_k`, stationary σ `SIGMA` µT.
const PHI: f64 = 0.97;
const SIGMA: f64 = 1.0;

/// A paper-like jump whose magnetometer error is the autoregression (`phi = 0`: white noise
/// of the same σ), the simulator's own white noise replaced.
fn jump(seed: u64, phi: f64) -> SimulatedJump {
    let mut config = JumpConfig::paper_like(Side::Left, seed);
    config.noise.mag = 0.0;
    let mut jump = simulate(&config).expect("valid config");
    let mut rng = StdRng::seed_from_u64(seed ^ 0xA5A5);
    let drive = Normal::new(0.0, SIGMA * (1.0 - phi * phi).sqrt()).expect("σ > 0");
    let mut e = [0.0; 3];
    for (k, reading) in jump.mag.iter_mut().enumerate() {
        for (i, v) in reading.iter_mut().enumerate() {
            e[i] = if k == 0 {
                SIGMA * Normal::new(0.0, 1.0).expect("σ > 0").sample(&mut rng)
            } else {
                phi * e[i] + drive.sample(&mut rng)
            };
            *v += e[i];
        }
    }
    jump
}

fn estimate(jump: &SimulatedJump, correlated_errors: bool) -> MlEstimate {
    let settings = Settings {
        correlated_errors,
        ..Settings::default()
    };
    let setup = prepare(
        &SkiEuler,
        &Recording::from_simulated(jump),
        &Phases::from_simulated(jump),
        &HillGeometry::from(&jump.config.hill),
        &simulated_constants(jump),
        &settings,
    )
    .expect("prepare");
    estimate::run(&SkiEuler, &setup, &settings).expect("the estimate runs")
}

/// `Σ (error / σ)²` of the three angles over the flight and the landing, where the
/// magnetometer is the only absolute reference of roll and yaw, and the count.
fn squared_ratios(jump: &SimulatedJump, r: &MlEstimate) -> (f64, usize) {
    let mut sum = 0.0;
    let mut count = 0;
    for (k, t) in r.time.iter().enumerate() {
        if *t < jump.phases.takeoff {
            continue;
        }
        for s in 0..3 {
            let error = wrap_angle(r.state(k)[s] - jump.attitude[k][s]);
            sum += (error / r.achievable_std[k * 3 + s]).powi(2);
            count += 1;
        }
    }
    (sum, count)
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn correlated_magnetometer_errors_are_admitted_by_the_corrected_sigma() {
    // Per seed: the AR(1) errors without and with the correction, then white noise with it.
    // The twelve estimates are independent: one per core (each then runs on one thread).
    const PLAIN: usize = 0;
    const CORRECTED: usize = 1;
    const WHITE: usize = 2;
    let cases: Vec<_> = (0..4u64)
        .flat_map(|seed| [PLAIN, CORRECTED, WHITE].map(|kind| (seed, kind)))
        .collect();
    let runs: Vec<_> = cases
        .into_par_iter()
        .map(|(seed, kind)| {
            let j = jump(seed, if kind == WHITE { 0.0 } else { PHI });
            let r = estimate(&j, kind != PLAIN);
            (kind, squared_ratios(&j, &r), r)
        })
        .collect();
    let mut sums = [(0.0, 0); 3];
    let mut kappas = Vec::new();
    for (kind, (s, n), r) in runs {
        sums[kind].0 += s;
        sums[kind].1 += n;
        if kind == CORRECTED {
            let c = r.error_correlation.as_ref().expect("corrected");
            kappas.extend(
                r.noise_layout
                    .parameters
                    .iter()
                    .zip(&c.kappa)
                    .filter(|(p, _)| p.name.starts_with("mag"))
                    .filter_map(|(_, k)| *k),
            );
        }
    }
    let [plain, corrected, white] = sums;
    let rms = |(s, n): (f64, usize)| (s / n as f64).sqrt();
    let exact = (1.0 + PHI) / (1.0 - PHI);
    println!(
        "RMS(error/σ) after take-off: AR(1) φ = {PHI} without the correction {:.2}, with it \
         {:.2}; white noise with it {:.2}; the magnetometer's κ {:?} (closed form of the \
         readings' errors {exact:.0})",
        rms(plain),
        rms(corrected),
        rms(white),
        kappas
            .iter()
            .map(|k| (k * 10.0).round() / 10.0)
            .collect::<Vec<_>>()
    );
    // Measured 3.70, 1.15 and 1.09; κ 49-65 but for one of 179, median 53 (with κ from the
    // innovations alone, before the magnetometer's along its reading: 1.34, median 41).
    assert!(rms(plain) > 2.5, "the white model is overconfident");
    assert!((0.8..1.3).contains(&rms(corrected)));
    assert!((0.7..1.3).contains(&rms(white)));
    kappas.sort_by(f64::total_cmp);
    let median = kappas[kappas.len() / 2];
    assert!(
        (0.7 * exact..1.5 * exact).contains(&median),
        "the magnetometer's κ {median:.0} against the readings' {exact:.0}"
    );
}
