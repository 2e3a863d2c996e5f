//! The generated code, pinned: snapshots of both models and the ski model's operation counts.

use telemark_codegen::model::ModelGraph;
use telemark_models::{OpCount, by_name};

fn source(name: &str) -> String {
    std::fs::read_to_string(format!("{}/defs/{name}.model", env!("CARGO_MANIFEST_DIR")))
        .expect("definition is readable")
}

fn generated(name: &str) -> String {
    telemark_codegen::generate_model(&source(name))
        .expect("definition is valid")
        .pretty()
}

#[test]
fn ski_euler_code_is_pinned() {
    insta::assert_snapshot!(generated("ski_euler"));
}

#[test]
fn quaternion_attitude_code_is_pinned() {
    insta::assert_snapshot!(generated("quaternion_attitude"));
}

#[test]
fn ski_euler_acc_code_is_pinned() {
    insta::assert_snapshot!(generated("ski_euler_acc"));
}

#[test]
fn ski_euler_gyro_scale_code_is_pinned() {
    insta::assert_snapshot!(generated("ski_euler_gyro_scale"));
}

#[test]
fn imu_9d_code_is_pinned() {
    insta::assert_snapshot!(generated("imu_9d"));
}

#[test]
fn imu_9d_nav_code_is_pinned() {
    insta::assert_snapshot!(generated("imu_9d_nav"));
}

#[test]
fn generation_is_deterministic() {
    assert_eq!(generated("ski_euler"), generated("ski_euler"));
}

const fn ops(adds: u32, muls: u32, divs: u32, calls: u32) -> OpCount {
    OpCount {
        adds,
        muls,
        divs,
        calls,
    }
}

#[test]
fn ski_euler_operation_counts_are_pinned() {
    let pinned = [
        ("f", ops(6, 5, 1, 4)),
        ("g", ops(12, 15, 0, 6)),
        ("dfdx", ops(5, 9, 3, 4)),
        ("dfdu", ops(0, 2, 2, 4)),
        ("dfdp", ops(0, 2, 2, 4)),
        ("dgdx", ops(11, 28, 0, 6)),
        ("dgdp", ops(6, 12, 0, 6)),
        ("d2fdxdx", ops(8, 13, 3, 4)),
        ("d2fdxdp", ops(2, 6, 7, 4)),
        ("d2fdudx", ops(2, 6, 7, 4)),
        ("d2fdudp", ops(0, 0, 0, 0)),
        ("d2gdxdx", ops(13, 39, 0, 6)),
        ("d2gdxdp", ops(8, 20, 0, 6)),
        ("step", ops(21, 43, 7, 6)),
        ("dynamics", ops(7, 12, 7, 4)),
        ("dynamics_second", ops(14, 24, 7, 4)),
        ("dfdx_dx_along", ops(11, 19, 4, 4)),
    ];
    let model = by_name("ski_euler").expect("ski_euler is defined");
    let got: Vec<(&str, OpCount)> = model.functions().iter().map(|f| (f.name, f.ops)).collect();
    assert_eq!(got, pinned);
}

/// The quality target: the EKF's per-sample set — f, g, ∂f/∂x, ∂f/∂(gyro bias), ∂g/∂x,
/// ∂g/∂(mag scale), ∂g/∂(mag bias) — in at most 100 operations, and at most 128 with
/// ∂(∂f/∂x)/∂x·v (the best published generators need 102 and 132).
/// Operation counts of the quality-target set without and with the second-order term.
fn quality_target_counts(source: &str) -> (u32, u32) {
    let mut m = ModelGraph::from_source(source).expect("valid");
    let names: Vec<String> = m
        .definition
        .parameters
        .iter()
        .map(|p| p.name.clone())
        .collect();
    let np = names.len();
    let columns = |prefix: &str| -> Vec<usize> {
        (0..np).filter(|k| names[*k].starts_with(prefix)).collect()
    };
    let mut set = Vec::new();
    for block in ["f", "g", "dfdx", "dgdx"] {
        set.extend(m.block(block));
    }
    let (dfdp, dgdp) = (m.block("dfdp"), m.block("dgdp"));
    for i in 0..3 {
        set.extend(columns("gyro_bias").iter().map(|k| dfdp[i * np + k]));
    }
    for i in 0..6 {
        set.extend(columns("mag_scale").iter().map(|k| dgdp[i * np + k]));
        set.extend(columns("mag_bias").iter().map(|k| dgdp[i * np + k]));
    }
    let first = m.count(&set).total();
    set.extend(m.dfdx_dx_along());
    (first, m.count(&set).total())
}

#[test]
fn ski_euler_beats_the_quality_target() {
    assert_eq!(quality_target_counts(&source("ski_euler")), (77, 99));
}

#[test]
fn expanded_dcm_formulation_also_beats_the_quality_target() {
    let path = format!(
        "{}/tests/fixtures/ski_expanded.model",
        env!("CARGO_MANIFEST_DIR")
    );
    let expanded = std::fs::read_to_string(path).expect("fixture is readable");
    let (first, second) = quality_target_counts(&expanded);
    assert_eq!((first, second), (98, 121));
    assert!(first <= 100 && second <= 128);
}
