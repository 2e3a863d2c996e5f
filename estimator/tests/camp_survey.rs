//! Issue 15's bar on starts: on simulated paper-like recordings with the camp simulator's
//! error ranges (gyro biases 10-15 °/s, magnetometer biases 20-30 µT, scale errors 5-10 %,
//! random signs), both skis, five hills and fields, no local minimum is reported as converged,
//! at most 1 in 1 000 is not converged after the further starts, and the converged ones meet
//! the usual bars. `cargo test` runs 60 recordings (and the recording of issue 15 that ended in
//! a local minimum); the 2 000 of the issue are
//! `cargo test --release -p telemark-estimator --test camp_survey -- --ignored --nocapture`.

mod common;

use common::*;
use telemark_estimator::estimate::Settings;
use telemark_estimator::sim::{self, Flaws, JumpConfig, Side};

/// (γ, α, azimuth) in degrees and the reference field (NED, µT) of the camps' hills: the
/// synthetic hill of `telemark simulate` with the World Magnetic Model's field there on
/// 2026-01-15, and four others of different gradients, headings and fields.
const HILLS: [([f64; 3], [f64; 3]); 5] = [
    (
        [35.0, 10.5, 200.0],
        [
            21.253_646_850_585_94,
            1.287_407_755_851_745_6,
            43.548_889_160_156_25,
        ],
    ),
    ([37.0, 11.0, 90.0], [19.0, -1.5, 47.0]),
    ([32.0, 9.5, 315.0], [24.5, 2.0, 39.0]),
    ([34.0, 10.0, 20.0], [17.5, 0.5, 50.5]),
    ([36.0, 11.5, 145.0], [22.0, 3.5, 41.5]),
];

/// The recording of `telemark simulate --seed camp` for athlete `a`, jump `j`, one ski, on the
/// camp's hill (`camp % 5`).
fn camp_config(camp: u64, a: u64, j: u64, side: Side) -> JumpConfig {
    let ([gamma, alpha, azimuth], field) = HILLS[(camp % 5) as usize];
    let mut c = JumpConfig::paper_like(side, camp * 1_000_000 + a * 1000 + j);
    c.hill.gamma = gamma.to_radians();
    c.hill.alpha = alpha.to_radians();
    c.hill.azimuth = azimuth.to_radians();
    c.field_ned = field;
    c
}

/// What one estimate gave.
#[derive(Debug, Clone)]
struct Outcome {
    label: String,
    converged: bool,
    starts: usize,
    flagged: usize,
    /// Largest |θ̂ − θ| / σ of the sensor parameters.
    z: f64,
    /// Largest attitude error over the achievable σ at the truth, and over the reported σ.
    ratio: f64,
    reported_ratio: f64,
}

fn run(config: &JumpConfig, label: String) -> Outcome {
    let jump = sim::simulate(config).expect("valid config");
    let flawed = sim::with_flaws(&jump, &Flaws::default());
    let settings = Settings::default();
    let r = estimate_flawed(&jump, &flawed, &settings);
    let limit = achievable_at_truth(&jump, &flawed, &settings);
    let worst = |v: Vec<f64>| v.into_iter().fold(0.0, f64::max);
    Outcome {
        label,
        converged: r.converged,
        starts: r.starts.len(),
        flagged: r.disturbances.iter().map(|d| d.samples).sum(),
        z: worst_parameter_z(&jump, &r).0,
        ratio: worst(error_ratios_against(&jump, &r, &limit)),
        reported_ratio: worst(error_ratios(&jump, &r)),
    }
}

/// The recordings of `camps`, athletes `1..=athletes`, jumps `1..=jumps`, both skis, on all
/// cores.
fn survey(camps: std::ops::RangeInclusive<u64>, athletes: u64, jumps: u64) -> Vec<Outcome> {
    let mut work = Vec::new();
    for camp in camps {
        for a in 1..=athletes {
            for j in 1..=jumps {
                for (side, ski) in [(Side::Left, "left"), (Side::Right, "right")] {
                    let label = format!("camp {camp} a{a:02}-j{j:02}-{ski}");
                    work.push((camp_config(camp, a, j, side), label));
                }
            }
        }
    }
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let next = std::sync::atomic::AtomicUsize::new(0);
    let mut out: Vec<Option<Outcome>> = vec![None; work.len()];
    let results = std::sync::Mutex::new(&mut out);
    std::thread::scope(|s| {
        for _ in 0..threads {
            s.spawn(|| {
                loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    let Some((config, label)) = work.get(i) else {
                        break;
                    };
                    let o = run(config, label.clone());
                    results.lock().unwrap()[i] = Some(o);
                }
            });
        }
    });
    out.into_iter()
        .map(|o| o.expect("every recording ran"))
        .collect()
}

