//! The built `telemark` binary, run as a user would.

use std::process::Command;

fn telemark(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_telemark"))
        .args(args)
        .output()
        .expect("the binary runs")
}

#[test]
fn models_lists_parameters_and_operation_counts() {
    let out = telemark(&["models"]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).expect("utf-8");
    assert!(text.contains("ski_euler: "), "{text}");
    assert!(text.contains("quaternion_attitude: "), "{text}");
    assert!(
        text.contains("gyro_bias_x    [rad/s]  initial      0  bounds [-0.6, 0.6]"),
        "{text}"
    );
    let step = text
        .lines()
        .find(|l| l.trim_start().starts_with("step "))
        .expect("a step row");
    assert!(
        step.split_whitespace()
            .last()
            .is_some_and(|t| t.parse::<u32>().is_ok())
    );
}

#[test]
fn unknown_model_is_an_error() {
    let out = telemark(&["models", "ski_quaternion"]);
    assert!(!out.status.success());
    let err = String::from_utf8(out.stderr).expect("utf-8");
    // The list is the compiled models, whatever definitions there are.
    assert!(
        err.contains("unknown model `ski_quaternion`; compiled models: ")
            && err.contains("ski_euler")
            && err.contains("imu_9d"),
        "{err}"
    );
}

#[test]
fn hills_lists_the_catalogue_with_sources() {
    let out = telemark(&["hills"]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).expect("utf-8");
    assert!(text.contains("hinterzarten-hs108: Adlerschanze"), "{text}");
    assert!(text.contains("de.wikipedia.org"), "{text}");
    let template = telemark(&["hills", "hinterzarten-hs108"]);
    assert!(template.status.success());
    let toml = String::from_utf8(template.stdout).expect("utf-8");
    assert!(toml.contains("# azimuth_deg ="), "{toml}");
}

#[test]
fn unknown_hill_lists_the_catalogue() {
    let out = telemark(&["hills", "holmenkollen"]);
    assert!(!out.status.success());
    let err = String::from_utf8(out.stderr).expect("utf-8");
    assert!(
        err.starts_with("error: unknown hill `holmenkollen`; built-in hills: hinterzarten-hs108"),
        "{err}"
    );
}

#[test]
fn simulate_writes_a_camp_that_loads() {
    use telemark::formats::{camp, phases, recording, truth};
    let dir = tempfile::tempdir().expect("temp dir");
    let out = telemark(&[
        "simulate",
        "--out",
        dir.path().to_str().expect("utf-8 path"),
        "--athletes",
        "1",
        "--jumps",
        "2",
        "--seed",
        "5",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let camp = camp::load_camp(&dir.path().join("camp.toml")).expect("the manifest loads");
    assert_eq!(camp.recordings.len(), 4, "two jumps, both skis");
    for r in &camp.recordings {
        let rec = recording::load_recording(&r.file, recording::Units::default()).expect("loads");
        let ph = phases::load_phases(r.phases.as_ref().expect("phases given")).expect("loads");
        assert!(
            ph.check_against(&rec)
                .expect("inside the recording")
                .is_empty()
        );
        let stem = r.file.with_extension("");
        let attitude =
            truth::load_truth_attitude(&stem.with_extension("truth.csv")).expect("loads");
        assert_eq!(attitude.len(), rec.time.len());
        let params =
            truth::load_true_parameters(&stem.with_extension("truth.json")).expect("loads");
        assert_eq!(params.parameters.len(), 12);
    }
}

#[test]
fn session_jumps_replace_jumps_per_recording() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().to_str().expect("utf-8 path");
    let both = telemark(&[
        "simulate",
        "--out",
        path,
        "--jumps",
        "2",
        "--session-jumps",
        "3",
    ]);
    assert!(!both.status.success());
    let err = String::from_utf8(both.stderr).expect("utf-8");
    assert!(err.contains("cannot be used with"), "{err}");
    let zero = telemark(&["simulate", "--out", path, "--session-jumps", "0"]);
    assert!(!zero.status.success(), "a session holds at least one jump");
    assert!(
        !dir.path().join("camp.toml").exists(),
        "nothing written for bad arguments"
    );
}

/// `simulate --transition-shape circular-arc` writes a jump whose transition has kinks at both
/// ends (the pitch moves at once, unlike the default minimum-jerk blend), and `phases` finds both
/// within 50 ms of the phases file's true times.
#[test]
fn simulate_a_circular_arc_transition_and_detect_it() {
    use telemark::formats::{phases::load_phases, truth::load_truth_attitude};
    let dir = tempfile::tempdir().expect("temp dir");
    let path = |name: &str| dir.path().join(name).to_str().expect("utf-8").to_owned();
    let out = telemark(&[
        "simulate",
        "--out",
        &path(""),
        "--athletes",
        "1",
        "--jumps",
        "1",
        "--seed",
        "3",
        "--transition-shape",
        "circular-arc",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let detected = path("detected.phases.toml");
    let id = "a01-j01-left";
    let out = telemark(&[
        "phases",
        &path(&format!("{id}.csv")),
        "--hill",
        &path("hill.toml"),
        "--out",
        &detected,
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let d = load_phases(std::path::Path::new(&detected)).expect("a phases file");
    let t = load_phases(&dir.path().join(format!("{id}.phases.toml"))).expect("the truth");
    assert!(
        (d.transition_start - t.transition_start).abs() < 0.05,
        "{d:?} vs {t:?}"
    );
    assert!(
        (d.table_start - t.table_start).abs() < 0.05,
        "{d:?} vs {t:?}"
    );
    // 0.1 s into an arc of ~1.6 s turning by ~24° the pitch has moved by ~1.5°; a minimum-jerk
    // blend would have moved by less than 0.1°.
    let truth = load_truth_attitude(&dir.path().join(format!("{id}.truth.csv"))).expect("truth");
    let pitch_at = |time: f64| {
        truth
            .iter()
            .find(|r| r.0 >= time)
            .expect("in the recording")
            .1[1]
    };
    let moved = pitch_at(t.transition_start + 0.1) - pitch_at(t.transition_start - 0.05);
    assert!(moved > 1.0, "pitch moved {moved}° in the first 0.1 s");
    let bad = telemark(&[
        "simulate",
        "--out",
        &path("x"),
        "--transition-shape",
        "spline",
    ]);
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        err.contains("clothoid") && err.contains("circular-arc"),
        "{err}"
    );
}

/// A reader that goes away (`telemark models | head -1`) ends the process as SIGPIPE does,
/// without a panic's message and backtrace.
#[test]
fn a_closed_stdout_ends_the_process_quietly() {
    use std::io::Read;
    use std::process::Stdio;
    let mut child = Command::new(env!("CARGO_BIN_EXE_telemark"))
        .arg("models")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the binary runs");
    drop(child.stdout.take());
    let mut stderr = String::new();
    child
        .stderr
        .take()
        .expect("stderr")
        .read_to_string(&mut stderr)
        .expect("stderr read");
    child.wait().expect("it ends");
    assert!(!stderr.contains("panicked"), "{stderr}");
}
