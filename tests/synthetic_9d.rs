//! Synthetic 9-axis recordings with known truth, written in BROAD's format (`data/broad/`), so
//! that `telemark estimate` without a hill and `telemark score` run on them as on the real
//! trials: the sensor rests, turns for 40 s (about all its axes, or about one with a wobble) and
//! rests again, with gyro biases and scale factors, and a magnetometer with biases, a soft-iron
//! matrix and a delay behind the gyro. `imu_9d` describes such a sensor exactly, so its estimates must find the errors within their
//! Cramér-Rao σ and the attitude within its reported σ; the report gives the initial attitude's
//! σ as heading, inclination and total, and its captions name only what it shows. The same holds
//! for a sensor ten times quieter, a recording that starts in motion and one without a rest.

use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::Path;
use std::process::Command;

use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};

const RATE_HZ: f64 = 100.0;
const REST_S: f64 = 8.0;
const MOTION_S: f64 = 40.0;
/// Sub-steps of the truth's integration per sample.
const SUBSTEPS: usize = 20;
const GRAVITY: f64 = 9.81;

type Quat = [f64; 4];

fn quat_mul(a: Quat, b: Quat) -> Quat {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

/// `q* v q`: a reference-frame vector in the sensor frame, for `v_ref = q v_sensor q*`.
fn to_sensor(q: Quat, v: [f64; 3]) -> [f64; 3] {
    let conj = [q[0], -q[1], -q[2], -q[3]];
    let r = quat_mul(quat_mul(conj, [0.0, v[0], v[1], v[2]]), q);
    [r[1], r[2], r[3]]
}

/// In motion, the time since it began and a raised-cosine ramp from 0 to 1 over `width`
/// seconds at both of its ends; `None` at rest.
fn motion_envelope(t: f64, width: f64) -> Option<(f64, f64)> {
    let s = t - REST_S;
    if !(0.0..=MOTION_S).contains(&s) {
        return None;
    }
    let ramp = |x: f64| {
        if x >= width {
            1.0
        } else {
            0.5 - 0.5 * (PI * x / width).cos()
        }
    };
    Some((s, ramp(s) * ramp(MOTION_S - s)))
}

/// The body rate, rad/s: zero at rest, and in motion three incommensurate sines of these
/// amplitudes under a half-second raised-cosine ramp.
fn body_rate(t: f64, amplitude: [f64; 3]) -> [f64; 3] {
    let Some((s, envelope)) = motion_envelope(t, 0.5) else {
        return [0.0; 3];
    };
    let wave = |amp: f64, hz: f64, phase: f64| amp * (2.0 * PI * hz * s + phase).sin();
    [
        envelope * wave(amplitude[0], 0.13, 0.3),
        envelope * wave(amplitude[1], 0.21, 1.1),
        envelope * wave(amplitude[2], 0.17, 2.0),
    ]
}

/// Advances `q` over `h` at the constant body rate `w` (the exact rotation).
fn advance(q: Quat, w: [f64; 3], h: f64) -> Quat {
    let norm = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
    let half = 0.5 * norm * h;
    let (s, c) = if norm > 0.0 {
        (half.sin() / norm, half.cos())
    } else {
        (0.0, 1.0)
    };
    let next = quat_mul(q, [c, s * w[0], s * w[1], s * w[2]]);
    let n = next.iter().map(|v| v * v).sum::<f64>().sqrt();
    next.map(|v| v / n)
}

/// The sensor's true errors, named as `imu_9d` names them.
const TRUE_ERRORS: [(&str, f64); 16] = [
    ("gyro_bias_x", 0.012),
    ("gyro_bias_y", -0.018),
    ("gyro_bias_z", 0.009),
    ("gyro_scale_x", 0.006),
    ("gyro_scale_y", -0.004),
    ("gyro_scale_z", 0.008),
    ("mag_bias_x", 1.5),
    ("mag_bias_y", -2.0),
    ("mag_bias_z", 0.8),
    ("mag_scale_y", 0.02),
    ("mag_scale_z", -0.015),
    ("mag_xy", 0.01),
    ("mag_xz", -0.008),
    ("mag_yz", 0.006),
    ("field_magnitude", 48.0),
    ("mag_delay", 0.005),
];
const DIP_DEG: f64 = 65.0;

fn error(name: &str) -> f64 {
    TRUE_ERRORS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, v)| *v)
        .expect("a true error")
}

