//! `telemark estimate`, `batch` and `demo`, run as a user would: the built binary on camps
//! written by `telemark simulate` into a temporary folder.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use telemark::formats::output::{ATTITUDE_COLUMNS, PARAMETERS, summary_header};
use telemark::formats::truth::{load_true_parameters, load_truth_attitude};

fn telemark(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_telemark"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// `telemark simulate` into `dir`: hill.toml, camp.toml and a01-j01-left.csv etc.
fn simulate(dir: &Path, athletes: u32, jumps: u32, seed: u64) {
    let out = telemark(&[
        "simulate",
        "--out",
        s(dir),
        "--athletes",
        &athletes.to_string(),
        "--jumps",
        &jumps.to_string(),
        "--seed",
        &seed.to_string(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
}

/// `estimate` arguments for recording `id` of a simulated camp in `camp`.
fn estimate_args(camp: &Path, id: &str, out: &Path) -> Vec<String> {
    [
        "estimate".to_owned(),
        s(&camp.join(format!("{id}.csv"))).to_owned(),
        "--hill".to_owned(),
        s(&camp.join("hill.toml")).to_owned(),
        "--phases".to_owned(),
        s(&camp.join(format!("{id}.phases.toml"))).to_owned(),
        "--date".to_owned(),
        "2026-01-15".to_owned(),
        "--out".to_owned(),
        s(out).to_owned(),
    ]
    .to_vec()
}

fn run(args: &[String]) -> Output {
    let a: Vec<&str> = args.iter().map(String::as_str).collect();
    telemark(&a)
}

/// `telemark batch MANIFEST --out OUT` and the further arguments `more`.
fn batch(manifest: &Path, out: &Path, more: &[&str]) -> Output {
    let mut args = vec!["batch", s(manifest), "--out", s(out)];
    args.extend_from_slice(more);
    telemark(&args)
}

/// `params.json` of the estimate in `dir`.
fn params_in(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("params.json")).expect("params.json"))
        .expect("JSON")
}

fn files_in(dir: &Path) -> Vec<String> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut v: Vec<String> = entries
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// Replaces field `field` of line `line` (1-based, header = 1) of a CSV by `value`.
fn corrupt(path: &Path, line: usize, field: usize, value: &str) {
    let text = std::fs::read_to_string(path).expect("read");
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let mut fields: Vec<String> = lines[line - 1].split(',').map(String::from).collect();
    fields[field] = value.to_owned();
    lines[line - 1] = fields.join(",");
    std::fs::write(path, lines.join("\n") + "\n").expect("write");
}

fn wrap(d: f64) -> f64 {
    (d + 180.0).rem_euclid(360.0) - 180.0
}

#[test]
fn estimate_writes_the_contract_files_close_to_the_truth() {
    let dir = tempfile::tempdir().expect("temp dir");
    simulate(dir.path(), 1, 1, 3);
    let out = dir.path().join("out");
    let o = run(&estimate_args(dir.path(), "a01-j01-left", &out));
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        files_in(&out),
        ["attitude.csv", "params.json", "report.svg"],
        "exactly the three outputs, no temporary files left"
    );

    // attitude.csv: the contract header, one row per input sample, close to the truth.
    let truth = load_truth_attitude(&dir.path().join("a01-j01-left.truth.csv")).expect("truth");
    let mut reader = csv::Reader::from_path(out.join("attitude.csv")).expect("attitude.csv");
    let header: Vec<String> = reader
        .headers()
        .expect("header")
        .iter()
        .map(String::from)
        .collect();
    assert_eq!(header, ATTITUDE_COLUMNS);
    let rows: Vec<Vec<f64>> = reader
        .records()
        .map(|r| {
            r.expect("row")
                .iter()
                .map(|v| v.parse().expect("number"))
                .collect()
        })
        .collect();
    assert_eq!(rows.len(), truth.len(), "one row per input sample");
    // Bar: issue #3's test 3, |error| ≤ 4 × the achievable σ at every sample of the whole
    // recording (the std columns are that σ: the smoother covariance plus the parameters'
    // Cramér-Rao uncertainty carried through the smoother). The estimator's own tests show
    // the error within 3.1 σ on paper-like jumps; 4 σ leaves room for the seed, while an
    // attitude that ignored the gyro bias would be off by tens of degrees.
    let mut worst = 0.0f64;
    for (row, (t, a)) in rows.iter().zip(&truth) {
        assert!((row[0] - t).abs() < 1e-9, "same time axis");
        for k in 0..3 {
            let err = wrap(row[1 + k] - a[k]).abs();
            let std = row[4 + k];
            assert!(std > 0.0 && std < 10.0, "t = {t}: std {std}");
            worst = worst.max(err / std);
        }
    }
    assert!(worst <= 4.0, "attitude error {worst:.2} × its σ");

    // params.json: the contract keys and names, values within 3.5 σ of the truth.
    let text = std::fs::read_to_string(out.join("params.json")).expect("params.json");
    let v: serde_json::Value = serde_json::from_str(&text).expect("JSON");
    for key in [
        "parameters",
        "converged",
        "iterations",
        "cost",
        "cost_mode",
        "sensitivities",
        "noise_mode",
        "consistency",
        "log",
    ] {
        assert!(v.get(key).is_some(), "{key} in {text}");
    }
    assert_eq!(v["noise_mode"], "estimate");
    assert_eq!(
        v["consistency"]["classes"].as_array().map(Vec::len),
        Some(4)
    );
    assert_eq!(v["converged"], true);
    assert_eq!(v["cost_mode"], "pem");
    assert_eq!(v["sensitivities"], "analytic");
    let truth = load_true_parameters(&dir.path().join("a01-j01-left.truth.json")).expect("truth");
    let params = v["parameters"].as_array().expect("a list");
    // The 12 of the paper, then the estimated noise.
    assert_eq!(params.len(), 20);
    let noise: Vec<&str> = params[12..]
        .iter()
        .map(|p| p["name"].as_str().unwrap())
        .collect();
    assert_eq!(
        noise,
        [
            "gyro_noise@still",
            "gyro_noise@track",
            "gyro_noise@flight",
            "gyro_noise@ground",
            "mag_x_noise",
            "mag_y_noise",
            "mag_z_noise",
            "pseudo_attitude_noise"
        ]
    );
    for p in &params[12..16] {
        // The simulator's gyro noise is 0.05 rad/s.
        let (value, std) = (p["value"].as_f64().unwrap(), p["std"].as_f64().unwrap());
        assert!((value - 0.05).abs() < 4.0 * std, "{p}");
    }
    for ((p, (name, unit)), t) in params.iter().zip(PARAMETERS).zip(&truth.parameters) {
        assert_eq!(p["name"], name);
        assert_eq!(p["unit"], unit);
        assert_eq!(t.name, name);
        let value = p["value"].as_f64().expect("value");
        let std = p["std"].as_f64().expect("a Cramér-Rao σ");
        let rel = p["rel_std"].as_f64().expect("a relative σ");
        assert!(
            (rel - std / value.abs()).abs() <= 1e-9 * rel.max(1.0),
            "{name}"
        );
        let z = (value - t.value) / std;
        assert!(
            z.abs() <= 3.5,
            "{name}: {value} vs true {} ({z:.2} σ)",
            t.value
        );
    }

    let svg = std::fs::read_to_string(out.join("report.svg")).expect("report.svg");
    assert!(svg.contains("<svg"), "an SVG");
    // The noise (issue #10): the estimated σ, the consistency check, the classes along time.
    for text in [
        "(e) Noise σ, estimated ± Cramér-Rao σ",
        "(f) Consistency of the noise, per class",
        "gyro_noise@flight",
        "pseudo attitude",
        "noise class",
        "flight",
    ] {
        assert!(has_text(&svg, text), "report.svg lacks {text:?}");
    }
}

/// Whether the SVG has a text element reading exactly `text`.
fn has_text(svg: &str, text: &str) -> bool {
    svg.contains(&format!(">\n{text}\n</text>"))
}

#[test]
fn a_report_with_fixed_noise_says_so() {
    let (dir, camp) = small_camp();
    let out = dir.path().join("out");
    let mut args = estimate_args(&camp, "a01-j01-left", &out);
    args.extend(["--noise", "paper"].map(String::from));
    let o = run(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let svg = std::fs::read_to_string(out.join("report.svg")).expect("report.svg");
    for text in [
        "(e) Noise σ used (not estimated)",
        "Fixed by --noise paper: the paper&apos;s values.",
        "gyro_noise@track",
        "0.0500",
    ] {
        assert!(has_text(&svg, text), "report.svg lacks {text:?}");
    }
    assert!(
        !svg.contains("Cramér-Rao σ\n"),
        "no Cramér-Rao σ for fixed noise"
    );
}

#[test]
fn batch_goes_past_a_broken_recording_and_shards_cover_the_camp_once() {
    let dir = tempfile::tempdir().expect("temp dir");
    let camp = dir.path().join("camp");
    simulate(&camp, 1, 2, 4);
    // A non-number in line 100 (sample 99), column acc_y.
    corrupt(&camp.join("a01-j02-left.csv"), 100, 5, "abc");

    let out = dir.path().join("out");
    let o = batch(&camp.join("camp.toml"), &out, &["--jobs", "2"]);
    assert!(!o.status.success(), "a failed recording fails the batch");
    let err = stderr(&o);
    assert!(err.contains("1 of 4 recordings failed"), "{err}");

    let mut reader = csv::Reader::from_path(out.join("summary.csv")).expect("summary.csv");
    let header: Vec<String> = reader
        .headers()
        .expect("header")
        .iter()
        .map(String::from)
        .collect();
    assert_eq!(header, summary_header());
    let recs: Vec<csv::StringRecord> = reader.records().map(|r| r.expect("row")).collect();
    let ids: Vec<&str> = recs.iter().map(|r| &r[0]).collect();
    assert_eq!(
        ids,
        [
            "a01-j01-left",
            "a01-j01-right",
            "a01-j02-left",
            "a01-j02-right"
        ],
        "manifest order"
    );
    for r in &recs {
        if &r[0] == "a01-j02-left" {
            assert_eq!(&r[1], "failed");
            assert!(
                r[2].contains("a01-j02-left.csv:100: column `acc_y`: `abc` is not a number"),
                "{}",
                &r[2]
            );
            assert_eq!(&r[5], "", "no values for a failed recording");
            assert!(files_in(&out.join("a01-j02-left")).is_empty());
        } else {
            assert_eq!(&r[1], "ok", "{}: {}", &r[0], &r[2]);
            assert!(r[3].parse::<usize>().expect("iterations") > 0);
            for k in 5..29 {
                assert!(r[k].parse::<f64>().is_ok(), "{}: column {k}", &r[0]);
            }
            assert_eq!(
                files_in(&out.join(&r[0])),
                ["attitude.csv", "params.json", "report.svg"]
            );
        }
    }

    // Two shards into one folder: each recording exactly once, summaries side by side.
    let sharded = dir.path().join("sharded");
    let mut seen = Vec::new();
    for shard in ["1/2", "2/2"] {
        let o = batch(&camp.join("camp.toml"), &sharded, &["--shard", shard]);
        let name = format!("summary-{}-of-2.csv", &shard[..1]);
        let mut reader = csv::Reader::from_path(sharded.join(&name)).expect(&name);
        let ids: Vec<String> = reader
            .records()
            .map(|r| r.expect("row")[0].to_owned())
            .collect();
        // The shard holding the broken recording fails, the other succeeds.
        assert_eq!(
            o.status.success(),
            !ids.iter().any(|i| i == "a01-j02-left"),
            "{shard}: {}",
            stderr(&o)
        );
        assert_eq!(ids.len(), 2, "{shard}: {ids:?}");
        seen.extend(ids);
    }
    seen.sort();
    assert_eq!(
        seen,
        [
            "a01-j01-left",
            "a01-j01-right",
            "a01-j02-left",
            "a01-j02-right"
        ]
    );
    assert!(!sharded.join("summary.csv").exists());
    let bad = batch(&camp.join("camp.toml"), &sharded, &["--shard", "0/2"]);
    assert!(!bad.status.success());
    assert!(stderr(&bad).contains("1-based"), "{}", stderr(&bad));
}

/// A simulated camp shared by the quick bad-input tests (they fail before estimating).
fn small_camp() -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().expect("temp dir");
    let camp = dir.path().join("camp");
    simulate(&camp, 1, 1, 7);
    (dir, camp)
}

/// Runs `estimate` on a01-j01-left with `edit` applied to the arguments; expects a failure
/// that wrote nothing and returns stderr.
fn fails(edit: impl FnOnce(&mut Vec<String>)) -> String {
    let (dir, camp) = small_camp();
    let out = dir.path().join("out");
    let mut args = estimate_args(&camp, "a01-j01-left", &out);
    edit(&mut args);
    let o = run(&args);
    assert!(!o.status.success(), "expected a failure: {args:?}");
    assert!(
        files_in(&out).is_empty(),
        "nothing written: {:?}",
        files_in(&out)
    );
    let err = stderr(&o);
    assert!(err.starts_with("error: "), "{err}");
    assert_eq!(err.lines().count(), 1, "one line: {err}");
    err
}

#[test]
fn missing_recording_is_named() {
    let err = fails(|a| a[1] = a[1].replace("a01-j01-left.csv", "nope.csv"));
    assert!(err.contains("nope.csv: no such file"), "{err}");
}

/// The default exact sensitivities and central differences reach the same estimate, within
/// where the optimiser stops: the exact engine's end is confirmed by the final pass at a
/// remainder of at most the decrease tolerance (`lm::confirms_end`), the differences' by their
/// own derivatives at a tenth of it, and the two ends differ by 2.6e-4 σ here.
#[test]
fn analytic_and_central_difference_sensitivities_agree() {
    let (dir, camp) = small_camp();
    let mut values = Vec::new();
    for (name, extra) in [("analytic", None), ("fd-central", Some("fd-central"))] {
        let out = dir.path().join(name);
        let mut args = estimate_args(&camp, "a01-j01-left", &out);
        if let Some(e) = extra {
            args.extend(["--sensitivities".into(), e.into()]);
        }
        let o = run(&args);
        assert!(o.status.success(), "{}", stderr(&o));
        let v = params_in(&out);
        assert_eq!(v["sensitivities"], name);
        values.push(v);
    }
    let (a, c) = (&values[0]["parameters"], &values[1]["parameters"]);
    for (pa, pc) in a.as_array().unwrap().iter().zip(c.as_array().unwrap()) {
        let (va, vc) = (pa["value"].as_f64().unwrap(), pc["value"].as_f64().unwrap());
        let Some(sigma) = pc["std"].as_f64() else {
            // At a bound: both there.
            assert_eq!(va, vc, "{}", pa["name"]);
            continue;
        };
        assert!(
            (va - vc).abs() <= 1e-3 * sigma,
            "{}: analytic {va} vs fd-central {vc} (σ {sigma})",
            pa["name"]
        );
    }
}

/// `--correlated-errors` on a jump: the same estimate, κ of the sensors' innovations and the
/// corrected σ in params.json, the σ of attitude.csv at least those of white errors (on the
/// simulator's white noise κ is about 1), and the setting in the provenance.
#[test]
fn correlated_errors_correct_the_sigma_and_not_the_estimate() {
    // Seed 3: κ of the magnetometer's innovations 1.00-1.09 (on seed 7 below 1, taken as 1).
    let dir = tempfile::tempdir().expect("temp dir");
    let camp = dir.path().join("camp");
    simulate(&camp, 1, 1, 3);
    let mut outputs = Vec::new();
    for (name, flag) in [("white", false), ("correlated", true)] {
        let out = dir.path().join(name);
        let mut args = estimate_args(&camp, "a01-j01-left", &out);
        if flag {
            args.push("--correlated-errors".into());
        }
        let o = run(&args);
        assert!(o.status.success(), "{}", stderr(&o));
        let v = params_in(&out);
        let attitude = std::fs::read_to_string(out.join("attitude.csv")).expect("attitude.csv");
        outputs.push((v, attitude));
    }
    let ((white, white_rows), (corrected, corrected_rows)) = (&outputs[0], &outputs[1]);
    assert!(white.get("error_correlation").is_none());
    assert!(
        white["provenance"]["settings"]
            .get("correlated_errors")
            .is_none()
    );
    assert_eq!(
        corrected["provenance"]["settings"]["correlated_errors"],
        true
    );
    assert_eq!(
        white["parameters"], corrected["parameters"],
        "the estimate is the same"
    );
    let kappa = corrected["error_correlation"]["kappa"]
        .as_array()
        .expect("κ listed");
    assert!(kappa.iter().any(|k| k["kappa"].as_f64() > Some(1.0)));
    for k in kappa {
        let v = k["kappa"].as_f64().expect("a number");
        assert!(
            (1.0..3.0).contains(&v),
            "{}: κ {v} on white noise",
            k["name"]
        );
    }
    // attitude.csv: time, the three angles, then their σ.
    let sigma = |row: &str| -> Vec<f64> {
        row.split(',')
            .skip(4)
            .take(3)
            .map(|v| v.parse().expect("a number"))
            .collect()
    };
    let mut larger = 0;
    for (w, c) in white_rows.lines().zip(corrected_rows.lines()).skip(1) {
        for (sw, sc) in sigma(w).iter().zip(sigma(c)) {
            assert!(sc >= sw * (1.0 - 1e-9), "σ {sc} below the white {sw}");
            larger += usize::from(sc > *sw);
        }
    }
    assert!(larger > 0, "some σ grew");
}

/// `batch --correlated-errors` corrects every recording's σ, and records it for `--resume`.
#[test]
fn batch_with_correlated_errors_corrects_every_recording() {
    let (dir, camp) = small_camp();
    let out = dir.path().join("out");
    let o = batch(
        &camp.join("camp.toml"),
        &out,
        &["--jobs", "1", "--correlated-errors"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    for id in ["a01-j01-left", "a01-j01-right"] {
        let v = params_in(&out.join(id));
        assert!(v["error_correlation"]["kappa"].is_array(), "{id}");
        assert_eq!(v["provenance"]["settings"]["correlated_errors"], true);
    }
}

/// `phases` detects what the phases file of a simulated recording says, and `estimate` without
/// a phases file detects them itself and still lands within 3.5 σ of the truth.
#[test]
fn phases_are_detected_when_no_phases_file_is_given() {
    use telemark::formats::phases::load_phases;
    let dir = tempfile::tempdir().expect("temp dir");
    simulate(dir.path(), 1, 1, 11);
    let id = "a01-j01-right";
    let detected_path = dir.path().join("detected.phases.toml");
    let o = telemark(&[
        "phases",
        s(&dir.path().join(format!("{id}.csv"))),
        "--hill",
        s(&dir.path().join("hill.toml")),
        "--out",
        s(&detected_path),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let detected = load_phases(&detected_path).expect("a valid phases file");
    let truth = load_phases(&dir.path().join(format!("{id}.phases.toml"))).expect("truth");
    for (name, d, t) in [
        (
            "transition_start",
            detected.transition_start,
            truth.transition_start,
        ),
        ("table_start", detected.table_start, truth.table_start),
        ("takeoff", detected.takeoff, truth.takeoff),
    ] {
        assert!((d - t).abs() < 0.05, "{name}: detected {d}, true {t}");
    }
    assert_eq!(detected.static_windows.len(), truth.static_windows.len());

    let mut args = estimate_args(dir.path(), id, &dir.path().join("out"));
    let i = args.iter().position(|x| x == "--phases").expect("--phases");
    args.drain(i..i + 2);
    let o = run(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("phases detected from the recording"),
        "{}",
        stderr(&o)
    );
    let params: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("out/params.json")).expect("params.json"),
    )
    .expect("json");
    let truth = load_true_parameters(&dir.path().join(format!("{id}.truth.json"))).expect("truth");
    for (p, t) in params["parameters"]
        .as_array()
        .expect("array")
        .iter()
        .zip(&truth.parameters)
    {
        let (value, std) = (
            p["value"].as_f64().expect("value"),
            p["std"].as_f64().expect("std"),
        );
        assert!(
            (value - t.value).abs() <= 3.5 * std,
            "{}: {value} vs truth {} (σ {std})",
            t.name,
            t.value
        );
    }
}

#[test]
fn a_recording_that_is_no_jump_asks_for_a_phases_file() {
    let dir = tempfile::tempdir().expect("temp dir");
    simulate(dir.path(), 1, 1, 12);
    // Keep only the last 15 s: carrying and lying on the ground, no jump in it.
    let path = dir.path().join("a01-j01-left.csv");
    let text = std::fs::read_to_string(&path).expect("read");
    let lines: Vec<&str> = text.lines().collect();
    let tail = &lines[lines.len() - 1500..];
    std::fs::write(&path, format!("{}\n{}\n", lines[0], tail.join("\n"))).expect("write");
    let o = telemark(&[
        "phases",
        s(&path),
        "--hill",
        s(&dir.path().join("hill.toml")),
    ]);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(
        err.contains("automatic phase detection") && err.contains("phases file"),
        "{err}"
    );
}

#[test]
fn a_date_outside_the_magnetic_model_asks_for_the_field() {
    let err = fails(|a| {
        let i = a.iter().position(|x| x == "--date").expect("--date");
        a[i + 1] = "2035-06-01".into();
    });
    assert!(err.contains("World Magnetic Model"), "{err}");
    assert!(err.contains("--mag-ref-ut"), "{err}");
}

#[test]
fn a_magnetometer_unit_mistake_is_named() {
    // µT data declared as nT: values 1000× too small.
    let err = fails(|a| a.extend(["--mag-unit".into(), "nT".into()]));
    assert!(err.contains("--mag-unit uT"), "{err}");
}

#[test]
fn bad_bounds_list_the_names() {
    let err = fails(|a| a.extend(["--bounds".into(), "gyro_bias=-1:1".into()]));
    assert!(
        err.contains("NAME=LO:HI") && err.contains("mag_scale_z"),
        "{err}"
    );
}

#[test]
fn a_failing_run_leaves_the_previous_outputs_whole() {
    let (dir, camp) = small_camp();
    let out = dir.path().join("out");
    let args = estimate_args(&camp, "a01-j01-left", &out);
    let o = run(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let before: Vec<Vec<u8>> = ["attitude.csv", "params.json", "report.svg"]
        .iter()
        .map(|f| std::fs::read(out.join(f)).expect("written"))
        .collect();
    // Break the recording near its end: the load fails before anything is written.
    let rec = camp.join("a01-j01-left.csv");
    let n = std::fs::read_to_string(&rec).expect("read").lines().count();
    corrupt(&rec, n - 10, 8, "NaN");
    let o = run(&args);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(
        err.contains(&format!("a01-j01-left.csv:{}: column `mag_y`", n - 10)),
        "{err}"
    );
    assert!(err.contains("not a finite number"), "{err}");
    let after: Vec<Vec<u8>> = ["attitude.csv", "params.json", "report.svg"]
        .iter()
        .map(|f| std::fs::read(out.join(f)).expect("still there"))
        .collect();
    assert!(before == after, "the previous outputs are untouched");
    assert_eq!(
        files_in(&out),
        ["attitude.csv", "params.json", "report.svg"],
        "no temporary files left"
    );
}

#[test]
fn no_static_window_is_a_warning_and_an_explicit_field_replaces_the_model() {
    let (dir, camp) = small_camp();
    let phases = camp.join("a01-j01-left.phases.toml");
    let text = std::fs::read_to_string(&phases).expect("phases");
    let kept: Vec<&str> = text
        .lines()
        .take_while(|l| !l.starts_with("static"))
        .collect();
    std::fs::write(&phases, kept.join("\n") + "\n").expect("write");
    let out = dir.path().join("out");
    let mut args = estimate_args(&camp, "a01-j01-left", &out);
    // A date outside the model's validity works with the field given (WMM2025 near the
    // synthetic hill: about 21.6, 1.5, 43.6 µT north, east, down).
    let i = args.iter().position(|x| x == "--date").expect("--date");
    args[i + 1] = "2035-06-01".into();
    args.extend(["--mag-ref-ut".into(), "21.6,1.5,43.6".into()]);
    let o = run(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("warning: ") && err.contains("no static window"),
        "{err}"
    );
    let v = params_in(&out);
    let log: Vec<&str> = v["log"]
        .as_array()
        .expect("log")
        .iter()
        .filter_map(|l| l.as_str())
        .collect();
    assert!(
        log.iter().any(|l| l.contains("no static window")),
        "{log:?}"
    );
}

#[test]
#[cfg_attr(debug_assertions, ignore = "eight estimates: run with --release")]
fn demo_prints_its_table() {
    let dir = tempfile::tempdir().expect("temp dir");
    let o = telemark(&["demo", "--out", s(dir.path())]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8(o.stdout).expect("utf-8");
    assert!(
        text.contains("estimated vs true parameters (8 recordings"),
        "{text}"
    );
    for (name, _) in PARAMETERS {
        let line = text
            .lines()
            .find(|l| l.trim_start().starts_with(&format!("{name} ")))
            .unwrap_or_else(|| panic!("a row for {name}: {text}"));
        let z: f64 = line
            .split_whitespace()
            .last()
            .and_then(|x| x.parse().ok())
            .expect("max |error|/σ");
        assert!(z <= 3.5, "{name}: {z} σ\n{text}");
    }
    let recordings = text
        .lines()
        .filter(|l| l.trim_start().starts_with("a0"))
        .count();
    assert_eq!(recordings, 8, "{text}");
    assert!(dir.path().join("results/summary.csv").is_file());
}

#[test]
fn a_pitch_near_90_degrees_is_refused_as_the_euler_singularity() {
    // Fixing the initial pitch at −88° (LO = HI) puts the smoothed attitude at the start
    // within 5° of −90°. The check is on the result, converged or not: two iterations
    // suffice (with the whole fit near the singularity the test took 18.4 s, now 1.1 s).
    let err = fails(|a| {
        a.extend(["--bounds", "pitch0=-88:-88", "--max-iterations", "2"].map(String::from))
    });
    assert!(err.contains("at t = 0.000 s"), "{err}");
    assert!(
        err.contains("within 5° of ±90°") && err.contains("singular"),
        "{err}"
    );
}

#[test]
fn not_converging_is_reported_with_the_best_iterate() {
    let dir = tempfile::tempdir().expect("temp dir");
    let camp = dir.path().join("camp");
    simulate(&camp, 1, 1, 8);
    // One iteration cannot converge from the static-window guess.
    let out = dir.path().join("out");
    let mut args = estimate_args(&camp, "a01-j01-left", &out);
    args.extend(["--max-iterations".into(), "1".into()]);
    let o = run(&args);
    assert!(o.status.success(), "not an error: {}", stderr(&o));
    assert!(stderr(&o).contains("not converged"), "{}", stderr(&o));
    let v = params_in(&out);
    assert_eq!(v["converged"], false);
    assert_eq!(v["iterations"], 1);
    assert!(
        v["parameters"][3]["value"].as_f64().is_some(),
        "best iterate kept"
    );

    let batch_out = dir.path().join("batch");
    let o = batch(
        &camp.join("camp.toml"),
        &batch_out,
        &["--max-iterations", "1"],
    );
    assert!(
        o.status.success(),
        "not converged is not failed: {}",
        stderr(&o)
    );
    let mut reader = csv::Reader::from_path(batch_out.join("summary.csv")).expect("summary");
    for r in reader.records() {
        let r = r.expect("row");
        assert_eq!(&r[1], "not_converged", "{}", &r[0]);
        assert!(r[2].contains("did not converge"), "{}", &r[2]);
        assert!(r[5].parse::<f64>().is_ok(), "values of the best iterate");
    }
}

#[test]
fn a_camp_simulated_for_a_model_is_batched_with_it_and_scored_against_its_truth() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = telemark(&[
        "simulate",
        "--out",
        s(dir.path()),
        "--athletes",
        "1",
        "--jumps",
        "1",
        "--model",
        "ski_euler_acc",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let manifest = std::fs::read_to_string(dir.path().join("camp.toml")).expect("camp.toml");
    assert!(
        manifest.contains("[defaults]\nmodel = \"ski_euler_acc\""),
        "{manifest}"
    );
    let results = dir.path().join("results");
    let out = batch(&dir.path().join("camp.toml"), &results, &[]);
    assert!(out.status.success(), "{}", stderr(&out));
    for ski in ["left", "right"] {
        let id = format!("a01-j01-{ski}");
        let truth =
            load_true_parameters(&dir.path().join(format!("{id}.truth.json"))).expect("truth");
        let params: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(results.join(&id).join("params.json")).expect("params"),
        )
        .expect("json");
        let estimated = params["parameters"].as_array().expect("parameters");
        // The truth lists the accelerometer biases; the estimate has them within 3.5 σ.
        let biases: Vec<_> = truth
            .parameters
            .iter()
            .filter(|p| p.name.starts_with("acc_bias_"))
            .collect();
        assert_eq!(biases.len(), 3, "{id}");
        for t in biases {
            let e = estimated
                .iter()
                .find(|p| p["name"] == t.name.as_str())
                .expect("estimated");
            let z = (e["value"].as_f64().unwrap() - t.value) / e["std"].as_f64().unwrap();
            assert!(z.abs() < 3.5, "{id} {}: z = {z:.2}", t.name);
        }
    }
    // A model the tool does not have is refused before anything is written.
    let none = dir.path().join("none");
    let out = telemark(&["simulate", "--out", s(&none), "--model", "nope"]);
    assert!(!out.status.success());
    assert!(
        stderr(&out).contains("unknown model `nope`"),
        "{}",
        stderr(&out)
    );
    assert!(!none.exists());
}

#[test]
fn a_recording_without_a_hill_with_a_gap_keeps_one_row_per_recorded_sample() {
    let dir = tempfile::tempdir().expect("temp dir");
    simulate(dir.path(), 1, 1, 4);
    // 0.2 s lost in the middle of the recording: bridged, not written.
    let rec = dir.path().join("a01-j01-left.csv");
    let text = std::fs::read_to_string(&rec).expect("recording");
    let lines: Vec<&str> = text.lines().collect();
    let kept: Vec<&str> = lines
        .iter()
        .enumerate()
        .filter(|(i, _)| !(2000..2020).contains(i))
        .map(|(_, l)| *l)
        .collect();
    std::fs::write(&rec, kept.join("\n") + "\n").expect("write");
    let out = dir.path().join("est");
    let run = telemark(&["estimate", s(&rec), "--out", s(&out)]);
    assert!(run.status.success(), "{}", stderr(&run));
    let rows = |f: &str| {
        std::fs::read_to_string(out.join(f))
            .expect("output")
            .lines()
            .count()
    };
    assert_eq!(rows("attitude.csv"), kept.len());
    assert_eq!(rows("orientation_std.csv"), kept.len());
    let params: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("params.json")).expect("params"))
            .expect("json");
    assert_eq!(params["bridged"].as_array().map(Vec::len), Some(1));
}
