//! Flawed recordings through the command line (issue 15): lost samples, a saturated gyro and a
//! magnetic disturbance are bridged, reported and left out; a gap longer than `--max-gap` (or
//! the camp's `max_gap`) is an error naming the file and line.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use telemark::formats::output::Params;

fn telemark(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_telemark"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A simulated camp of one jump (both skis) in `dir/camp`.
fn camp(dir: &Path) -> PathBuf {
    let camp = dir.join("camp");
    let o = telemark(&[
        "simulate",
        "--out",
        s(&camp),
        "--athletes",
        "1",
        "--jumps",
        "1",
        "--seed",
        "11",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    camp
}

/// The recording's rows (header first) with `edit` applied to the data rows: `(time, fields)`,
/// `None` drops the row.
fn rewrite(path: &Path, edit: impl Fn(f64, Vec<String>) -> Option<Vec<String>>) {
    let text = std::fs::read_to_string(path).expect("read");
    let mut lines = text.lines();
    let mut out = vec![lines.next().expect("header").to_owned()];
    for line in lines {
        let fields: Vec<String> = line.split(',').map(String::from).collect();
        let t: f64 = fields[0].parse().expect("time");
        if let Some(f) = edit(t, fields) {
            out.push(f.join(","));
        }
    }
    std::fs::write(path, out.join("\n") + "\n").expect("write");
}

fn estimate(camp: &Path, out: &Path, extra: &[&str]) -> Output {
    let rec = camp.join("a01-j01-left.csv");
    let phases = camp.join("a01-j01-left.phases.toml");
    let hill = camp.join("hill.toml");
    let mut args = vec![
        "estimate",
        s(&rec),
        "--hill",
        s(&hill),
        "--phases",
        s(&phases),
        "--date",
        "2026-01-15",
        "--out",
        s(out),
    ];
    args.extend(extra);
    telemark(&args)
}

/// Column indices of the canonical recording.
const GYRO_Z: usize = 3;
const MAG_X: usize = 7;

#[test]
#[cfg_attr(debug_assertions, ignore = "a full estimate: run in release")]
fn gaps_saturation_and_a_disturbance_are_bridged_reported_and_left_out() {
    let dir = tempfile::tempdir().expect("temp dir");
    let camp = camp(dir.path());
    let rec = camp.join("a01-j01-left.csv");
    let recorded_rows = |p: &Path| std::fs::read_to_string(p).unwrap().lines().count() - 1;
    let before = recorded_rows(&rec);
    // 0.3 s lost in the flight (take-off is at about 7.8 s), a 25 µT disturbance for a second
    // on the outrun, and the z gyro clipped at ±1.05 rad/s (its largest reading is 1.21 rad/s;
    // below 1 rad/s a held extreme value is taken for quantisation, not clipping).
    let clip = 1.05;
    rewrite(&rec, |t, mut f| {
        if (8.5..8.8).contains(&t) {
            return None;
        }
        if (14.0..15.0).contains(&t) {
            let v: f64 = f[MAG_X].parse().unwrap();
            f[MAG_X] = (v + 25.0).to_string();
        }
        let g: f64 = f[GYRO_Z].parse().unwrap();
        if g.abs() >= clip {
            f[GYRO_Z] = clip.copysign(g).to_string();
        }
        Some(f)
    });
    let kept = recorded_rows(&rec);
    assert_eq!(before - kept, 30);
    let out = dir.path().join("out");
    let o = estimate(&camp, &out, &[]);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("warning: bridged 1 gap (the longest 0.31 s"),
        "{err}"
    );
    assert!(err.contains("saturated samples of gyro_z"), "{err}");
    assert!(err.contains("as a magnetic disturbance does"), "{err}");
    // One row per recorded sample; the bridged gap is listed, not invented.
    assert_eq!(recorded_rows(&out.join("attitude.csv")), kept);
    let params: Params =
        serde_json::from_slice(&std::fs::read(out.join("params.json")).unwrap()).unwrap();
    let gap = params
        .bridged
        .iter()
        .find(|b| b.kind == "gap")
        .expect("the gap is listed");
    assert_eq!(gap.inputs, ["gyro_x", "gyro_y", "gyro_z"]);
    assert_eq!(gap.samples, 30);
    assert!((gap.from_s - 8.49).abs() < 1e-9 && (gap.to_s - 8.8).abs() < 1e-9);
    assert!(gap.max_std_deg > 0.0);
    assert!(
        params
            .bridged
            .iter()
            .any(|b| b.kind == "saturated" && b.inputs == ["gyro_z"])
    );
    let d = &params.magnetic_disturbances;
    assert_eq!(d.len(), 1, "{d:?}");
    assert!(d[0].from_s >= 14.0 && d[0].to_s < 15.0, "{d:?}");
    assert!(d[0].samples > 80, "{d:?}");
    // The report shades the disturbance in the magnetometer panel.
    let svg = std::fs::read_to_string(out.join("report.svg")).unwrap();
    assert!(svg.contains(">\ndisturbed, left out\n</text>"));
    assert_eq!(params.starts.len(), 1);
    assert!(params.converged && params.starts[0].kept);
}

#[test]
fn a_gap_longer_than_max_gap_is_an_error_naming_the_line() {
    let dir = tempfile::tempdir().expect("temp dir");
    let camp = camp(dir.path());
    let rec = camp.join("a01-j01-left.csv");
    rewrite(&rec, |t, f| (!(20.0..20.8).contains(&t)).then_some(f));
    let out = dir.path().join("out");
    let o = estimate(&camp, &out, &[]);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(
        err.contains(&format!(
            "{}:2002: column `time_s`: gap from 19.99 s to 20.8 s: 0.8 s without samples beyond \
             the median step of 0.01 s, more than the 0.5 s that are bridged (--max-gap",
            rec.display()
        )),
        "{err}"
    );
    assert!(!out.join("params.json").exists());
    let o = estimate(&camp, &out, &["--max-gap", "5"]);
    assert!(
        stderr(&o).contains("--max-gap: 5 s is not a gap length from 0 to 2 s"),
        "{}",
        stderr(&o)
    );
    // The camp's `max_gap` is checked at load and names its line.
    let manifest = camp.join("camp.toml");
    let text = std::fs::read_to_string(&manifest).unwrap();
    let bad = text.replacen(
        "\n[[recording]]",
        "\n[defaults]\nmax_gap = -1.0\n\n[[recording]]",
        1,
    );
    std::fs::write(&manifest, bad).unwrap();
    let o = telemark(&["batch", s(&manifest), "--out", s(&dir.path().join("b"))]);
    let err = stderr(&o);
    assert!(
        err.contains("camp.toml:") && err.contains("field `max_gap`: -1 s is not a gap length"),
        "{err}"
    );
}

#[test]
#[cfg_attr(debug_assertions, ignore = "two full estimates: run in release")]
fn a_camp_bridges_longer_gaps_with_its_max_gap() {
    let dir = tempfile::tempdir().expect("temp dir");
    let camp = camp(dir.path());
    let rec = camp.join("a01-j01-left.csv");
    rewrite(&rec, |t, f| (!(20.0..20.8).contains(&t)).then_some(f));
    let manifest = camp.join("camp.toml");
    let text = std::fs::read_to_string(&manifest).unwrap();
    let longer = text.replacen(
        "\n[[recording]]",
        "\n[defaults]\nmax_gap = 1.0\n\n[[recording]]",
        1,
    );
    std::fs::write(&manifest, longer).unwrap();
    let out = dir.path().join("results");
    let o = telemark(&["batch", s(&manifest), "--out", s(&out), "--jobs", "2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let params: Params = serde_json::from_slice(
        &std::fs::read(out.join("a01-j01-left").join("params.json")).unwrap(),
    )
    .unwrap();
    assert!(
        params
            .bridged
            .iter()
            .any(|b| b.kind == "gap" && b.samples == 80)
    );
}

/// A sensor turned by 90° about z on the ski (its x along the ski's right): before the
/// mounting check it was fitted and reported `ok` with its attitude 93° off. Now it is refused
/// with the `--axes` that reads it (with phases given or detected), which gives the estimate of
/// the sensor mounted as assumed, on the command line and as a camp entry's `axes`.
#[test]
#[cfg_attr(debug_assertions, ignore = "three full estimates: run in release")]
fn a_sensor_turned_on_the_ski_is_refused_and_read_with_its_axes() {
    let dir = tempfile::tempdir().expect("temp dir");
    let camp = camp(dir.path());
    let first = dir.path().join("as-mounted");
    let o = estimate(&camp, &first, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rec = camp.join("a01-j01-left.csv");
    // The file's x is the ski's y, its y minus the ski's x, for all three sensors.
    rewrite(&rec, |_, mut f| {
        for x in [1, 4, 7] {
            let (ski_x, ski_y) = (f[x].clone(), f[x + 1].clone());
            f[x] = ski_y;
            f[x + 1] = match ski_x.strip_prefix('-') {
                Some(positive) => positive.to_owned(),
                None => format!("-{ski_x}"),
            };
        }
        Some(f)
    });
    let out = dir.path().join("turned");
    let o = estimate(&camp, &out, &[]);
    assert!(!o.status.success(), "a turned sensor was accepted");
    let err = stderr(&o);
    assert!(
        err.contains(&format!(
            "{}: columns `gyro_*`, `acc_*`, `mag_*`: from the transition to the take-off the gyro \
             turns by",
            rec.display()
        )) && err.contains("the ski's x, y, z are the file's (−y, x, z); use --axes -y,x,z"),
        "{err}"
    );
    assert!(!out.join("params.json").exists());
    // Without its phases file, the detector finds no jump as it is, and one turned.
    let o = telemark(&[
        "estimate",
        s(&rec),
        "--hill",
        s(&camp.join("hill.toml")),
        "--date",
        "2026-01-15",
        "--out",
        s(&out),
    ]);
    let err = stderr(&o);
    assert!(
        !o.status.success()
            && err.contains("no ski jump found")
            && err.ends_with(
                "; read with --axes -y,x,z the detector finds a jump: the sensor looks turned on \
                 the ski\n"
            ),
        "{err}"
    );
    let o = estimate(&camp, &out, &["--axes", "-y,x,z"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let attitude = |d: &Path| std::fs::read_to_string(d.join("attitude.csv")).expect("attitude");
    assert_eq!(
        attitude(&out),
        attitude(&first),
        "--axes reads it as mounted"
    );
    // In a camp, as the entry's own axes.
    let manifest = camp.join("camp.toml");
    let text = std::fs::read_to_string(&manifest).unwrap();
    let entry = "file = \"a01-j01-left.csv\"\n";
    assert!(text.contains(entry));
    std::fs::write(
        &manifest,
        text.replacen(entry, &format!("{entry}axes = \"-y,x,z\"\n"), 1),
    )
    .unwrap();
    let batch = dir.path().join("batch");
    let o = telemark(&["batch", s(&manifest), "--out", s(&batch)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(attitude(&batch.join("a01-j01-left")), attitude(&first));
}