/// What is done to the recording of a sensor `imu_9d` describes.
#[derive(Clone, Copy)]
struct Variant {
    /// Divides the sensors' white noise (0.004 rad/s, 0.03 m/s², 0.3 µT at 1).
    quiet: f64,
    /// Only the samples within it (s) are written.
    span: (f64, f64),
    /// A field added to the magnetometer's readings in the first rest, µT in the sensor frame.
    first_rest_field: [f64; 3],
    /// Amplitude of the sensor's translation in motion, m (a hand that sways as it turns).
    sway: f64,
    /// The accelerometer's reading is the mean over the interval before its sample, as
    /// `imu_9d_nav` reads its input, instead of the value at its time, as `imu_9d` reads its
    /// output.
    acc_mean_before: bool,
}

/// The whole recording (rest, motion, rest) of a sensor with BROAD's noise.
const PLAIN: Variant = Variant {
    quiet: 1.0,
    span: (0.0, f64::INFINITY),
    first_rest_field: [0.0; 3],
    sway: 0.0,
    acc_mean_before: false,
};

/// The sensor's position in NED, m: in motion three incommensurate sines of amplitude `sway`
/// under a one-second ramp squared (so that the acceleration, too, starts and ends smoothly).
fn position(t: f64, sway: f64) -> [f64; 3] {
    let Some((s, ramp)) = motion_envelope(t, 1.0) else {
        return [0.0; 3];
    };
    let envelope = ramp * ramp;
    let wave = |hz: f64, phase: f64| sway * envelope * (2.0 * PI * hz * s + phase).sin();
    [wave(0.31, 0.4), wave(0.23, 1.3), 0.5 * wave(0.37, 2.2)]
}

/// The sensor's acceleration in NED, m/s², by central differences of [`position`] (exact to
/// 1e-6 m/s² at these frequencies).
fn acceleration(t: f64, sway: f64) -> [f64; 3] {
    let h = 1e-3;
    let (a, b, c) = (
        position(t - h, sway),
        position(t, sway),
        position(t + h, sway),
    );
    std::array::from_fn(|i| (a[i] - 2.0 * b[i] + c[i]) / (h * h))
}

/// A reading as `#[sampled(mean_before)]` reads it: the mean over the interval before sample `k`
/// of `signal(t, j)` at the midpoints `t` of the truth's sub-steps `j` (where the rates that
/// turned it were taken); the first sample's is its first sub-step's.
fn mean_before(k: usize, signal: impl Fn(f64, usize) -> [f64; 3]) -> [f64; 3] {
    let dt = 1.0 / (RATE_HZ * SUBSTEPS as f64);
    let steps = k.saturating_sub(1) * SUBSTEPS..(k * SUBSTEPS).max(1);
    let mut mean = [0.0; 3];
    for j in steps.clone() {
        for (m, s) in mean.iter_mut().zip(signal((j as f64 + 0.5) * dt, j)) {
            *m += s / steps.len() as f64;
        }
    }
    mean
}