/// A converged estimate this far from the truth is a local minimum, not a statistical tail.
const LOCAL_MINIMUM: f64 = 10.0;

/// Prints the survey's figures and asserts the bars that hold for any number of recordings.
fn summarise(outcomes: &[Outcome]) -> (usize, usize, usize) {
    let n = outcomes.len();
    let converged: Vec<&Outcome> = outcomes.iter().filter(|o| o.converged).collect();
    let not_converged: Vec<&str> = outcomes
        .iter()
        .filter(|o| !o.converged)
        .map(|o| o.label.as_str())
        .collect();
    let restarted: Vec<&Outcome> = outcomes.iter().filter(|o| o.starts > 1).collect();
    let beyond_z = converged.iter().filter(|o| o.z > 3.5).count();
    let beyond_ratio = converged.iter().filter(|o| o.ratio > 4.0).count();
    let beyond_reported = converged.iter().filter(|o| o.reported_ratio > 4.0).count();
    let flagged = outcomes.iter().filter(|o| o.flagged > 0).count();
    let max = |f: &dyn Fn(&Outcome) -> f64| converged.iter().map(|o| f(o)).fold(0.0, f64::max);
    println!(
        "{n} recordings: {} converged, {} not converged {not_converged:?}; {} restarted ({} of \
         them converged); {flagged} with readings flagged as disturbed",
        converged.len(),
        not_converged.len(),
        restarted.len(),
        restarted.iter().filter(|o| o.converged).count(),
    );
    println!(
        "converged: worst |z| {:.2} ({beyond_z} beyond 3.5 σ), worst attitude error {:.2} \
         achievable σ ({beyond_ratio} beyond 4), {:.2} of the reported σ ({beyond_reported} \
         beyond 4)",
        max(&|o| o.z),
        max(&|o| o.ratio),
        max(&|o| o.reported_ratio)
    );
    for o in outcomes
        .iter()
        .filter(|o| o.starts > 1 || (o.converged && (o.z > 3.5 || o.ratio > 4.0)))
    {
        println!("  {o:?}");
    }
    let local_minima: Vec<&&Outcome> = converged
        .iter()
        .filter(|o| o.z > LOCAL_MINIMUM || o.reported_ratio > LOCAL_MINIMUM)
        .collect();
    assert!(
        local_minima.is_empty(),
        "local minima reported as converged: {local_minima:?}"
    );
    assert!(
        1000 * not_converged.len() <= n.max(1000),
        "{} of {n} not converged",
        not_converged.len()
    );
    (beyond_z, beyond_ratio, flagged)
}

#[test]
#[cfg_attr(debug_assertions, ignore = "sixty full estimates: run in release")]
fn a_camp_of_sixty_recordings_converges_to_the_usual_bars() {
    let outcomes = survey(1..=1, 3, 10);
    let (beyond_z, beyond_ratio, flagged) = summarise(&outcomes);
    assert!(outcomes.iter().all(|o| o.converged));
    assert_eq!(
        (beyond_z, beyond_ratio),
        (0, 0),
        "every one within the usual bars"
    );
    assert_eq!(flagged, 0, "no readings flagged on clean recordings");
}

