//! Issue 15's bars on flawed recordings: lost samples, a saturated gyro, magnetic disturbances.
//! Each on 20 simulated paper-like jumps (10 seeds × both skis, three hills), estimated with the
//! true phases: every sensor parameter within 3.5 σ of the truth, the attitude within 4
//! achievable σ at every sample (the bridged ones included), and so no estimate reported `ok`
//! with a larger attitude error.

mod common;

use common::*;
use rand::{Rng, SeedableRng, rngs::StdRng};
use telemark_estimator::estimate::{self, HillGeometry, MlEstimate, Phases, Settings, UnknownKind};
use telemark_estimator::sim::{self, Flaws, Side, SimulatedJump};
use telemark_models::SkiEuler;

/// A dropped sample next to a 0.5 s gap lengthens it by a step.
fn gap_settings() -> Settings {
    Settings {
        max_gap: 0.6,
        ..Settings::default()
    }
}

/// Gaps of 0.05-0.5 s at random places (one in the flight) and 1 % of single samples dropped.
fn gap_flaws(jump: &SimulatedJump, seed: u64) -> Flaws {
    let mut rng = StdRng::seed_from_u64(seed ^ 0x9a9);
    let end = jump.time[jump.time.len() - 1];
    let p = &jump.phases;
    let mut gaps = Vec::new();
    let mut place = |from: f64, to: f64, rng: &mut StdRng| {
        let len = rng.random_range(0.05..0.5);
        let start = rng.random_range(from..(to - len).max(from + 1e-3));
        gaps.push((start, start + len));
    };
    place(p.takeoff + 0.2, p.landing - 0.2, &mut rng);
    for _ in 0..3 {
        place(0.5, end - 0.5, &mut rng);
    }
    Flaws {
        gaps,
        drop_probability: 0.01,
        seed,
        ..Flaws::default()
    }
}

/// The gyro clipped at ±80 % of the largest true rate on the stop turn.
fn clip_flaws(jump: &SimulatedJump) -> Flaws {
    let (from, to) = jump.stop_turn;
    let largest = jump
        .time
        .iter()
        .zip(&jump.body_rate)
        .filter(|(t, _)| **t >= from && **t < to)
        .flat_map(|(_, w)| w.iter().map(|v| v.abs()))
        .fold(0.0, f64::max);
    Flaws {
        clip: Some(sim::Clip {
            limit: 0.8 * largest,
            from,
            to,
        }),
        ..Flaws::default()
    }
}

/// A 10-40 µT anomaly for 0.5-3 s on the in-run or after the landing, in a random direction.
fn anomaly_flaws(jump: &SimulatedJump, seed: u64) -> Flaws {
    let mut rng = StdRng::seed_from_u64(seed ^ 0xa40);
    let p = &jump.phases;
    let duration = rng.random_range(0.5..3.0);
    let start = if rng.random_bool(0.5) {
        rng.random_range(p.inrun_start..(p.takeoff - duration).max(p.inrun_start + 0.01))
    } else {
        rng.random_range(p.landing..p.landing + 4.0)
    };
    let magnitude = rng.random_range(10.0..40.0);
    let dir: [f64; 3] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
    let norm = dir.iter().map(|v| v * v).sum::<f64>().sqrt();
    Flaws {
        anomalies: vec![sim::Anomaly {
            start,
            duration,
            field: dir.map(|v| magnitude * v / norm),
        }],
        ..Flaws::default()
    }
}

/// The usual bars on one flawed estimate: converged, every sensor parameter within 3.5 σ, the
/// attitude within 4 achievable σ at every sample — the σ the data allow, at the true θ
/// (issue #3's definition; the σ the estimate reports is linearised at its own θ, which in the
/// final rest after a heading error of 2-3 σ can be smaller: README, "One jump past 4 σ").
/// Returns the worst |z|, the worst error against the achievable σ and against the reported σ.
fn assert_usual_bars(
    what: &str,
    jump: &SimulatedJump,
    flawed: &sim::FlawedJump,
    settings: &Settings,
    r: &MlEstimate,
) -> [f64; 3] {
    assert!(r.converged, "{what}: not converged: {:?}", r.warnings);
    let (z, name) = worst_parameter_z(jump, r);
    assert!(z <= 3.5, "{what}: {name} is {z:.2} σ from the truth");
    let limit = achievable_at_truth(jump, flawed, settings);
    let worst = |v: Vec<f64>| v.into_iter().fold(0.0, f64::max);
    let ratio = worst(error_ratios_against(jump, r, &limit));
    assert!(
        ratio <= 4.0,
        "{what}: attitude error {ratio:.2} achievable σ (reported ok)"
    );
    [z, ratio, worst(error_ratios(jump, r))]
}