/// Writes the recording in BROAD's columns, the truth in its ENU convention.
fn write_recording(path: &Path, amplitude: [f64; 3], variant: Variant) {
    let Variant {
        quiet,
        span,
        first_rest_field,
        sway,
        acc_mean_before,
    } = variant;
    let n = ((2.0 * REST_S + MOTION_S) * RATE_HZ) as usize;
    let h = 1.0 / RATE_HZ;
    let mut rng = StdRng::seed_from_u64(24);
    let gyro_noise = Normal::new(0.0, 0.004 / quiet).expect("σ");
    let acc_noise = Normal::new(0.0, 0.03 / quiet).expect("σ");
    let mag_noise = Normal::new(0.0, 0.3 / quiet).expect("σ");
    let dip = DIP_DEG.to_radians();
    let field_ned = [
        error("field_magnitude") * dip.cos(),
        0.0,
        error("field_magnitude") * dip.sin(),
    ];
    // Sensor to NED: lying tilted and turned away from north at the start.
    let start = quat_mul(
        quat_mul(
            [0.8f64.cos(), 0.0, 0.0, 0.8f64.sin()],
            [0.1f64.cos(), 0.1f64.sin(), 0.0, 0.0],
        ),
        [0.05f64.cos(), 0.0, 0.05f64.sin(), 0.0],
    );
    // The truth at every sub-step, for the magnetometer's delayed attitude.
    let mut fine = vec![start];
    for j in 0..(n - 1) * SUBSTEPS {
        let t = (j as f64 + 0.5) * h / SUBSTEPS as f64;
        let q = advance(
            *fine.last().expect("one"),
            body_rate(t, amplitude),
            h / SUBSTEPS as f64,
        );
        fine.push(q);
    }
    let delay_steps = (error("mag_delay") * RATE_HZ * SUBSTEPS as f64).round() as usize;
    // NED to BROAD's ENU, v_ENU = q_c v_NED q_c*.
    let to_enu = [0.0, 0.5f64.sqrt(), 0.5f64.sqrt(), 0.0];
    // The errors per axis, in the model's form.
    let per_axis = |prefix: &str| ["x", "y", "z"].map(|a| error(&format!("{prefix}_{a}")));
    let (gyro_scale, gyro_bias, mag_bias) = (
        per_axis("gyro_scale"),
        per_axis("gyro_bias"),
        per_axis("mag_bias"),
    );
    let (sy, sz) = (error("mag_scale_y"), error("mag_scale_z"));
    let (cxy, cxz, cyz) = (error("mag_xy"), error("mag_xz"), error("mag_yz"));
    let mut csv = String::from(
        "time_s,gyro_x,gyro_y,gyro_z,acc_x,acc_y,acc_z,mag_x,mag_y,mag_z,truth_qw,truth_qx,truth_qy,truth_qz,movement\n",
    );
    for k in 0..n {
        let t = k as f64 * h;
        let q = fine[k * SUBSTEPS];
        let w = mean_before(k, |t, _| body_rate(t, amplitude));
        let gyro: [f64; 3] = std::array::from_fn(|i| {
            (1.0 + gyro_scale[i]) * w[i] + gyro_bias[i] + gyro_noise.sample(&mut rng)
        });
        let specific_force_at = |t: f64, q: Quat| {
            let a = acceleration(t, sway);
            to_sensor(q, [a[0], a[1], a[2] - GRAVITY])
        };
        let specific_force = if acc_mean_before {
            mean_before(k, |t, j| {
                let sum: Quat = std::array::from_fn(|i| fine[j][i] + fine[j + 1][i]);
                let norm = sum.iter().map(|v| v * v).sum::<f64>().sqrt();
                specific_force_at(t, sum.map(|v| v / norm))
            })
        } else {
            specific_force_at(t, q)
        };
        let acc = specific_force.map(|a| a + acc_noise.sample(&mut rng));
        let b = to_sensor(fine[(k * SUBSTEPS).saturating_sub(delay_steps)], field_ned);
        let soft = [
            b[0] + cxy * b[1] + cxz * b[2],
            cxy * b[0] + (1.0 + sy) * b[1] + cyz * b[2],
            cxz * b[0] + cyz * b[1] + (1.0 + sz) * b[2],
        ];
        let disturbance = if t < REST_S {
            first_rest_field
        } else {
            [0.0; 3]
        };
        let mag: [f64; 3] = std::array::from_fn(|i| {
            soft[i] + mag_bias[i] + disturbance[i] + mag_noise.sample(&mut rng)
        });
        let truth = quat_mul(to_enu, q);
        let moving = (REST_S..=REST_S + MOTION_S).contains(&t);
        if t < span.0 || t > span.1 {
            continue;
        }
        write!(csv, "{t}").expect("write");
        for v in gyro.iter().chain(&acc).chain(&mag).chain(&truth) {
            write!(csv, ",{v}").expect("write");
        }
        writeln!(csv, ",{}", u8::from(moving)).expect("write");
    }
    std::fs::write(path, csv).expect("recording written");
}