/// Issue 15: `simulate --athletes 10 --jumps 30 --seed 5`, `a07-j12-left` ended in a local
/// minimum (cost 336 506, the innovations 45× their variance): the ellipsoid guess was refused
/// and the fit from zero magnetometer errors settled where the gyro biases absorbed the misfit.
/// Since stop 28 the initial guess is the magnetometer calibrated on the attitude without it,
/// and the fit from there converges to the optimum at once. From the old start (the zeros,
/// kept by a user's guess of one of them) the first stage still stops in the local minimum
/// (cost above 3e5). Either the gating then sets aside the readings that fit worst and the
/// refit without them finds the optimum, where nothing is flagged any more, or, where the
/// gating does not get it out, the fit from the initial guess is reported as not explaining
/// the data and a further start (that calibration) finds the optimum. Which of the two happens
/// turns on rounding: the estimator as of issue 16 takes the second way, where its earlier
/// arithmetic took the first.
#[test]
#[cfg_attr(debug_assertions, ignore = "full estimates: run in release")]
fn the_local_minimum_of_issue_15_is_left() {
    let config = camp_config(5, 7, 12, Side::Left);
    let jump = sim::simulate(&config).unwrap();
    let flawed = sim::with_flaws(&jump, &Flaws::default());
    let r = estimate_flawed(&jump, &flawed, &Settings::default());
    assert!(r.converged, "{:?}", r.warnings);
    assert_eq!(r.starts.len(), 1, "{:?}", r.starts);
    assert!(r.log.iter().all(|l| l.cost_before < 3e5), "{:?}", r.log);
    assert!(r.cost < -2e4, "cost {}", r.cost);
    let settings = Settings {
        initial: vec![("mag_bias_x".into(), 0.0)],
        ..Settings::default()
    };
    let r = estimate_flawed(&jump, &flawed, &settings);
    assert!(r.converged, "{:?}", r.warnings);
    assert!(r.disturbances.is_empty(), "{:?}", r.disturbances);
    let from_the_guess = &r.starts[0];
    assert!(
        from_the_guess.label == "the initial guess"
            && (r.log[0].cost > 3e5 || from_the_guess.cost > 3e5),
        "the fit from the initial guess is in the local minimum's basin: {:?}",
        r.starts
    );
    assert!(r.cost < -2e4, "cost {}", r.cost);
    let (z, name) = worst_parameter_z(&jump, &r);
    assert!(z <= 3.5, "{name}: {z:.2} σ");
    let limit = achievable_at_truth(&jump, &flawed, &Settings::default());
    let ratio = error_ratios_against(&jump, &r, &limit)
        .into_iter()
        .fold(0.0, f64::max);
    assert!(ratio <= 4.0, "attitude error {ratio:.2} achievable σ");
}

/// A start 60 µT off in every magnetometer bias (and the scale factors at zero) that ends where
/// the innovations are 200× their variance is followed by a further start, which is kept, and
/// the warnings say so in words.
#[test]
#[cfg_attr(debug_assertions, ignore = "full estimates: run in release")]
fn a_start_that_does_not_explain_the_data_is_followed_by_another() {
    let jump = sim::simulate(&paper_config(Side::Left, 4)).unwrap();
    let e = &jump.errors;
    let mut initial = Vec::new();
    for (a, axis) in ["x", "y", "z"].iter().enumerate() {
        let off = if a == 1 { -60.0 } else { 60.0 };
        initial.push((format!("mag_bias_{axis}"), e.mag_bias[a] + off));
        initial.push((format!("mag_scale_{axis}"), 0.0));
    }
    let settings = Settings {
        initial,
        ..Settings::default()
    };
    let flawed = sim::with_flaws(&jump, &Flaws::default());
    let r = estimate_flawed(&jump, &flawed, &settings);
    assert!(r.converged, "{:?}", r.warnings);
    assert!(r.starts.len() >= 2, "{:?}", r.starts);
    assert!(r.starts[0].unexplained.is_some() && !r.starts[0].kept);
    let kept: Vec<_> = r.starts.iter().filter(|s| s.kept).collect();
    assert_eq!(kept.len(), 1);
    assert!(kept[0].unexplained.is_none());
    let note = r
        .warnings
        .iter()
        .find(|w| w.starts_with("the fit from the initial guess"))
        .expect("the warnings say what was tried");
    assert!(
        note.contains(&kept[0].label) && note.contains("is kept") && !note.contains(['{', '}']),
        "{note}"
    );
    assert!(worst_parameter_z(&jump, &r).0 <= 3.5);
}

#[test]
#[ignore = "2 000 full estimates, about 21 minutes of CPU"]
fn two_thousand_recordings_of_ten_camps() {
    let outcomes = survey(1..=10, 10, 10);
    let (beyond_z, beyond_ratio, flagged) = summarise(&outcomes);
    let n = outcomes.len() as f64;
    // A correct σ puts 0.42 % of the recordings' 9 parameters beyond 3.5 σ and, over ~4 700 × 3
    // correlated samples, the attitude beyond 4 σ about once in fifty (README); twice that is
    // the bar. Clean recordings are flagged on at most 1 in 100.
    assert!(
        beyond_z as f64 <= 2.0 * 0.0042 * n,
        "{beyond_z} beyond 3.5 σ"
    );
    assert!(
        beyond_ratio as f64 <= 2.0 * 0.02 * n,
        "{beyond_ratio} beyond 4 σ"
    );
    assert!(flagged as f64 <= 0.01 * n, "{flagged} flagged");
}