/// Per bridged run of more than 2 samples, the integrated error of the predicted input (the
/// true rate plus bias against what the estimate used) over the run's `√V`: about unit
/// variance if the σ the run adds is honest.
fn prediction_errors(
    jump: &SimulatedJump,
    flawed: &sim::FlawedJump,
    settings: &Settings,
) -> Vec<f64> {
    let setup = setup_of(jump, flawed, settings);
    let rate = jump.config.rate;
    setup
        .bridged
        .iter()
        .filter(|run| run.unknown() > 2)
        .map(|run| {
            let j = run.input;
            let truth = |k: usize| {
                let i = (setup.time[k] * rate).round() as usize;
                jump.body_rate[i][j] + jump.errors.gyro_bias[j]
            };
            let err = |k: usize| truth(k) - setup.inputs[k * 3 + j];
            let e: f64 = (run.from..run.to)
                .map(|k| 0.5 * (err(k) + err(k + 1)) * (setup.time[k + 1] - setup.time[k]))
                .sum();
            e / run.variance.sqrt()
        })
        .collect()
}

fn mean_square(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64
}

/// The jumps of the bars: 10 seeds × both skis.
fn jumps(first_seed: u64) -> impl Iterator<Item = (u64, Side, SimulatedJump)> {
    (first_seed..first_seed + 10).flat_map(|seed| {
        [Side::Left, Side::Right].map(move |side| {
            let jump = sim::simulate(&paper_config(side, seed)).expect("valid config");
            (seed, side, jump)
        })
    })
}

#[test]
#[cfg_attr(debug_assertions, ignore = "twenty full estimates: run in release")]
fn gaps_are_bridged_with_an_honest_growing_sigma() {
    let settings = gap_settings();
    let mut worst = [0.0f64; 3];
    let mut errors = Vec::new();
    let mut growth = Vec::new();
    let mut gaps = 0;
    for (seed, side, jump) in jumps(1) {
        let flaws = gap_flaws(&jump, seed);
        let flawed = sim::with_flaws(&jump, &flaws);
        let r = estimate_flawed(&jump, &flawed, &settings);
        let what = format!("seed {seed} {side:?}");
        let bars = assert_usual_bars(&what, &jump, &flawed, &settings, &r);
        worst = std::array::from_fn(|i| worst[i].max(bars[i]));
        // In the middle of every placed gap the attitude σ exceeds the σ the same sample has in
        // the estimate of the recording without flaws.
        let clean = estimate_flawed(&jump, &sim::with_flaws(&jump, &Flaws::default()), &settings);
        let trace = |r: &MlEstimate, k: usize| -> f64 {
            (0..3).map(|s| r.achievable_std[k * 3 + s].powi(2)).sum()
        };
        let index = truth_index(&jump, &r);
        for run in r
            .bridged
            .iter()
            .filter(|g| g.kind == UnknownKind::Gap && g.input == 0)
        {
            if run.end - run.start < 0.05 {
                continue;
            }
            let mid = (run.from + run.to) / 2;
            let (with, without) = (trace(&r, mid), trace(&clean, index[mid]));
            assert!(
                with > without,
                "{what}: gap {:.2}-{:.2} s: σ in its middle {:.3}°, without the gap {:.3}°",
                run.start,
                run.end,
                with.sqrt().to_degrees(),
                without.sqrt().to_degrees()
            );
            growth.push((with / without).sqrt());
            gaps += 1;
        }
        assert!(r.recorded.iter().filter(|&&x| !x).count() > 0);
        errors.extend(prediction_errors(&jump, &flawed, &settings));
    }
    let ms = mean_square(&errors);
    growth.sort_by(f64::total_cmp);
    println!(
        "gaps: 20 jumps, {gaps} gaps of 0.05-0.5 s and 1 % single samples lost: worst |z| {:.2}, \
         worst attitude error {:.2} achievable σ ({:.2} of the σ it reports); σ in the middle \
         of a gap / without it: median {:.2}, largest {:.2}; integrated input error / its σ \
         over {} bridged runs: mean square {ms:.2}",
        worst[0],
        worst[1],
        worst[2],
        growth[growth.len() / 2],
        growth[growth.len() - 1],
        errors.len()
    );
    assert!(gaps >= 80, "{gaps} gaps checked");
    assert!((0.5..=1.5).contains(&ms), "mean square {ms:.2}");
}

