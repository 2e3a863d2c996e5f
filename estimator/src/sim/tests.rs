use std::f64::consts::PI;

use super::*;

const DEG: f64 = PI / 180.0;

fn quiet(mut config: JumpConfig) -> JumpConfig {
    config.noise = Noise {
        gyro: 0.0,
        gyro_by_class: None,
        mag: 0.0,
        accel: 0.0,
        vibration: 0.0,
    };
    config
}

fn jittered(side: Side, seed: u64) -> JumpConfig {
    JumpConfig {
        side,
        seed,
        jitter: true,
        ..JumpConfig::default()
    }
}

fn skew(w: [f64; 3]) -> Matrix3<f64> {
    Matrix3::new(0.0, -w[2], w[1], w[2], 0.0, -w[0], -w[1], w[0], 0.0)
}

/// Inverse of `body_rate`, written from the paper's Eq. (1).
fn euler_rate(x: [f64; 3], w: [f64; 3]) -> [f64; 3] {
    let (sf, cf) = x[0].sin_cos();
    let (tt, ct) = (x[1].tan(), x[1].cos());
    [
        w[0] + sf * tt * w[1] + cf * tt * w[2],
        cf * w[1] - sf * w[2],
        (sf * w[1] + cf * w[2]) / ct,
    ]
}

fn in_window(time: &[f64], from: f64, to: f64) -> impl Iterator<Item = usize> + '_ {
    (0..time.len()).filter(move |&k| time[k] >= from && time[k] <= to)
}

#[test]
fn sim_dcm_helpers_follow_conventions() {
    let g = 35.0 * DEG;
    // Ski axis in I is the first row of M_BI: nose down on the ramp, to the right with yaw.
    let nose = m_bi(0.0, -g, 0.0).row(0).transpose();
    assert!((nose - Vector3::new(g.cos(), 0.0, g.sin())).norm() < 1e-15);
    let nose = m_bi(0.0, 0.0, 0.3).row(0).transpose();
    assert!((nose - Vector3::new(0.3f64.cos(), 0.3f64.sin(), 0.0)).norm() < 1e-15);
    // Positive roll puts the right side (B's y axis) down.
    let right = m_bi(0.2, 0.0, 0.0).row(1).transpose();
    assert!((right - Vector3::new(0.0, 0.2f64.cos(), 0.2f64.sin())).norm() < 1e-15);
    let m = m_bi(0.4, -0.7, 2.0);
    assert!((m * m.transpose() - Matrix3::identity()).norm() < 1e-14);
    // A hill pointing east: east in NED is x in I, north is to the left (−y).
    let east = m_in(90.0 * DEG) * Vector3::new(0.0, 1.0, 0.0);
    assert!((east - Vector3::new(1.0, 0.0, 0.0)).norm() < 1e-15);
    let north = m_in(90.0 * DEG) * Vector3::new(1.0, 0.0, 0.0);
    assert!((north - Vector3::new(0.0, -1.0, 0.0)).norm() < 1e-15);
}

/// Ṁ_BI M_BIᵀ = −[ω×]: the sampled rates against central differences of the attitude history.
#[test]
fn sim_body_rates_match_dcm_derivative() {
    for config in [JumpConfig::default(), jittered(Side::Right, 3)] {
        let plan = Plan::new(&config);
        let jump = simulate(&config).unwrap();
        let dcm = |t: f64| {
            let (a, _) = plan.attitude(t);
            m_bi(a[0], a[1], a[2])
        };
        let h = 1e-5;
        let mut max_rate: f64 = 0.0;
        for (k, (&t, &w)) in jump.time.iter().zip(&jump.body_rate).enumerate().step_by(7) {
            // Off the sample grid too, so that no knot is hit exactly.
            let t = t + 0.0037 * (k % 3) as f64;
            let w = if k % 3 == 0 {
                w
            } else {
                body_rate(plan.attitude(t).0, plan.attitude(t).1)
            };
            let a = (dcm(t + h) - dcm(t - h)) / (2.0 * h) * dcm(t).transpose();
            let skew_part = (a - a.transpose()) / 2.0;
            let sym_part = (a + a.transpose()) / 2.0;
            let scale = 1.0 + Vector3::from(w).norm();
            assert!(
                (skew_part + skew(w)).norm() < 1e-6 * scale,
                "t = {t}: {skew_part} vs {w:?}"
            );
            assert!(sym_part.norm() < 1e-6 * scale, "t = {t}");
            max_rate = max_rate.max(Vector3::from(w).norm());
        }
        // The check covers real motion, not a still ski.
        assert!(max_rate > 1.0, "max |ω| = {max_rate}");
    }
}

