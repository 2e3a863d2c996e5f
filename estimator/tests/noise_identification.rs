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
    self, HillGeometry, Limit, MlEstimate, NoiseTarget, Phases, Recording, Settings, Setup,
    prepare, simulated_constants,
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

/// One simulated jump estimated, with the truth it was simulated from and the smoother's
/// limit at that truth.
struct Run {
    label: String,
    case: Case,
    r: MlEstimate,
    truth: Vec<f64>,
    limit: Limit,
}

impl Run {
    fn new(sensor: Sensor, side: Side, seed: u64) -> Self {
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
        Self {
            label: format!("{} {side:?} seed {seed}", sensor.name),
            case,
            r,
            truth,
            limit,
        }
    }

    /// Reported σ of θ over the true Cramér-Rao σ, each within [2/3, 1.5]: the (min, max).
    fn sigma_ratios(&self) -> (f64, f64) {
        let (r, true_sigma) = (&self.r, &self.limit.cramer_rao.sigma);
        let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
        for j in 0..self.truth.len() {
            let (Some(s), Some(t)) = (r.sigma[j], true_sigma[j]) else {
                continue;
            };
            let q = s / t;
            (lo, hi) = (lo.min(q), hi.max(q));
            assert!(
                (2.0 / 3.0..=1.5).contains(&q),
                "{} {}: σ {s} vs true Cramér-Rao σ {t}",
                self.label,
                r.names[j]
            );
        }
        (lo, hi)
    }

    /// Median attitude σ over the achievable σ of the true noise in each part of the jump,
    /// each within [2/3, 1.5].
    fn attitude_sigma_ratios(&self) -> Vec<f64> {
        let (r, limit) = (&self.r, &self.limit);
        segments(&self.case.jump)
            .into_iter()
            .map(|(part, samples)| {
                let q = median(
                    samples
                        .iter()
                        .flat_map(|&k| (0..3).map(move |s| k * 3 + s))
                        .map(|i| r.achievable_std[i] / limit.achievable_std[i])
                        .collect(),
                );
                assert!(
                    (2.0 / 3.0..=1.5).contains(&q),
                    "{} {part}: median attitude σ / true achievable σ {q}",
                    self.label
                );
                q
            })
            .collect()
    }

    /// The largest |z| of the sensor parameters (in true σ) and of the noise (in its own σ),
    /// each within 3.5.
    fn worst_z(&self) -> (f64, f64) {
        let (r, truth) = (&self.r, &self.truth);
        let mut z_sensor: f64 = 0.0;
        for j in 3..12 {
            let z = (r.theta[j] - truth[j]) / self.limit.cramer_rao.sigma[j].unwrap();
            z_sensor = z_sensor.max(z.abs());
            assert!(z.abs() <= 3.5, "{} {}: z = {z}", self.label, r.names[j]);
        }
        let mut z_noise: f64 = 0.0;
        for n in r.noise() {
            let Some(s) = r.sigma[n.index] else { continue };
            let z = (r.theta[n.index] - truth[n.index]) / s;
            z_noise = z_noise.max(z.abs());
            assert!(
                z.abs() <= 3.5,
                "{} {}: σ {} vs true {} (z = {z})",
                self.label,
                n.parameter.name,
                n.sigma,
                truth[n.index].exp()
            );
        }
        (z_sensor, z_noise)
    }

    /// The largest attitude error over its achievable σ, within 4 at every sample.
    fn worst_attitude_error(&self) -> f64 {
        let r = &self.r;
        let mut att: f64 = 0.0;
        for (k, a) in self.case.jump.attitude.iter().enumerate() {
            for s in 0..3 {
                let err = wrap_angle(r.state(k)[s] - a[s]).abs();
                att = att.max(err / r.achievable_std[k * 3 + s]);
            }
        }
        assert!(
            att <= 4.0,
            "{}: attitude error {att} achievable σ",
            self.label
        );
        att
    }
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn noise_is_estimated_to_the_achievable_limit_on_any_sensor() {
    // The estimates and limits are independent: one per core; checked in order afterwards.
    let cases: Vec<_> = SENSORS
        .iter()
        .enumerate()
        .flat_map(|(i, sensor)| {
            [Side::Left, Side::Right].map(|side| (*sensor, side, 300 + i as u64))
        })
        .collect();
    let runs: Vec<Run> = cases
        .into_par_iter()
        .map(|(sensor, side, seed)| Run::new(sensor, side, seed))
        .collect();
    println!(
        "sensor, side, seed | it | σ / true CR σ (min-max) | median attitude σ / true achievable σ (in-run, flight, after landing) | worst |z| sensor params (true σ) | worst |z| noise | worst att err / achievable σ"
    );
    let mut worst = [0.0f64; 5];
    let mut ratio_range = (f64::INFINITY, 0.0f64);
    let mut attitude_range = (f64::INFINITY, 0.0f64);
    for run in &runs {
        assert!(
            run.r.converged,
            "{}: {} {:?}",
            run.label, run.r.status, run.r.warnings
        );
        let (lo, hi) = run.sigma_ratios();
        ratio_range = (ratio_range.0.min(lo), ratio_range.1.max(hi));
        let medians = run.attitude_sigma_ratios();
        for &q in &medians {
            attitude_range = (attitude_range.0.min(q), attitude_range.1.max(q));
        }
        let (z_sensor, z_noise) = run.worst_z();
        let att = run.worst_attitude_error();
        for (w, v) in worst.iter_mut().zip([lo, hi, z_sensor, z_noise, att]) {
            *w = w.max(v);
        }
        println!(
            "{} | {} | {lo:.2}-{hi:.2} | {:.2}, {:.2}, {:.2} | {z_sensor:.2} | {z_noise:.2} | {att:.2}",
            run.label, run.r.iterations, medians[0], medians[1], medians[2]
        );
    }
    println!(
        "{} jumps: σ / true CR σ in [{:.2}, {:.2}], median attitude σ ratios in [{:.2}, {:.2}], worst |z| sensor {:.2}, noise {:.2}, attitude error {:.2} achievable σ",
        runs.len(),
        ratio_range.0,
        ratio_range.1,
        attitude_range.0,
        attitude_range.1,
        worst[2],
        worst[3],
        worst[4]
    );
    assert!(runs.len() >= 12);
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