fn telemark(args: &[&str]) {
    let out = Command::new(env!("CARGO_BIN_EXE_telemark"))
        .args(args)
        .output()
        .expect("the binary runs");
    assert!(
        out.status.success(),
        "telemark {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Simulates a recording whose motion turns at these amplitudes, estimates it with `imu_9d`,
/// scores it, and checks the errors, the attitude and the report.
fn errors_and_attitude_within_their_sigma(amplitude: [f64; 3], variant: Variant) {
    let dir = tempfile::tempdir().expect("temp dir");
    let recording = dir.path().join("synthetic.csv");
    write_recording(&recording, amplitude, variant);
    check_estimate(&recording, &dir.path().join("est"), "imu_9d", variant);
}

/// Estimates `recording` with `model` into `out`, scores it, checks the errors (those of
/// [`TRUE_ERRORS`], and gravity for a model that estimates it), the attitude and the report, and
/// returns `score.json`.
fn check_estimate(
    recording: &Path,
    out: &Path,
    model: &str,
    variant: Variant,
) -> serde_json::Value {
    let (rec, est) = (
        recording.to_str().expect("utf-8"),
        out.to_str().expect("utf-8"),
    );
    telemark(&["estimate", rec, "--out", est, "--model", model]);
    telemark(&["score", rec, est]);

    let read = |name: &str| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(out.join(name)).expect(name)).expect(name)
    };
    let params = read("params.json");
    assert_eq!(params["converged"], true, "not converged");
    // A disturbed first rest is left out whole, and nothing else is.
    let disturbed: Vec<(f64, f64)> = params["magnetic_disturbances"]
        .as_array()
        .expect("a list")
        .iter()
        .map(|d| {
            (
                d["from_s"].as_f64().expect("s"),
                d["to_s"].as_f64().expect("s"),
            )
        })
        .collect();
    if variant.first_rest_field != [0.0; 3] {
        assert!(
            disturbed.len() == 1 && disturbed[0].0 < 0.5 && disturbed[0].1 > REST_S - 0.5,
            "{disturbed:?}"
        );
    }
    let entry = |name: &str| {
        params["parameters"]
            .as_array()
            .expect("a list")
            .iter()
            .find(|e| e["name"] == name)
            .unwrap_or_else(|| panic!("{name} estimated"))
            .clone()
    };
    let mut worst: f64 = 0.0;
    // The dip as params.json gives it, in degrees.
    let mut truths = TRUE_ERRORS.to_vec();
    truths.push(("field_dip", DIP_DEG));
    if model == "imu_9d_nav" {
        truths.push(("gravity", GRAVITY));
    }
    for &(name, truth) in &truths {
        let e = entry(name);
        let (value, std) = (
            e["value"].as_f64().expect("value"),
            e["std"].as_f64().expect("σ"),
        );
        let z = (value - truth) / std;
        println!("{name}: {value:.6} ± {std:.6} (truth {truth}, {z:+.2} σ)");
        worst = worst.max(z.abs());
    }
    // 17 or 18 estimates: beyond 4 σ in any of them is a 1 in 1 000 event for honest σ.
    assert!(worst < 4.0, "an error estimate {worst:.1} σ from the truth");

    let score = read("score.json");
    let total = &score["total"];
    let (rmse, normalised) = (
        total["rmse_deg"].as_f64().expect("rmse"),
        total["rms_normalised"].as_f64().expect("normalised"),
    );
    println!("attitude: RMS error {rmse:.3}°, RMS(error/σ) {normalised:.2}");
    assert!(rmse < 0.5, "RMS attitude error {rmse}°");
    assert!(
        (0.5..=2.0).contains(&normalised),
        "RMS(error/σ) {normalised}"
    );

    // The report's σ of the initial attitude: the heading, inclination and total of the first
    // sample, since the quaternion's own σ say little.
    let svg = std::fs::read_to_string(out.join("report.svg")).expect("report.svg");
    for label in ["heading", "inclination", "total"] {
        assert!(
            svg.contains(&format!(">\n{label}\n</text>")),
            "no {label} bar"
        );
    }
    assert!(!svg.contains(">\nno parameters\n</text>"));
    // A recording without a hill has neither pseudo attitude measurements nor phases.
    assert!(svg.contains("(a) Euler angles: estimate ± 1σ"));
    let rests = variant.span.0 < REST_S || variant.span.1 > REST_S + MOTION_S;
    assert_eq!(
        svg.contains("(a) Euler angles: estimate ± 1σ, static windows"),
        rests,
        "the caption names the rests exactly where there are some"
    );
    assert!(!svg.contains("pseudo measurement"), "a legend for nothing");
    score
}