#[test]
#[cfg_attr(debug_assertions, ignore = "twenty full estimates: run in release")]
fn a_gyro_clipped_on_the_stop_turn_is_bridged() {
    let settings = Settings::default();
    let mut worst = [0.0f64; 3];
    let mut errors = Vec::new();
    let mut saturated = 0;
    for (seed, side, jump) in jumps(1) {
        let flawed = sim::with_flaws(&jump, &clip_flaws(&jump));
        let r = estimate_flawed(&jump, &flawed, &settings);
        let what = format!("seed {seed} {side:?}");
        let bars = assert_usual_bars(&what, &jump, &flawed, &settings, &r);
        worst = std::array::from_fn(|i| worst[i].max(bars[i]));
        let clipped = flawed.clipped.iter().flatten().filter(|&&c| c).count();
        let bridged: usize = r
            .bridged
            .iter()
            .filter(|b| b.kind == UnknownKind::Saturated)
            .map(|b| b.unknown())
            .sum();
        assert_eq!(bridged, clipped, "{what}: every clipped sample is bridged");
        assert!(r.warnings.iter().any(|w| w.contains("saturated samples")));
        saturated += clipped;
        errors.extend(prediction_errors(&jump, &flawed, &settings));
    }
    let ms = mean_square(&errors);
    println!(
        "saturation: 20 jumps, {saturated} clipped readings: worst |z| {:.2}, worst \
         attitude error {:.2} achievable σ ({:.2} of the σ it reports); integrated input error / \
         its σ over {} bridged runs: mean square {ms:.2}",
        worst[0],
        worst[1],
        worst[2],
        errors.len()
    );
    assert!((0.5..=1.5).contains(&ms), "mean square {ms:.2}");
}

#[test]
#[cfg_attr(debug_assertions, ignore = "twenty full estimates: run in release")]
fn magnetic_disturbances_are_flagged_and_left_out() {
    let settings = Settings::default();
    let mut worst = [0.0f64; 3];
    let (mut disturbed, mut caught, mut flagged, mut clean_flagged) = (0, 0, 0, 0);
    for (seed, side, jump) in jumps(1) {
        let flawed = sim::with_flaws(&jump, &anomaly_flaws(&jump, seed));
        let r = estimate_flawed(&jump, &flawed, &settings);
        let what = format!("seed {seed} {side:?}");
        let bars = assert_usual_bars(&what, &jump, &flawed, &settings, &r);
        worst = std::array::from_fn(|i| worst[i].max(bars[i]));
        let size = |k: usize| {
            flawed.disturbance[k]
                .iter()
                .map(|v| v * v)
                .sum::<f64>()
                .sqrt()
        };
        let mut flag = vec![false; r.time.len()];
        for d in &r.disturbances {
            flag[d.first..=d.last].fill(true);
        }
        // Above 3 µT (3 σ of the magnetometer) a reading is disturbed; below 0.5 µT it is clean.
        let (d, c) = (0..flag.len())
            .filter(|&k| size(k) > 3.0)
            .fold((0, 0), |(d, c), k| (d + 1, c + usize::from(flag[k])));
        let wrong = (0..flag.len())
            .filter(|&k| flag[k] && size(k) < 0.5)
            .count();
        assert!(
            c as f64 >= 0.9 * d as f64,
            "{what}: {c} of {d} disturbed readings flagged"
        );
        assert!(wrong * 50 <= d, "{what}: {wrong} clean readings flagged");
        (disturbed, caught) = (disturbed + d, caught + c);
        flagged += flag.iter().filter(|&&f| f).count();
        clean_flagged += wrong;
    }
    println!(
        "disturbances: 20 jumps: worst |z| {:.2}, worst attitude error {:.2} achievable σ ({:.2} \
         of the σ it reports); {caught} of {disturbed} readings disturbed by more than 3 µT flagged, \
         {clean_flagged} of the {flagged} flagged disturbed by less than 0.5 µT",
        worst[0], worst[1], worst[2]
    );
}

#[test]
#[cfg_attr(debug_assertions, ignore = "full estimates: run in release")]
fn a_gap_longer_than_the_limit_is_an_error_that_says_so() {
    let jump = sim::simulate(&paper_config(Side::Left, 3)).unwrap();
    let p = &jump.phases;
    let flaws = Flaws {
        gaps: vec![(p.takeoff + 0.5, p.takeoff + 1.2)],
        ..Flaws::default()
    };
    let flawed = sim::with_flaws(&jump, &flaws);
    let err = estimate::estimate(
        &SkiEuler,
        &recording_of(&flawed),
        &Phases::from_simulated(&jump),
        &HillGeometry::from(&jump.config.hill),
        &estimate::simulated_constants(&jump),
        &Settings::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("0.70 s apart beyond the sampling step, more than the 0.50 s"),
        "{err}"
    );
}
