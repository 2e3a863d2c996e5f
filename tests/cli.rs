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
    assert!(
        err.contains(
            "unknown model `ski_quaternion`; compiled models: quaternion_attitude, ski_euler"
        ),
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
