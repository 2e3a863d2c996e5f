//! Noise identification (issue #10) against the achievable limit: simulated jumps with other
//! gyro and magnetometer noise than the paper's, constant and varying by phase, estimated with
//! the default settings (noise estimated), and compared with the smoother run with the TRUE
//! noise and the TRUE parameters (Cramér-Rao σ of all of θ and the achievable attitude σ).
//!
//! `cargo test --release -p telemark-estimator --test noise_identification -- --nocapture`

// θ entries, truths and σ are parallel arrays indexed together.
#![allow(clippy::needless_range_loop)]

use rayon::prelude::*;
use telemark_estimator::estimate::{
    self, HillGeometry, MlEstimate, NoiseTarget, Phases, Recording, Settings, Setup, prepare,
    simulated_constants,
};
use telemark_estimator::lm::CramerRaoSettings;
use telemark_estimator::sim::{Hill, JumpConfig, Side, SimulatedJump, simulate};
use telemark_estimator::smoother::wrap_angle;
use telemark_models::SkiEuler;

/// A sensor's white noise: the gyro's per class (still, track, flight, ground), rad/s, and the
/// magnetometer's, µT.
#[derive(Clone, Copy)]
struct Sensor {
    name: &'static str,
    gyro: [f64; 4],
    mag: f64,
}

const fn constant(name: &'static str, gyro: f64, mag: f64) -> Sensor {
    Sensor {
        name,
        gyro: [gyro; 4],
        mag,
    }
}

const SENSORS: [Sensor; 6] = [
    constant("lowest", 0.002, 0.2),
    constant("quiet", 0.004, 0.4),
    constant("paper", 0.05, 1.0),
    constant("noisy", 0.12, 2.0),
    constant("highest", 0.15, 3.0),
    Sensor {
        name: "vibration",
        gyro: [0.002, 0.06, 0.006, 0.09],
        mag: 0.5,
    },
];

fn hill(i: u64) -> Hill {
    let (gamma, alpha, azimuth) =
        [(35.0, 11.0, 200.0), (37.0, 10.5, 90.0), (33.0, 11.5, 315.0)][(i % 3) as usize];
    Hill {
        gamma: f64::to_radians(gamma),
        alpha: f64::to_radians(alpha),
        azimuth: f64::to_radians(azimuth),
        ..Hill::default()
    }
}

struct Case {
    jump: SimulatedJump,
    setup: Setup,
    sensor: Sensor,
}

impl Case {
    fn new(sensor: Sensor, side: Side, seed: u64) -> Self {
        let mut c = JumpConfig::paper_like(side, seed);
        c.hill = hill(seed);
        c.noise.gyro_by_class = Some(sensor.gyro);
        c.noise.mag = sensor.mag;
        let jump = simulate(&c).expect("valid config");
        let setup = prepare(
            &SkiEuler,
            &Recording::from_simulated(&jump),
            &Phases::from_simulated(&jump),
            &HillGeometry::from(&jump.config.hill),
            &simulated_constants(&jump),
            &Settings::default(),
        )
        .expect("prepare");
        Self {
            jump,
            setup,
            sensor,
        }
    }

    fn estimate(&self) -> MlEstimate {
        estimate::run(&SkiEuler, &self.setup, &Settings::default()).expect("estimate")
    }

    /// True θ: initial attitude, sensor errors, then `ln σ` of the true noise (the pseudo
    /// attitude, exact in the simulator, at the floor of its σ).
    fn truth(&self) -> Vec<f64> {
        let e = &self.jump.errors;
        let mut t = self.jump.attitude[0].to_vec();
        t.extend(e.gyro_bias);
        t.extend(e.mag_bias);
        t.extend(e.mag_scale);
        let layout = &self.setup.noise;
        for (a, p) in layout.parameters.iter().enumerate() {
            let sigma = match &p.target {
                NoiseTarget::Inputs { classes, .. } => self.sensor.gyro[classes[0].index()],
                NoiseTarget::Output { .. } | NoiseTarget::OutputInClasses { .. } => self.sensor.mag,
                NoiseTarget::Pseudo { .. } => self.setup.bounds.lower[layout.first + a].exp(),
            };
            t.push(sigma.ln());
        }
        t
    }
}

