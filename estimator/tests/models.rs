//! The extended models against `ski_euler` on the same simulated recordings (issue #11):
//! `ski_euler_acc` (the accelerometer read as gravity in the rest windows) and
//! `ski_euler_gyro_scale` (gyro scale-factor errors), `ski_euler_mounted` (a sensor turned on
//! the ski by a few degrees).
//!
//! `cargo test --release -p telemark-estimator --test models -- --nocapture`

// θ entries, truths, σ and the angles are parallel arrays indexed together.
#![allow(clippy::needless_range_loop)]

use telemark_estimator::estimate::{
    self, HillGeometry, MlEstimate, NoiseTarget, Phases, Recording, Settings, Setup, prepare,
    simulated_constants,
};
use telemark_estimator::sim::{Hill, JumpConfig, Side, SimulatedJump, simulate};
use telemark_estimator::smoother::wrap_angle;
use telemark_models::{Model, SkiEuler, SkiEulerAcc, SkiEulerGyroScale, SkiEulerMounted};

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

fn jump(side: Side, seed: u64, acc: bool, gyro_scale: bool) -> SimulatedJump {
    let mut c = JumpConfig::paper_like(side, seed).with_extra_errors(acc, gyro_scale);
    c.hill = hill(seed);
    simulate(&c).expect("valid config")
}

fn setup<M: Model>(model: &M, jump: &SimulatedJump) -> Setup {
    prepare(
        model,
        &Recording::from_simulated(jump),
        &Phases::from_simulated(jump),
        &HillGeometry::from(&jump.config.hill),
        &simulated_constants(jump),
        &Settings::default(),
    )
    .expect("prepare")
}

/// The true θ of `setup` by name: initial attitude, sensor errors, and the true noise (the
/// pseudo attitude at its floor).
fn truth(jump: &SimulatedJump, setup: &Setup) -> Vec<f64> {
    let e = &jump.errors;
    let noise = &jump.config.noise;
    let axis = |name: &str| match name.chars().last() {
        Some('x') => 0,
        Some('y') => 1,
        _ => 2,
    };
    let layout = &setup.noise;
    setup
        .names
        .iter()
        .enumerate()
        .map(|(i, name)| {
            if layout.range().contains(&i) {
                let p = &layout.parameters[i - layout.first];
                let sigma = match &p.target {
                    NoiseTarget::Inputs { classes, .. } => noise.gyro_in(classes[0]),
                    NoiseTarget::Output { .. } if name.starts_with("acc") => noise.accel,
                    NoiseTarget::Output { .. } => noise.mag,
                    NoiseTarget::OutputInClasses { .. } => noise.accel,
                    NoiseTarget::Pseudo { .. } => setup.bounds.lower[i].exp(),
                };
                return sigma.ln();
            }
            let a = axis(name);
            match name.as_str() {
                "initial_roll" => jump.attitude[0][0],
                "initial_pitch" => jump.attitude[0][1],
                "initial_yaw" => jump.attitude[0][2],
                n if n.starts_with("gyro_bias") => e.gyro_bias[a],
                n if n.starts_with("gyro_scale") => e.gyro_scale[a],
                n if n.starts_with("mag_bias") => e.mag_bias[a],
                n if n.starts_with("mag_scale") => e.mag_scale[a],
                n if n.starts_with("acc_bias") => e.acc_bias[a],
                "mount_roll" => e.mounting[0],
                "mount_pitch" => e.mounting[1],
                "mount_yaw" => e.mounting[2],
                n => panic!("no truth for `{n}`"),
            }
        })
        .collect()
}

/// Attitude errors over the samples `take` selects, rad.
#[derive(Debug, Clone, Copy, Default)]
struct Errors {
    /// RMS of roll and pitch (the tilt).
    tilt_rms: f64,
    /// Largest roll or pitch error.
    tilt_max: f64,
    /// RMS of all three angles.
    rms: f64,
    /// Largest error of any angle.
    max: f64,
}

