//! Issue 15's bars on flawed recordings: lost samples, a saturated gyro, magnetic disturbances.

mod common;

use common::*;
use rand::{Rng, SeedableRng, rngs::StdRng};
use telemark_estimator::estimate::Settings;
use telemark_estimator::sim::{self, Flaws, Side};

/// Gaps of 0.05-0.5 s at random places (one in the flight) and 1 % of single samples dropped.
fn gap_flaws(jump: &sim::SimulatedJump, seed: u64) -> Flaws {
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

/// A dropped sample next to a 0.5 s gap lengthens it by a step.
fn gap_settings() -> Settings {
    Settings {
        max_gap: 0.6,
        ..Settings::default()
    }
}

#[test]
#[ignore = "exploration"]
fn explore_gaps() {
    for seed in 1..=6u64 {
        for side in [Side::Left, Side::Right] {
            let jump = sim::simulate(&paper_config(side, seed)).unwrap();
            let flaws = gap_flaws(&jump, seed);
            let flawed = sim::with_flaws(&jump, &flaws);
            let r = estimate_flawed(&jump, &flawed, &gap_settings());
            let ratios = error_ratios(&jump, &r);
            let worst = ratios.iter().copied().fold(0.0, f64::max);
            let inside: f64 = (0..r.time.len())
                .filter(|&k| !r.recorded[k])
                .map(|k| ratios[k])
                .fold(0.0, f64::max);
            let (z, name) = worst_parameter_z(&jump, &r);
            println!(
                "seed {seed} {side:?}: converged {} it {} worst z {z:.2} ({name}) att {worst:.2} inside gaps {inside:.2}; gaps {:?}",
                r.converged,
                r.iterations,
                flaws
                    .gaps
                    .iter()
                    .map(|g| format!("{:.2}-{:.2}", g.0, g.1))
                    .collect::<Vec<_>>()
            );
            for g in r.bridged.iter().filter(|g| g.input == 2 && g.unknown() > 3) {
                let s_in = (g.from..=g.to)
                    .map(|k| r.achievable_std[k * 3 + 2])
                    .fold(0.0, f64::max);
                let s_edge = r.achievable_std[g.from * 3 + 2].min(r.achievable_std[g.to * 3 + 2]);
                let s_before = r.achievable_std[g.from.saturating_sub(20) * 3 + 2];
                let e_in = (g.from..=g.to).map(|k| ratios[k]).fold(0.0, f64::max);
                println!(
                    "   gap {:.2}-{:.2} {:?} sqrtV {:.3}° yaw σ before {:.3}° edge {:.3}° max inside {:.3}°, worst ratio inside {e_in:.2}",
                    g.start,
                    g.end,
                    g.prediction,
                    g.variance.sqrt().to_degrees(),
                    s_before.to_degrees(),
                    s_edge.to_degrees(),
                    s_in.to_degrees()
                );
            }
        }
    }
}

#[test]
#[ignore = "exploration"]
fn explore_clean() {
    for seed in 1..=6u64 {
        for side in [Side::Left, Side::Right] {
            let jump = sim::simulate(&paper_config(side, seed)).unwrap();
            let flawed = sim::with_flaws(&jump, &Flaws::default());
            let r = estimate_flawed(&jump, &flawed, &Settings::default());
            let ratios = error_ratios(&jump, &r);
            let worst = ratios.iter().copied().fold(0.0, f64::max);
            let (z, name) = worst_parameter_z(&jump, &r);
            println!(
                "seed {seed} {side:?}: converged {} it {} worst z {z:.2} ({name}) att {worst:.2}",
                r.converged, r.iterations
            );
        }
    }
}

#[test]
#[ignore = "exploration"]
fn explore_gap_calibration() {
    use telemark_estimator::estimate::{self, HillGeometry, Phases};
    let mut all = Vec::new();
    let mut by_kind = std::collections::BTreeMap::new();
    for seed in 1..=20u64 {
        for side in [Side::Left, Side::Right] {
            let jump = sim::simulate(&paper_config(side, seed)).unwrap();
            let flaws = gap_flaws(&jump, seed);
            let flawed = sim::with_flaws(&jump, &flaws);
            let setup = estimate::prepare(
                &telemark_models::SkiEuler,
                &recording_of(&flawed),
                &Phases::from_simulated(&jump),
                &HillGeometry::from(&jump.config.hill),
                &estimate::simulated_constants(&jump),
                &gap_settings(),
            )
            .unwrap();
            let rate = jump.config.rate;
            for run in &setup.bridged {
                if run.unknown() < 3 {
                    continue;
                }
                let j = run.input;
                let truth = |k: usize| {
                    let i = (setup.time[k] * rate).round() as usize;
                    jump.body_rate[i][j] + jump.errors.gyro_bias[j]
                };
                let e: f64 = (run.from..run.to)
                    .map(|k| {
                        0.5 * ((truth(k) - setup.inputs[k * 3 + j])
                            + (truth(k + 1) - setup.inputs[(k + 1) * 3 + j]))
                            * (setup.time[k + 1] - setup.time[k])
                    })
                    .sum();
                let z = e / run.variance.sqrt();
                all.push(z);
                let class = if run.start > jump.phases.takeoff && run.end < jump.phases.landing {
                    "flight"
                } else if run.end < jump.phases.takeoff {
                    "track"
                } else {
                    "ground"
                };
                by_kind
                    .entry((class, format!("{:?}", run.prediction)))
                    .or_insert_with(Vec::new)
                    .push(z);
            }
        }
    }
    let ms = |v: &[f64]| v.iter().map(|z| z * z).sum::<f64>() / v.len() as f64;
    println!(
        "all: n {} mean square {:.2} max {:.2}",
        all.len(),
        ms(&all),
        all.iter().fold(0.0f64, |m, z| m.max(z.abs()))
    );
    for (k, v) in &by_kind {
        println!(
            "{k:?}: n {} ms {:.2} max {:.2}",
            v.len(),
            ms(v),
            v.iter().fold(0.0f64, |m, z| m.max(z.abs()))
        );
    }
}

/// The gyro clipped at ±80 % of the largest true rate on the stop turn.
fn clip_flaws(jump: &sim::SimulatedJump) -> Flaws {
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

#[test]
#[ignore = "exploration"]
fn explore_clip() {
    use telemark_estimator::estimate::{self, HillGeometry, Phases};
    let mut zs = Vec::new();
    for seed in 1..=12u64 {
        for side in [Side::Left, Side::Right] {
            let jump = sim::simulate(&paper_config(side, seed)).unwrap();
            let flaws = clip_flaws(&jump);
            let flawed = sim::with_flaws(&jump, &flaws);
            let r = estimate_flawed(&jump, &flawed, &Settings::default());
            let ratios = error_ratios(&jump, &r);
            let worst = ratios.iter().copied().fold(0.0, f64::max);
            let (z, name) = worst_parameter_z(&jump, &r);
            let setup = estimate::prepare(
                &telemark_models::SkiEuler,
                &recording_of(&flawed),
                &Phases::from_simulated(&jump),
                &HillGeometry::from(&jump.config.hill),
                &estimate::simulated_constants(&jump),
                &Settings::default(),
            )
            .unwrap();
            let mut runs = String::new();
            for run in &setup.bridged {
                let j = run.input;
                let truth = |k: usize| jump.body_rate[k][j] + jump.errors.gyro_bias[j];
                let e: f64 = (run.from..run.to)
                    .map(|k| {
                        0.5 * ((truth(k) - setup.inputs[k * 3 + j])
                            + (truth(k + 1) - setup.inputs[(k + 1) * 3 + j]))
                            * (setup.time[k + 1] - setup.time[k])
                    })
                    .sum();
                zs.push(e / run.variance.sqrt());
                runs += &format!(
                    " [{j} {:.2}s {:?} e {:.2}° √V {:.2}°]",
                    run.end - run.start,
                    run.prediction,
                    e.to_degrees(),
                    run.variance.sqrt().to_degrees()
                );
            }
            println!(
                "seed {seed} {side:?}: conv {} it {} z {z:.2} ({name}) att {worst:.2}{runs}",
                r.converged, r.iterations
            );
        }
    }
    println!(
        "ms z {:.2}",
        zs.iter().map(|z| z * z).sum::<f64>() / zs.len() as f64
    );
}

/// A 10-40 µT anomaly for 0.5-3 s on the in-run or after the landing, in a random direction.
fn anomaly_flaws(jump: &sim::SimulatedJump, seed: u64) -> Flaws {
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

#[test]
#[ignore = "exploration"]
fn explore_anomaly() {
    let seeds: Vec<u64> = std::env::var("SEEDS")
        .map(|v| v.split(',').map(|x| x.parse().unwrap()).collect())
        .unwrap_or((1..=10).collect());
    for seed in seeds {
        for side in [Side::Left, Side::Right] {
            let jump = sim::simulate(&paper_config(side, seed)).unwrap();
            let flaws = anomaly_flaws(&jump, seed);
            let flawed = sim::with_flaws(&jump, &flaws);
            let r = estimate_flawed(&jump, &flawed, &Settings::default());
            let ratios = error_ratios(&jump, &r);
            let worst = ratios.iter().copied().fold(0.0, f64::max);
            let (z, name) = worst_parameter_z(&jump, &r);
            let a = flaws.anomalies[0];
            let disturbed: Vec<usize> = (0..jump.time.len())
                .filter(|&k| {
                    flawed.disturbance[k]
                        .iter()
                        .map(|v| v * v)
                        .sum::<f64>()
                        .sqrt()
                        > 3.0
                })
                .collect();
            let flagged: Vec<bool> = {
                let mut f = vec![false; r.time.len()];
                for d in &r.disturbances {
                    for k in d.first..=d.last {
                        f[k] = true;
                    }
                }
                f
            };
            let caught = disturbed.iter().filter(|&&k| flagged[k]).count();
            let false_flags = (0..r.time.len())
                .filter(|&k| {
                    flagged[k]
                        && flawed.disturbance[k]
                            .iter()
                            .map(|v| v * v)
                            .sum::<f64>()
                            .sqrt()
                            < 0.5
                })
                .count();
            println!(
                "seed {seed} {side:?}: {:.0} µT {:.2}-{:.2} s: conv {} it {} z {z:.2} ({name}) att {worst:.2}; disturbed>3µT {} caught {caught}, false flags {false_flags}; stretches {:?}",
                a.field.iter().map(|v| v * v).sum::<f64>().sqrt(),
                a.start,
                a.start + a.duration,
                r.converged,
                r.iterations,
                disturbed.len(),
                r.disturbances
                    .iter()
                    .map(|d| format!("{:.2}-{:.2}", d.start, d.end))
                    .collect::<Vec<_>>()
            );
        }
    }
}

#[test]
#[ignore = "exploration"]
fn explore_clean_flags() {
    let mut flagged_jumps = 0;
    for seed in 1..=30u64 {
        for side in [Side::Left, Side::Right] {
            let jump = sim::simulate(&paper_config(side, seed)).unwrap();
            let flawed = sim::with_flaws(&jump, &Flaws::default());
            let r = estimate_flawed(&jump, &flawed, &Settings::default());
            if !r.disturbances.is_empty() || !r.converged || r.starts.len() > 1 {
                flagged_jumps += 1;
                println!(
                    "seed {seed} {side:?}: conv {} starts {} flagged {:?}",
                    r.converged,
                    r.starts.len(),
                    r.disturbances
                );
            }
        }
    }
    println!("{flagged_jumps} of 60 clean jumps flagged or restarted");
}

#[test]
#[ignore = "exploration"]
fn explore_issue_local_minimum() {
    let mut c = sim::JumpConfig::paper_like(Side::Left, 5_007_012);
    c.hill.gamma = 35f64.to_radians();
    c.hill.alpha = 10.5f64.to_radians();
    c.hill.azimuth = 200f64.to_radians();
    c.field_ned = [21.253646850585938, 1.2874077558517456, 43.54888916015625];
    let jump = sim::simulate(&c).unwrap();
    let flawed = sim::with_flaws(&jump, &Flaws::default());
    let r = estimate_flawed(&jump, &flawed, &Settings::default());
    let ratios = error_ratios(&jump, &r);
    let worst = ratios.iter().copied().fold(0.0, f64::max);
    let (z, name) = worst_parameter_z(&jump, &r);
    println!(
        "conv {} it {} z {z:.2} ({name}) att {worst:.2}",
        r.converged, r.iterations
    );
    for s in &r.starts {
        println!("  {s:?}");
    }
    for w in &r.warnings {
        println!("  w: {w}");
    }
}