/// Median of `v`.
fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The in-run, the flight and after the landing, as sample ranges.
fn segments(jump: &SimulatedJump) -> [(&'static str, Vec<usize>); 3] {
    let p = &jump.phases;
    let select = |f: &dyn Fn(f64) -> bool| -> Vec<usize> {
        (0..jump.time.len()).filter(|&k| f(jump.time[k])).collect()
    };
    [
        ("in-run", select(&|t| t < p.takeoff)),
        ("flight", select(&|t| t >= p.takeoff && t < p.landing)),
        ("after landing", select(&|t| t >= p.landing)),
    ]
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn noise_is_estimated_to_the_achievable_limit_on_any_sensor() {
    let mut worst = [0.0f64; 5];
    let mut ratio_range = (f64::INFINITY, 0.0f64);
    let mut attitude_range = (f64::INFINITY, 0.0f64);
    let mut jumps = 0;
    println!(
        "sensor | side | it | σ / true CR σ (min-max) | median attitude σ / true achievable σ (in-run, flight, after landing) | worst |z| sensor params (true σ) | worst |z| noise | worst att err / achievable σ"
    );
    // The estimates and limits are independent: one per core; checked in order afterwards.
    let cases: Vec<_> = SENSORS
        .iter()
        .enumerate()
        .flat_map(|(i, sensor)| {
            [Side::Left, Side::Right].map(|side| (300 + i as u64, *sensor, side))
        })
        .collect();
    let runs: Vec<_> = cases
        .into_par_iter()
        .map(|(seed, sensor, side)| {
            let case = Case::new(sensor, side, seed);
            let r = case.estimate();
            let truth = case.truth();
            let limit = estimate::limit_at(
                &SkiEuler,
                &case.setup,
                &truth,
                &CramerRaoSettings::default(),
            )
            .expect("limit at the truth");
            (seed, side, case, r, truth, limit)
        })
        .collect();
    for (seed, side, case, r, truth, limit) in runs {
        let sensor = &case.sensor;
        let label = format!("{} {side:?} seed {seed}", sensor.name);
        assert!(r.converged, "{label}: {} {:?}", r.status, r.warnings);
        let true_sigma = &limit.cramer_rao.sigma;
        // Reported σ against the true Cramér-Rao σ.
        let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
        for j in 0..truth.len() {
            let (Some(s), Some(t)) = (r.sigma[j], true_sigma[j]) else {
                continue;
            };
            let q = s / t;
            (lo, hi) = (lo.min(q), hi.max(q));
            assert!(
                (2.0 / 3.0..=1.5).contains(&q),
                "{label} {}: σ {s} vs true Cramér-Rao σ {t}",
                r.names[j]
            );
        }
        ratio_range = (ratio_range.0.min(lo), ratio_range.1.max(hi));
        // Attitude σ against the achievable σ of the true noise, per part of the jump.
        let mut medians = Vec::new();
        for (part, samples) in segments(&case.jump) {
            let q = median(
                samples
                    .iter()
                    .flat_map(|&k| (0..3).map(move |s| (k, s)))
                    .map(|(k, s)| r.achievable_std[k * 3 + s] / limit.achievable_std[k * 3 + s])
                    .collect(),
            );
            attitude_range = (attitude_range.0.min(q), attitude_range.1.max(q));
            assert!(
                (2.0 / 3.0..=1.5).contains(&q),
                "{label} {part}: median attitude σ / true achievable σ {q}"
            );
            medians.push(q);
        }
        // Sensor parameters within 3.5 true σ, noise within 3.5 of its own σ.
        let mut z_sensor: f64 = 0.0;
        for j in 3..12 {
            let z = (r.theta[j] - truth[j]) / true_sigma[j].unwrap();
            z_sensor = z_sensor.max(z.abs());
            assert!(z.abs() <= 3.5, "{label} {}: z = {z}", r.names[j]);
        }
        let mut z_noise: f64 = 0.0;
        for n in r.noise() {
            let Some(s) = r.sigma[n.index] else { continue };
            let z = (r.theta[n.index] - truth[n.index]) / s;
            z_noise = z_noise.max(z.abs());
            assert!(
                z.abs() <= 3.5,
                "{label} {}: σ {} vs true {} (z = {z})",
                n.parameter.name,
                n.sigma,
                truth[n.index].exp()
            );
        }
        // Attitude within 4 achievable σ at every sample.
        let mut att: f64 = 0.0;
        for (k, a) in case.jump.attitude.iter().enumerate() {
            for s in 0..3 {
                let err = wrap_angle(r.state(k)[s] - a[s]).abs();
                att = att.max(err / r.achievable_std[k * 3 + s]);
            }
        }
        assert!(att <= 4.0, "{label}: attitude error {att} achievable σ");
        for (w, v) in worst.iter_mut().zip([lo, hi, z_sensor, z_noise, att]) {
            *w = w.max(v);
        }
        println!(
            "{} | {side:?} | {} | {lo:.2}-{hi:.2} | {:.2}, {:.2}, {:.2} | {z_sensor:.2} | {z_noise:.2} | {att:.2}",
            sensor.name, r.iterations, medians[0], medians[1], medians[2]
        );
        jumps += 1;
    }
    println!(
        "{jumps} jumps: σ / true CR σ in [{:.2}, {:.2}], median attitude σ ratios in [{:.2}, {:.2}], worst |z| sensor {:.2}, noise {:.2}, attitude error {:.2} achievable σ",
        ratio_range.0,
        ratio_range.1,
        attitude_range.0,
        attitude_range.1,
        worst[2],
        worst[3],
        worst[4]
    );
    assert!(jumps >= 12);
}

/// Seeds per noise level. The mean square of 20 unit normal deviates falls outside [0.5, 2]
/// with probability 3.7 %, so over the ~60 entries of three levels a calibrated σ would fail
/// that bar about twice; with 60 seeds each entry misses it with probability 3e-4.
const MONTE_CARLO_SEEDS: u64 = 60;

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn monte_carlo_normalised_errors_have_unit_mean_square_at_three_noise_levels() {
    let mut outside = Vec::new();
    for (gyro, mag) in [(0.004, 0.4), (0.05, 1.0), (0.12, 2.0)] {
        let sensor = constant("mc", gyro, mag);
        let mut z: Vec<Vec<f64>> = Vec::new();
        let mut names = Vec::new();
        let runs: Vec<_> = (0..MONTE_CARLO_SEEDS)
            .into_par_iter()
            .map(|seed| {
                let side = if seed % 2 == 0 {
                    Side::Left
                } else {
                    Side::Right
                };
                let case = Case::new(sensor, side, 400 + seed);
                let r = case.estimate();
                (seed, case.truth(), r)
            })
            .collect();
        for (seed, truth, r) in runs {
            assert!(r.converged, "gyro {gyro} seed {seed}: {}", r.status);
            if z.is_empty() {
                z = vec![Vec::new(); truth.len()];
                names = r.names.clone();
            }
            for (j, t) in truth.iter().enumerate() {
                if let Some(s) = r.sigma[j] {
                    z[j].push((r.theta[j] - t) / s);
                }
            }
        }
        println!(
            "gyro {gyro} rad/s, magnetometer {mag} µT: mean square of (θ̂ − θ)/σ over {MONTE_CARLO_SEEDS} seeds"
        );
        for (name, v) in names.iter().zip(&z) {
            if v.is_empty() {
                println!("  {name:24} at its bound in every run (not estimated)");
                continue;
            }
            let ms = v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64;
            println!("  {name:24} {ms:.2} ({} runs)", v.len());
            // The simulated track is exact, while the pseudo attitude's σ has a conservative
            // floor of 1° (see `estimate::NoiseSettings::pseudo_std`): the initial attitude,
            // which the pseudo attitude pins, is then known better than its σ says (mean
            // squares 0.4-0.9). Its σ must not be too small; being too large is the floor's.
            let initial_attitude = name.starts_with("initial_");
            let within = if initial_attitude {
                ms <= 2.0
            } else {
                (0.5..=2.0).contains(&ms)
            };
            if !within {
                outside.push(format!("gyro {gyro}: {name}: mean square {ms:.2}"));
            }
        }
    }
    assert!(outside.is_empty(), "{}", outside.join("; "));
}
