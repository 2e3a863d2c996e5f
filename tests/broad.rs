//! A real recording with optical truth (BROAD, Laidig et al. 2021, CC-BY-4.0; see
//! `data/broad/README.md`): `telemark estimate` without a hill and `telemark score` as a user
//! runs them, on the slow-rotation trial and the fast combined one (each takes half a minute to
//! a minute), and trial 29, the magnet, with `imu_9d_nav` (three minutes).

use std::os::unix::process::ExitStatusExt;
use std::path::Path;
use std::process::{Command, ExitStatus, Output, Stdio};

fn telemark(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_telemark"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// Runs `telemark args` with its messages written to `log`: how it ended and its own peak
/// resident memory in bytes (`ru_maxrss` of `wait4` on it alone, not of the other tests'
/// processes).
fn telemark_with_peak(args: &[&str], log: &Path) -> (ExitStatus, u64) {
    let child = Command::new(env!("CARGO_BIN_EXE_telemark"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(log).expect("log file"))
        .spawn()
        .expect("the binary runs");
    let pid = child.id() as libc::pid_t;
    let mut status = 0;
    // SAFETY: `rusage` is plain data that `wait4` fills; `pid` is this process's own child,
    // which nothing else waits for (`child` is dropped without waiting).
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let reaped = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    assert_eq!(reaped, pid, "wait4 on the estimate");
    drop(child);
    (ExitStatus::from_raw(status), usage.ru_maxrss as u64 * 1024)
}

/// `telemark estimate` (with `extra` arguments) and `telemark score` on `data/broad/<name>` as
/// a user runs them (in `dir`): the output directory, its `score.json` and the estimate's peak
/// resident memory in bytes.
fn estimate_and_score(
    name: &str,
    dir: &Path,
    extra: &[&str],
) -> (std::path::PathBuf, serde_json::Value, u64) {
    let trial = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("data/broad")
        .join(name);
    let out = dir.join("est");
    let estimate: Vec<&str> = ["estimate", s(&trial), "--out", s(&out)]
        .into_iter()
        .chain(extra.iter().copied())
        .collect();
    let log = dir.join("estimate.log");
    let (status, peak) = telemark_with_peak(&estimate, &log);
    assert!(
        status.success(),
        "{}",
        std::fs::read_to_string(&log).unwrap_or_default()
    );
    let run = telemark(&["score", s(&trial), s(&out)]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let score =
        serde_json::from_str(&std::fs::read_to_string(out.join("score.json")).expect("score"))
            .expect("json");
    (out, score, peak)
}

/// The bar on the reported σ: over the movement samples, RMS(total error / total σ)
/// within [0.5, 2].
fn assert_sigma_honest(score: &serde_json::Value) {
    let normalised = score["total"]["rms_normalised"].as_f64().expect("a number");
    assert!(
        (0.5..=2.0).contains(&normalised),
        "RMS(error/σ) {normalised}"
    );
}

/// The bar on memory: a 3-minute trial at 285.7 Hz estimated with a peak resident
/// memory below 500 MB (decimal, the stricter reading).
fn assert_below_memory_bar(peak: u64) {
    assert!(
        peak < 500_000_000,
        "peak resident memory {:.0} MB",
        peak as f64 * 1e-6
    );
}

#[test]
fn the_slow_rotation_trial_is_estimated_and_scored_against_its_optical_truth() {
    let dir = tempfile::tempdir().expect("temp dir");
    let (out, score, peak) =
        estimate_and_score("02_undisturbed_slow_rotation_B.csv.gz", dir.path(), &[]);
    // Measured 212 MB (imu_9d_nav's 492 MB on this trial, not tested here).
    assert_below_memory_bar(peak);
    for f in [
        "attitude.csv",
        "orientation_std.csv",
        "params.json",
        "report.svg",
    ] {
        assert!(out.join(f).is_file(), "{f} written");
    }
    let attitude = std::fs::read_to_string(out.join("attitude.csv")).expect("attitude.csv");
    let header = attitude.lines().next().expect("header");
    assert!(header.ends_with(",q_w,q_x,q_y,q_z"), "{header}");
    // One row per recorded sample (53 240, none missing).
    assert_eq!(attitude.lines().count(), 53_240 + 1);

    let rmse = |m: &str| score[m]["rmse_deg"].as_f64().expect("a number");
    assert_eq!(score["samples"], 32_280);
    // Measured 0.66° / 0.52° / 0.40° (README); VQF's offline 9D mode has 1.01° / 0.97° / 0.31°.
    // The total against the bar, 0.8× VQF's (0.87° before the soft-iron couplings); the
    // heading and the inclination against regression bars: an attitude that lost the
    // magnetometer's heading or the gyro scale factors is several degrees off.
    assert!(rmse("total") <= 0.8 * 1.01, "total {}", rmse("total"));
    assert!(rmse("heading") < 0.7, "heading {}", rmse("heading"));
    assert!(
        rmse("inclination") < 0.6,
        "inclination {}",
        rmse("inclination")
    );
    // The σ corrected for the readings' correlated errors: RMS(error / σ) measured 1.16 on the
    // total (1.63 with κ from the innovations alone, 12.9 with the σ of white noise before the
    // couplings), the bar [0.5, 2].
    assert_sigma_honest(&score);
    // The clocks' diagnostic: the estimate agrees best with the truth 0.75 samples (2.6 ms)
    // earlier, 0.61° total there (README), as VQF's does (0.5-1 samples); 1.25 samples when the
    // gyro's samples were read as instants, half a sample later. A lag beyond that would mean the
    // estimate's timing (the gyro's sampling, the magnetometer's delay) had moved.
    let best = &score["best_alignment"];
    let lag = best["lag_samples"].as_f64().expect("a lag");
    assert!((0.25..=1.0).contains(&lag), "lag {lag} samples");
    let aligned = best["total"]["rmse_deg"].as_f64().expect("a number");
    assert!(aligned <= rmse("total"), "{aligned}° aligned");
}

#[test]
fn the_fast_trial_is_within_the_bars_on_its_total_and_its_sigma() {
    let dir = tempfile::tempdir().expect("temp dir");
    let (_, score, peak) =
        estimate_and_score("21_undisturbed_fast_combined.csv.gz", dir.path(), &[]);
    // Measured 206 MB.
    assert_below_memory_bar(peak);
    // Measured 1.82° total against VQF's 5.24°; RMS(error/σ) 1.23 (2.73 with κ from the
    // innovations alone, the magnetometer's along its reading left out, before the gyro's
    // samples were read as the mean before them).
    let total = score["total"]["rmse_deg"].as_f64().expect("a number");
    assert!(total <= 0.8 * 5.24, "total {total}");
    assert_sigma_honest(&score);
}

/// Trial 29, where a magnet disturbs the field: `imu_9d`'s heading error there is its tilt's
/// through the dip (3.26° total, 1.43° inclination); `imu_9d_nav`, the accelerometer integrated
/// into a bounded position, is within the bars on the total and the σ.
#[test]
fn the_magnet_trial_navigated_is_within_the_bars_on_its_total_and_its_sigma() {
    let dir = tempfile::tempdir().expect("temp dir");
    let (out, score, peak) = estimate_and_score(
        "29_disturbed_stationary_magnet_B.csv.gz",
        dir.path(),
        &["--model", "imu_9d_nav"],
    );
    let rmse = |m: &str| score[m]["rmse_deg"].as_f64().expect("a number");
    // Measured 1.28° / 0.84° / 0.96° (README; 1.77° / 1.15° / 1.34° with the gyro's and the
    // accelerometer's samples read as instants), against VQF's 1.81° / 1.60° / 0.85°: the total
    // against the bar, 0.8× VQF's, the inclination against a regression bar.
    assert!(rmse("total") <= 0.8 * 1.81, "total {}", rmse("total"));
    assert!(
        rmse("inclination") < 1.2,
        "inclination {}",
        rmse("inclination")
    );
    // RMS(error/σ) measured 1.58, the bar [0.5, 2].
    assert_sigma_honest(&score);
    // Measured 477 MB (668 MB before stop 34 left the RTS gain unstored and the covariances
    // packed).
    assert_below_memory_bar(peak);
    let params: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("params.json")).expect("params"))
            .expect("json");
    let readings = &params["consistency"]["pseudo_readings"];
    assert_eq!(readings["class"], "pos_n+pos_e+pos_d");
    assert!(params["consistency"]["pseudo_attitude"].is_null());
}