fn errors(jump: &SimulatedJump, r: &MlEstimate, take: impl Fn(f64) -> bool) -> Errors {
    let mut e = Errors::default();
    let (mut tilt_sum, mut sum, mut count) = (0.0, 0.0, 0usize);
    for (k, a) in jump.attitude.iter().enumerate() {
        if !take(jump.time[k]) {
            continue;
        }
        count += 1;
        for s in 0..3 {
            let err = wrap_angle(r.state(k)[s] - a[s]).abs();
            e.max = e.max.max(err);
            sum += err * err;
            if s < 2 {
                e.tilt_max = e.tilt_max.max(err);
                tilt_sum += err * err;
            }
        }
    }
    let n = count.max(1) as f64;
    e.tilt_rms = (tilt_sum / (2.0 * n)).sqrt();
    e.rms = (sum / (3.0 * n)).sqrt();
    e
}

fn worst_ratio(jump: &SimulatedJump, r: &MlEstimate) -> f64 {
    let mut worst: f64 = 0.0;
    for (k, a) in jump.attitude.iter().enumerate() {
        for s in 0..3 {
            let err = wrap_angle(r.state(k)[s] - a[s]).abs();
            worst = worst.max(err / r.achievable_std[k * r.nx + s]);
        }
    }
    worst
}