#[test]
fn a_tumbling_sensor_gives_its_true_errors_and_attitude_within_their_sigma() {
    errors_and_attitude_within_their_sigma([1.6, 1.3, 1.9], PLAIN);
}

/// A sensor that sways by 0.3 m as it turns (1 m/s² of its own acceleration, 6° of tilt if read
/// as gravity): `imu_9d_nav` integrates the accelerometer and finds the errors, gravity and the
/// attitude within their σ, its inclination well below `imu_9d`'s, which takes the sway for
/// noise. Each model gets the accelerometer it describes (the same motion and noise).
#[test]
fn a_swaying_sensor_navigated_gives_its_true_errors_and_a_better_inclination() {
    let dir = tempfile::tempdir().expect("temp dir");
    let (recording, averaged) = (
        dir.path().join("synthetic.csv"),
        dir.path().join("mean.csv"),
    );
    let variant = Variant { sway: 0.3, ..PLAIN };
    write_recording(&recording, [1.6, 1.3, 1.9], variant);
    let variant = Variant {
        acc_mean_before: true,
        ..variant
    };
    write_recording(&averaged, [1.6, 1.3, 1.9], variant);
    let inclination = |score: &serde_json::Value| {
        score["inclination"]["rmse_deg"]
            .as_f64()
            .expect("inclination")
    };
    let navigated = check_estimate(&averaged, &dir.path().join("nav"), "imu_9d_nav", variant);
    let plain = dir.path().join("plain");
    let (rec, est) = (
        recording.to_str().expect("utf-8"),
        plain.to_str().expect("utf-8"),
    );
    telemark(&["estimate", rec, "--out", est]);
    telemark(&["score", rec, est]);
    let score: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(plain.join("score.json")).expect("score"))
            .expect("score.json");
    println!(
        "inclination: imu_9d_nav {:.3}°, imu_9d {:.3}°",
        inclination(&navigated),
        inclination(&score)
    );
    assert!(inclination(&navigated) <= 0.6 * inclination(&score));
}

/// Recorded from 2 s into the motion: the attitude at the final rest is carried back to the
/// first sample by the gyro (without it the quaternion started at zero, and the estimate could
/// not start).
#[test]
fn a_recording_that_starts_in_motion_gives_its_true_errors_and_attitude_too() {
    let span = (REST_S + 2.0, f64::INFINITY);
    errors_and_attitude_within_their_sigma([1.6, 1.3, 1.9], Variant { span, ..PLAIN });
}

/// No rest at all: the gyro biases start at zero, the attitude from the first half second of
/// readings as if the sensor were still.
#[test]
fn a_recording_without_a_rest_gives_its_true_errors_and_attitude_too() {
    let span = (REST_S + 2.0, REST_S + MOTION_S - 2.0);
    errors_and_attitude_within_their_sigma([1.6, 1.3, 1.9], Variant { span, ..PLAIN });
}

/// A sensor ten times quieter than BROAD's: the variance of the quaternion's norm, pinned by
/// precise readings and contracted by the dynamics, falls to the rounding of the covariance's
/// products within seconds, which once made the smoother fail at the initial guess.
#[test]
fn a_sensor_ten_times_quieter_gives_its_true_errors_and_attitude_within_their_sigma() {
    let quiet = 10.0;
    errors_and_attitude_within_their_sigma([1.6, 1.3, 1.9], Variant { quiet, ..PLAIN });
}