/// What the estimator relies on: the sampled noise-free rates integrate back to the truth.
#[test]
fn sim_rk4_of_sampled_rates_reproduces_attitude() {
    let cases = [
        JumpConfig::default(),
        JumpConfig {
            side: Side::Right,
            ..JumpConfig::default()
        },
        jittered(Side::Left, 1),
        jittered(Side::Right, 1),
        jittered(Side::Left, 7),
        jittered(Side::Right, 42),
        JumpConfig::paper_like(Side::Left, 3),
    ];
    for config in cases {
        let jump = simulate(&config).unwrap();
        let h = 1.0 / config.rate;
        let mut x = jump.attitude[0];
        let mut worst: f64 = 0.0;
        let add = |x: [f64; 3], d: [f64; 3], s: f64| [0, 1, 2].map(|i| x[i] + s * d[i]);
        for k in 0..jump.time.len() - 1 {
            let (w0, w1) = (jump.body_rate[k], jump.body_rate[k + 1]);
            let wm = [0, 1, 2].map(|i| 0.5 * (w0[i] + w1[i]));
            let k1 = euler_rate(x, w0);
            let k2 = euler_rate(add(x, k1, h / 2.0), wm);
            let k3 = euler_rate(add(x, k2, h / 2.0), wm);
            let k4 = euler_rate(add(x, k3, h), w1);
            x = [0, 1, 2].map(|i| x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
            let truth = jump.attitude[k + 1];
            for i in 0..3 {
                worst = worst.max((x[i] - truth[i]).abs());
            }
        }
        assert!(
            worst < 0.05 * DEG,
            "{:?} seed {} jitter {}: max error {}°",
            config.side,
            config.seed,
            config.jitter,
            worst / DEG
        );
    }
}

#[test]
fn sim_pseudo_attitude_holds_on_ramp_and_table() {
    for config in [
        JumpConfig::default(),
        jittered(Side::Right, 5),
        JumpConfig::paper_like(Side::Left, 8),
    ] {
        let jump = simulate(&config).unwrap();
        let (g, a) = (config.hill.gamma, config.hill.alpha);
        let p = &jump.phases;
        let ramp: Vec<_> = in_window(&jump.time, 0.0, p.transition_start).collect();
        let table: Vec<_> = in_window(&jump.time, p.table_start, p.takeoff).collect();
        assert!(
            ramp.len() > 300 && table.len() > 20,
            "{} {}",
            ramp.len(),
            table.len()
        );
        for k in ramp {
            assert_eq!(jump.attitude[k], [0.0, -g, 0.0], "t = {}", jump.time[k]);
        }
        for k in table {
            assert_eq!(jump.attitude[k], [0.0, -a, 0.0], "t = {}", jump.time[k]);
        }
        // The transition curve really goes from −γ to −α in between.
        let mid = in_window(&jump.time, p.transition_start, p.table_start)
            .map(|k| jump.attitude[k][1])
            .collect::<Vec<_>>();
        assert!(mid.windows(2).all(|w| w[1] >= w[0]));
        let centre = mid[mid.len() / 2];
        assert!(centre > -g + 0.1 * (g - a) && centre < -a - 0.1 * (g - a));
    }
}

#[test]
fn sim_skis_mirror_in_flight() {
    let left = simulate(&JumpConfig::paper_like(Side::Left, 5)).unwrap();
    let right = simulate(&JumpConfig::paper_like(Side::Right, 5)).unwrap();
    assert_eq!(left.phases, right.phases);
    assert_ne!(left.errors, right.errors, "two skis carry two sensors");
    let p = &left.phases;
    let (mut max_yaw, mut max_roll): (f64, f64) = (0.0, 0.0);
    for k in in_window(&left.time, p.takeoff, p.landing) {
        let (l, r) = (left.attitude[k], right.attitude[k]);
        assert_eq!(l[0], -r[0]);
        assert_eq!(l[1], r[1]);
        assert_eq!(l[2], -r[2]);
        max_yaw = max_yaw.max(l[2].abs());
        max_roll = max_roll.max(l[0].abs());
        // The left ski opens to the left: tip left (yaw < 0) once the V is open.
        if left.time[k] > p.takeoff + 0.5 && left.time[k] < p.landing - 0.8 {
            assert!(l[2] < 0.0 && l[0] < 0.0, "t = {}: {l:?}", left.time[k]);
        }
    }
    assert!(
        max_yaw > 5.0 * DEG && max_yaw < 25.0 * DEG,
        "{}",
        max_yaw / DEG
    );
    assert!(
        max_roll > 3.0 * DEG && max_roll < 20.0 * DEG,
        "{}",
        max_roll / DEG
    );
}

#[test]
fn sim_static_windows_are_static_and_gyro_mean_is_bias() {
    let config = JumpConfig::paper_like(Side::Right, 11);
    let jump = simulate(&config).unwrap();
    let windows = &jump.phases.static_windows;
    assert_eq!(windows.len(), 2);
    let (start, end) = windows[1];
    assert!((end - start - 20.0).abs() <= 3.0 + 1e-9, "{start} {end}");
    assert_eq!(windows[0], (0.0, jump.phases.inrun_start));
    let sigma = config.noise.gyro;
    for &(from, to) in windows {
        let ks: Vec<_> = in_window(&jump.time, from, to).collect();
        let first = jump.attitude[ks[0]];
        let n = ks.len() as f64;
        let mut mean = Vector3::zeros();
        let mut accel = Vector3::zeros();
        for &k in &ks {
            assert_eq!(jump.attitude[k], first);
            assert_eq!(jump.body_rate[k], [0.0; 3]);
            mean += Vector3::from(jump.gyro[k]) / n;
            accel += Vector3::from(jump.accel[k]) / n;
        }
        let err = mean - Vector3::from(config.errors.gyro_bias);
        for i in 0..3 {
            assert!(err[i].abs() < 4.0 * sigma / n.sqrt(), "axis {i}: {err}");
        }
        assert!((accel.norm() - GRAVITY).abs() < 0.02, "{accel}");
    }
}

#[test]
fn sim_magnetometer_norm_is_field_norm_without_errors() {
    let config = quiet(jittered(Side::Left, 3));
    let jump = simulate(&config).unwrap();
    let field = Vector3::from(config.field_ned);
    for (k, m) in jump.mag.iter().enumerate() {
        assert!(
            (Vector3::from(*m).norm() - field.norm()).abs() < 1e-9,
            "k = {k}"
        );
    }
    // Direction, not only norm: the first sample is M_BI(0, −γ, 0) M_IN m_N.
    let expected = m_bi(0.0, -config.hill.gamma, 0.0) * m_in(config.hill.azimuth) * field;
    assert!((Vector3::from(jump.mag[0]) - expected).norm() < 1e-12);
    // Sensor errors show up in the norm, so the check above is not vacuous.
    let biased = simulate(&quiet(JumpConfig::paper_like(Side::Left, 3))).unwrap();
    let spread = biased
        .mag
        .iter()
        .map(|m| Vector3::from(*m).norm())
        .fold((f64::MAX, f64::MIN), |(lo, hi), v| (lo.min(v), hi.max(v)));
    assert!(spread.1 - spread.0 > 10.0, "{spread:?}");
}

#[test]
fn sim_is_deterministic_per_seed() {
    let a = simulate(&JumpConfig::paper_like(Side::Left, 9)).unwrap();
    let b = simulate(&JumpConfig::paper_like(Side::Left, 9)).unwrap();
    assert_eq!(a, b);
    let c = simulate(&JumpConfig::paper_like(Side::Left, 10)).unwrap();
    assert_ne!(a.gyro, c.gyro);
    assert_ne!(a.attitude, c.attitude, "jitter varies the jump");
    assert_ne!(a.phases, c.phases);
    // Without jitter only the noise depends on the seed.
    let d = simulate(&JumpConfig {
        seed: 1,
        ..JumpConfig::default()
    })
    .unwrap();
    let e = simulate(&JumpConfig {
        seed: 2,
        ..JumpConfig::default()
    })
    .unwrap();
    assert_eq!(d.attitude, e.attitude);
    assert_ne!(d.gyro, e.gyro);
    assert_ne!(d.mag, e.mag);
}

#[test]
fn sim_invalid_configs_name_the_field() {
    let base = JumpConfig::default();
    let cases: Vec<(&str, JumpConfig)> = vec![
        (
            "rate",
            JumpConfig {
                rate: 0.0,
                ..base.clone()
            },
        ),
        (
            "rate",
            JumpConfig {
                rate: f64::NAN,
                ..base.clone()
            },
        ),
        (
            "rate",
            JumpConfig {
                rate: 1e9,
                ..base.clone()
            },
        ),
        ("timeline.ramp", {
            let mut c = base.clone();
            c.timeline.ramp = -1.0;
            c
        }),
        ("timeline.flight", {
            let mut c = base.clone();
            c.timeline.flight = 0.0;
            c
        }),
        ("timeline.ground_static", {
            let mut c = base.clone();
            c.timeline.ground_static = -0.5;
            c
        }),
        ("hill.gamma", {
            let mut c = base.clone();
            c.hill.gamma = c.hill.alpha;
            c
        }),
        ("hill.alpha", {
            let mut c = base.clone();
            c.hill.alpha = -0.1;
            c
        }),
        ("hill.gamma", {
            let mut c = base.clone();
            c.hill.gamma = 80.0 * DEG;
            c
        }),
        ("motion.v_yaw", {
            let mut c = base.clone();
            c.motion.v_yaw = 1.0;
            c
        }),
        ("field_ned", {
            let mut c = base.clone();
            c.field_ned[2] = f64::INFINITY;
            c
        }),
        ("errors.mag_scale", {
            let mut c = base.clone();
            c.errors.mag_scale[1] = -1.0;
            c
        }),
        ("noise.gyro", {
            let mut c = base.clone();
            c.noise.gyro = -0.01;
            c
        }),
    ];
    for (field, config) in cases {
        let err = simulate(&config).unwrap_err();
        assert_eq!(err.field, field, "{err}");
        assert!(err.to_string().contains(field));
    }
    // Zero-length optional phases are valid and drop their static window.
    let mut c = base.clone();
    c.timeline.start_still = 0.0;
    let jump = simulate(&c).unwrap();
    assert_eq!(jump.phases.inrun_start, 0.0);
    assert_eq!(jump.phases.static_windows.len(), 1);
}

#[test]
fn sim_paper_like_errors_in_documented_ranges() {
    let mut signs = [0usize; 2];
    for seed in 0..20 {
        for side in [Side::Left, Side::Right] {
            let e = JumpConfig::paper_like(side, seed).errors;
            for i in 0..3 {
                let g = e.gyro_bias[i].abs() / DEG;
                assert!((10.0..=15.0).contains(&g), "{g}");
                assert!((20.0..=30.0).contains(&e.mag_bias[i].abs()));
                assert!((0.05..=0.10).contains(&e.mag_scale[i].abs()));
                signs[usize::from(e.gyro_bias[i] > 0.0)] += 1;
            }
        }
    }
    assert!(signs[0] > 20 && signs[1] > 20, "{signs:?}");
}

/// Realism of the truth over many jittered jumps: bounded pitch, phase lengths, landing pitch,
/// stop-turn swing.
#[test]
fn sim_truth_stays_realistic_under_jitter() {
    for seed in 0..12 {
        let config = jittered(
            if seed % 2 == 0 {
                Side::Left
            } else {
                Side::Right
            },
            seed,
        );
        let jump = simulate(&config).unwrap();
        let p = &jump.phases;
        let max_pitch = jump.attitude.iter().map(|a| a[1].abs()).fold(0.0, f64::max);
        assert!(max_pitch <= 60.0 * DEG, "seed {seed}: {}", max_pitch / DEG);
        let table = p.takeoff - p.table_start;
        let flight = p.landing - p.takeoff;
        assert!((0.3..=0.5).contains(&table), "{table}");
        assert!((2.0..=4.0).contains(&flight), "{flight}");
        let k_land = jump.time.partition_point(|&t| t < p.landing);
        let landing_pitch = jump.attitude[k_land][1] / DEG;
        assert!((-37.0..=-30.0).contains(&landing_pitch), "{landing_pitch}");
        let after: Vec<_> = jump.attitude[k_land..].iter().map(|a| a[2]).collect();
        let swing = after.iter().fold(0.0f64, |m, y| m.max(y.abs()));
        assert!(swing > 60.0 * DEG, "seed {seed}: {}", swing / DEG);
    }
}

#[test]
fn sim_speed_and_accelerometer_are_plausible() {
    let config = quiet(JumpConfig::default());
    let plan = Plan::new(&config);
    let jump = simulate(&config).unwrap();
    let mut glide = Glide::default();
    let dt = 1.0 / config.rate;
    let (mut takeoff_speed, mut max_speed) = (0.0, 0.0f64);
    for (&t, a) in jump.time.iter().zip(&jump.attitude) {
        let w = body_rate(*a, plan.attitude(t).1);
        glide.specific_force(&plan, t, dt, a[1], w, &m_bi(a[0], a[1], a[2]));
        if t < plan.takeoff {
            takeoff_speed = glide.speed;
        }
        max_speed = max_speed.max(glide.speed);
    }
    assert!((22.0..=28.0).contains(&takeoff_speed), "{takeoff_speed}");
    assert!(max_speed < 35.0, "{max_speed}");
    assert_eq!(glide.speed, 0.0, "the stop turn stops the skier");

    let p = &jump.phases;
    let f = |k: usize| Vector3::from(jump.accel[k]);
    let g = config.hill.gamma;
    for k in in_window(&jump.time, p.inrun_start + 0.1, p.transition_start) {
        assert!(
            f(k).x < 0.0 && f(k).x > -2.0,
            "friction and drag only: {}",
            f(k)
        );
        assert!((f(k).z + GRAVITY * g.cos()).abs() < 1e-9);
    }
    let transition_load = in_window(&jump.time, p.transition_start, p.table_start)
        .map(|k| -f(k).z)
        .fold(0.0, f64::max);
    assert!(transition_load > 1.2 * GRAVITY, "{transition_load}");
    let flight: Vec<_> = in_window(&jump.time, p.takeoff + 0.01, p.landing - 0.01).collect();
    let mean_flight = flight.iter().map(|&k| f(k).norm()).sum::<f64>() / flight.len() as f64;
    assert!(mean_flight < 0.8 * GRAVITY, "near free fall: {mean_flight}");
    let impact = in_window(&jump.time, p.landing, p.landing + 0.3)
        .map(|k| f(k).norm())
        .fold(0.0, f64::max);
    assert!(impact > 2.0 * GRAVITY, "{impact}");
}

#[test]
fn no_flaws_keep_the_recording_and_flaws_do_what_they_say() {
    let jump = simulate(&JumpConfig::paper_like(Side::Right, 3)).unwrap();
    let same = with_flaws(&jump, &Flaws::default());
    assert_eq!(same.recording, jump);
    assert_eq!(same.kept, (0..jump.time.len()).collect::<Vec<_>>());
    assert!(same.disturbance.iter().flatten().all(|&d| d == 0.0));

    let (from, to) = jump.stop_turn;
    let anomaly = Anomaly {
        start: 5.0,
        duration: 2.0,
        field: [10.0, -20.0, 5.0],
    };
    let flaws = Flaws {
        gaps: vec![(10.0, 10.3)],
        drop_probability: 0.01,
        clip: Some(Clip {
            limit: 0.5,
            from,
            to,
        }),
        anomalies: vec![anomaly],
        seed: 9,
    };
    let f = with_flaws(&jump, &flaws);
    let n = jump.time.len();
    let lost: Vec<usize> = (0..n).filter(|k| !f.kept.contains(k)).collect();
    let in_gap = lost
        .iter()
        .filter(|&&k| (10.0..10.3).contains(&jump.time[k]))
        .count();
    assert_eq!(in_gap, 30, "every sample of the gap");
    let dropped = (lost.len() - in_gap) as f64 / n as f64;
    assert!((0.007..0.013).contains(&dropped), "{dropped}");
    assert!(f.kept[0] == 0 && *f.kept.last().unwrap() == n - 1);
    let s = Vector3::from(jump.errors.mag_scale).add_scalar(1.0);
    for (i, &k) in f.kept.iter().enumerate() {
        let t = jump.time[k];
        for a in 0..3 {
            let (raw, got) = (jump.gyro[k][a], f.recording.gyro[i][a]);
            let clips = t >= from && t < to && raw.abs() >= 0.5;
            assert_eq!(f.clipped[i][a], clips);
            assert_eq!(got, if clips { 0.5f64.copysign(raw) } else { raw });
        }
        let [r, p, y] = jump.attitude[k];
        let d =
            s.component_mul(&(m_bi(r, p, y) * Vector3::from(anomaly.field))) * anomaly.envelope(t);
        for a in 0..3 {
            assert!((f.recording.mag[i][a] - jump.mag[k][a] - d[a]).abs() < 1e-12);
        }
    }
    assert!(f.clipped.iter().flatten().any(|&c| c));
    // Full inside, nothing outside, smooth rises of 15 % of the duration.
    assert_eq!(anomaly.envelope(6.0), 1.0);
    assert_eq!(anomaly.envelope(4.99), 0.0);
    assert_eq!(anomaly.envelope(7.01), 0.0);
    assert!((anomaly.envelope(5.15) - 0.5).abs() < 1e-12);
    assert!(anomaly.envelope(5.01) < 0.01);
}