/// Every sensor parameter within 3.5 σ of the truth; returns the worst |z|.
fn check_parameters(label: &str, r: &MlEstimate, truth: &[f64], first_noise: usize) -> f64 {
    let mut worst: f64 = 0.0;
    for j in 3..first_noise {
        let Some(s) = r.sigma[j] else {
            panic!("{label} {}: no σ", r.names[j]);
        };
        let z = (r.theta[j] - truth[j]) / s;
        worst = worst.max(z.abs());
        assert!(
            z.abs() <= 3.5,
            "{label} {}: {} vs truth {} (σ {s})",
            r.names[j],
            r.theta[j],
            truth[j]
        );
    }
    worst
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn the_accelerometer_holds_the_tilt_at_rest() {
    println!(
        "jump | final rest roll/pitch RMS ° (ski_euler → acc) | whole-recording max roll/pitch ° | max of all angles ° | flight RMS ° | worst |z| | acc bias σ m/s² | gyro bias σ ratio acc / euler"
    );
    let mut worst_rest: f64 = 0.0;
    let mut whole_ratios = Vec::new();
    let (mut flight_rms, mut jumps) = ((0.0, 0.0), 0);
    for seed in 1..=6u64 {
        for side in [Side::Left, Side::Right] {
            let label = format!("seed {seed} {side:?}");
            let j = jump(side, seed, true, false);
            let (euler_setup, acc_setup) = (setup(&SkiEuler, &j), setup(&SkiEulerAcc, &j));
            let e = estimate::run(&SkiEuler, &euler_setup, &Settings::default()).unwrap();
            let a = estimate::run(&SkiEulerAcc, &acc_setup, &Settings::default()).unwrap();
            assert!(
                e.converged && a.converged,
                "{label}: {} / {}",
                e.status,
                a.status
            );
            let truth = truth(&j, &acc_setup);
            let z = check_parameters(&label, &a, &truth, acc_setup.noise.first);
            assert!(
                worst_ratio(&j, &a) <= 4.0,
                "{label}: attitude error over 4 σ"
            );
            let last_rest = *j.phases.static_windows.last().unwrap();
            let at_rest = |t: f64| t >= last_rest.0 && t <= last_rest.1;
            let flight = |t: f64| t >= j.phases.takeoff && t < j.phases.landing;
            let (rest_e, rest_a) = (errors(&j, &e, at_rest), errors(&j, &a, at_rest));
            let (whole_e, whole_a) = (errors(&j, &e, |_| true), errors(&j, &a, |_| true));
            let (flight_e, flight_a) = (errors(&j, &e, flight), errors(&j, &a, flight));
            let deg = f64::to_degrees;
            worst_rest = worst_rest.max(deg(rest_a.tilt_rms));
            whole_ratios.push(whole_a.max / whole_e.max);
            flight_rms.0 += flight_e.rms;
            flight_rms.1 += flight_a.rms;
            let acc_sigma: Vec<String> = ["acc_bias_x", "acc_bias_y", "acc_bias_z"]
                .iter()
                .map(|n| format!("{:.4}", a.sigma[acc_setup.index(n).unwrap()].unwrap()))
                .collect();
            let gyro_ratio: Vec<String> = (3..6)
                .map(|i| format!("{:.2}", a.sigma[i].unwrap() / e.sigma[i].unwrap()))
                .collect();
            println!(
                "{label} | {:.3} → {:.3} | {:.2} → {:.2} | {:.2} → {:.2} | {:.2} → {:.2} | {z:.2} | {} | {}",
                deg(rest_e.tilt_rms),
                deg(rest_a.tilt_rms),
                deg(whole_e.tilt_max),
                deg(whole_a.tilt_max),
                deg(whole_e.max),
                deg(whole_a.max),
                deg(flight_e.rms),
                deg(flight_a.rms),
                acc_sigma.join(" "),
                gyro_ratio.join(" ")
            );
            jumps += 1;
        }
    }
    let flight_ratio = flight_rms.1 / flight_rms.0;
    whole_ratios.sort_by(f64::total_cmp);
    let halved = whole_ratios.iter().filter(|&&q| q <= 0.5).count();
    let median = whole_ratios[whole_ratios.len() / 2];
    let worst_whole = whole_ratios[whole_ratios.len() - 1];
    println!(
        "{jumps} jumps: final rest roll/pitch RMS ≤ {worst_rest:.3}°; whole-recording max error {:.2}-{worst_whole:.2} × ski_euler's (median {median:.2}, at most half on {halved}); flight RMS {flight_ratio:.2} × ski_euler's over the jumps",
        whole_ratios[0]
    );
    assert!(worst_rest <= 0.2, "rest roll/pitch RMS {worst_rest}°");
    // Where the whole recording's largest error lies in the carrying or the flight, which the
    // accelerometer at rest does not see, it stays at the gyro's own limit (within 4
    // achievable σ, asserted above): the accelerometer halves it on most jumps, not all.
    assert!(
        median <= 0.5,
        "median whole-recording max error {median} × ski_euler's"
    );
    assert!(worst_whole < 1.0, "worse than ski_euler: {worst_whole}");
    // The flight is no worse: the accelerometer is not measured there, and its better gyro
    // biases must not cost anything (per jump the realisations differ, so over the jumps).
    assert!(flight_ratio <= 1.05, "flight {flight_ratio}");
    assert!(jumps >= 12);
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn gyro_scale_factors_are_estimated_where_the_ski_turns() {
    println!(
        "jump | worst |z| | gyro scale true % / estimate % ± σ % (x, y, z) | max error after the stop turn ° (ski_euler → gyro_scale)"
    );
    let mut better = 0;
    let mut jumps = 0;
    let mut mean_rms = (0.0, 0.0);
    for seed in 1..=6u64 {
        for side in [Side::Left, Side::Right] {
            let label = format!("seed {seed} {side:?}");
            let j = jump(side, seed, false, true);
            let (euler_setup, gs_setup) = (setup(&SkiEuler, &j), setup(&SkiEulerGyroScale, &j));
            let e = estimate::run(&SkiEuler, &euler_setup, &Settings::default()).unwrap();
            let g = estimate::run(&SkiEulerGyroScale, &gs_setup, &Settings::default()).unwrap();
            assert!(g.converged, "{label}: {}", g.status);
            let truth = truth(&j, &gs_setup);
            let z = check_parameters(&label, &g, &truth, gs_setup.noise.first);
            assert!(
                worst_ratio(&j, &g) <= 4.0,
                "{label}: attitude error over 4 σ"
            );
            // After the stop turn: from its latest possible end (outrun 5 s and turn 2 s, both
            // up to 15 % longer) on, the carrying and the rest on the ground.
            let after = |t: f64| t >= j.phases.landing + 8.5;
            let (after_e, after_g) = (errors(&j, &e, after), errors(&j, &g, after));
            if after_g.max < after_e.max {
                better += 1;
            }
            mean_rms.0 += after_e.rms / 12.0;
            mean_rms.1 += after_g.rms / 12.0;
            let scales: Vec<String> = ["gyro_scale_x", "gyro_scale_y", "gyro_scale_z"]
                .iter()
                .map(|n| {
                    let i = gs_setup.index(n).unwrap();
                    format!(
                        "{:.2} / {:.2} ± {:.2}",
                        100.0 * truth[i],
                        100.0 * g.theta[i],
                        100.0 * g.sigma[i].unwrap()
                    )
                })
                .collect();
            println!(
                "{label} | {z:.2} | {} | {:.2} → {:.2}",
                scales.join(", "),
                after_e.max.to_degrees(),
                after_g.max.to_degrees()
            );
            jumps += 1;
        }
    }
    println!(
        "{jumps} jumps: smaller max error after the stop turn on {better}; mean RMS after it {:.2}° → {:.2}°",
        mean_rms.0.to_degrees(),
        mean_rms.1.to_degrees()
    );
    assert!(
        mean_rms.1 < mean_rms.0,
        "the error after the turn is not smaller"
    );
}

/// A sensor strapped to the ski by hand is turned against the ski's axes by a few degrees, and
/// the pseudo attitude (the ski's) and its readings (its own axes) then contradict each other:
/// `ski_euler` follows both halfway, with errors many times its σ. `ski_euler_mounted` finds
/// the three angles within their σ and the ski's attitude within 4 of its σ.
#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn a_sensor_turned_on_the_ski_by_a_few_degrees_is_found_in_its_mounting() {
    println!(
        "jump | mounting true ° / estimate ° ± σ ° (roll, pitch, yaw) | worst |z| | worst error / σ (ski_euler → mounted) | flight RMS ° (ski_euler → mounted)"
    );
    let turns = [
        [2.0, -1.0, 4.0],
        [-3.0, 1.5, -2.0],
        [1.0, 2.0, 6.0],
        [-1.5, -2.5, -5.0],
        // Mounted as assumed: the three angles cost nothing.
        [0.0, 0.0, 0.0],
    ];
    let mut flight_rms = (0.0, 0.0);
    let mut worst_euler: f64 = 0.0;
    let mut jumps = 0;
    for (seed, turn) in (1..=5u64).zip(turns) {
        for side in [Side::Left, Side::Right] {
            let label = format!("seed {seed} {side:?}");
            let mut c = JumpConfig::paper_like(side, seed);
            c.hill = hill(seed);
            c.errors.mounting = turn.map(f64::to_radians);
            let j = simulate(&c).expect("valid config");
            let (euler_setup, mounted_setup) = (setup(&SkiEuler, &j), setup(&SkiEulerMounted, &j));
            let e = estimate::run(&SkiEuler, &euler_setup, &Settings::default()).unwrap();
            let m = estimate::run(&SkiEulerMounted, &mounted_setup, &Settings::default()).unwrap();
            assert!(m.converged, "{label}: {}", m.status);
            let truth = truth(&j, &mounted_setup);
            let z = check_parameters(&label, &m, &truth, mounted_setup.noise.first);
            let (ratio_e, ratio_m) = (worst_ratio(&j, &e), worst_ratio(&j, &m));
            assert!(ratio_m <= 4.0, "{label}: attitude error {ratio_m:.1} σ");
            let flight = |t: f64| t >= j.phases.takeoff && t < j.phases.landing;
            let (flight_e, flight_m) = (errors(&j, &e, flight), errors(&j, &m, flight));
            if turn != [0.0; 3] {
                worst_euler = worst_euler.max(ratio_e);
                flight_rms.0 += flight_e.rms;
                flight_rms.1 += flight_m.rms;
                jumps += 1;
            }
            let angles: Vec<String> = ["mount_roll", "mount_pitch", "mount_yaw"]
                .iter()
                .map(|n| {
                    let i = mounted_setup.index(n).unwrap();
                    format!(
                        "{:.1} / {:.2} ± {:.2}",
                        truth[i].to_degrees(),
                        m.theta[i].to_degrees(),
                        m.sigma[i].unwrap().to_degrees()
                    )
                })
                .collect();
            println!(
                "{label} | {} | {z:.2} | {ratio_e:.1} → {ratio_m:.1} | {:.2} → {:.2}",
                angles.join(", "),
                flight_e.rms.to_degrees(),
                flight_m.rms.to_degrees()
            );
        }
    }
    println!(
        "{jumps} turned jumps: worst error of ski_euler {worst_euler:.1} σ; flight RMS {:.2}° → \
         {:.2}° (mean)",
        flight_rms.0.to_degrees() / jumps as f64,
        flight_rms.1.to_degrees() / jumps as f64
    );
    // ski_euler cannot explain a turned sensor; the mounted model does.
    assert!(worst_euler > 4.0, "ski_euler within its σ: {worst_euler}");
    assert!(flight_rms.1 < 0.5 * flight_rms.0, "flight {flight_rms:?}");
}