/// Turning about one axis with a wobble of 0.1 rad/s about the others, as a sensor on a vehicle
/// or on a board sliding flat: the couplings of the turning axis are still found. (Without any
/// wobble, as on a turntable, the magnetometer cannot be calibrated along that axis: the field's
/// vertical part, the bias, scale and couplings of that axis are one unknown, and the estimate
/// does not converge, with or without the couplings.)
#[test]
fn a_sensor_turning_about_one_axis_with_a_wobble_gives_its_true_errors_too() {
    errors_and_attitude_within_their_sigma([0.1, 0.1, 1.9], PLAIN);
}

/// Put down on a steel table first: a steady 11.5 µT added to the field in the first rest,
/// which the rest of the recording contradicts (12° of heading error, not converged, before
/// stop 26). A further start leaves that rest's readings out, and the gating keeps them out.
#[test]
fn a_sensor_first_put_down_where_the_field_is_disturbed_gives_its_true_errors_too() {
    let first_rest_field = [8.0, -5.0, 6.0];
    errors_and_attitude_within_their_sigma(
        [1.6, 1.3, 1.9],
        Variant {
            first_rest_field,
            ..PLAIN
        },
    );
}

/// An accelerometer logged in g, as many IMUs log it: refused as it is, with the option named,
/// and read with `--acc-unit g` it gives the orientation of the same recording in m/s².
#[test]
fn an_accelerometer_logged_in_g_is_read_with_its_unit() {
    let dir = tempfile::tempdir().expect("temp dir");
    let in_si = dir.path().join("si.csv");
    write_recording(&in_si, [1.6, 1.3, 1.9], PLAIN);
    let text = std::fs::read_to_string(&in_si).expect("recording");
    let mut lines = text.lines();
    let mut in_g = lines.next().expect("header").to_owned() + "\n";
    for line in lines {
        let fields: Vec<String> = line
            .split(',')
            .enumerate()
            .map(|(i, v)| match i {
                4..=6 => (v.parse::<f64>().expect("a number") / 9.80665).to_string(),
                _ => v.to_owned(),
            })
            .collect();
        in_g += &(fields.join(",") + "\n");
    }
    let in_g_path = dir.path().join("g.csv");
    std::fs::write(&in_g_path, in_g).expect("written");
    let (si, g) = (
        in_si.to_str().expect("utf-8"),
        in_g_path.to_str().expect("utf-8"),
    );
    let refused = Command::new(env!("CARGO_BIN_EXE_telemark"))
        .args([
            "estimate",
            g,
            "--out",
            dir.path().join("refused").to_str().expect("utf-8"),
        ])
        .output()
        .expect("the binary runs");
    let message = String::from_utf8_lossy(&refused.stderr);
    assert!(!refused.status.success(), "accepted in the wrong unit");
    assert!(
        message.contains("they look like g given as m/s^2; use --acc-unit g"),
        "{message}"
    );
    let (out_si, out_g) = (dir.path().join("out-si"), dir.path().join("out-g"));
    telemark(&["estimate", si, "--out", out_si.to_str().expect("utf-8")]);
    telemark(&[
        "estimate",
        g,
        "--out",
        out_g.to_str().expect("utf-8"),
        "--acc-unit",
        "g",
    ]);
    let attitude = |out: &Path| -> Vec<f64> {
        std::fs::read_to_string(out.join("attitude.csv"))
            .expect("attitude.csv")
            .lines()
            .skip(1)
            .flat_map(|l| {
                l.split(',')
                    .map(|v| v.parse::<f64>().expect("a number"))
                    .collect::<Vec<_>>()
            })
            .collect()
    };
    let (a, b) = (attitude(&out_si), attitude(&out_g));
    assert_eq!(a.len(), b.len());
    let worst = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    // The readings differ by the rounding of a division and a multiplication.
    assert!(worst < 1e-6, "attitude.csv differs by up to {worst}");
}
