//! `telemark demo`: simulate a small camp, batch it, judge the estimates against the truth.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};

use super::batch::{BatchOptions, BatchOutcome, batch};
use crate::formats::field::parse_date;
use crate::formats::output::PARAMETERS;
use crate::formats::phases::load_phases;
use crate::formats::recording::{Units, load_recording};
use crate::formats::truth::{load_true_parameters, load_truth_attitude};
use crate::synthetic::{CampSpec, synthetic_hill, write_camp};

/// Landing = the first sample after take-off whose specific force exceeds this many g (the
/// impact; the same threshold as the phase detector's `DetectSettings::impact`).
const LANDING_IMPACT_G: f64 = 1.5;
const GRAVITY: f64 = 9.81;

/// Options of the demo.
#[derive(Debug, Clone, Default)]
pub struct DemoOptions {
    /// Where to write the camp (`DIR/camp`) and the results (`DIR/results`); default a new
    /// folder under the system temp dir.
    pub out: Option<PathBuf>,
    pub jobs: Option<usize>,
}

fn wrap(d: f64) -> f64 {
    (d + 180.0).rem_euclid(360.0) - 180.0
}

/// Per-recording attitude errors, degrees, pooled over roll, pitch and yaw.
struct AttitudeErrors {
    id: String,
    status: &'static str,
    iterations: usize,
    landing_max: f64,
    landing_rms: f64,
    landing_sigma_ratio: f64,
    whole_max: f64,
    whole_rms: f64,
    whole_sigma_ratio: f64,
}

/// Runs the demo and prints its table; fails if any recording failed.
pub fn demo(opts: &DemoOptions) -> Result<()> {
    let started = Instant::now();
    let dir = match &opts.out {
        Some(d) => d.clone(),
        None => tempfile::Builder::new()
            .prefix("telemark-demo-")
            .tempdir()
            .context("cannot create a folder in the system temp dir")?
            .keep(),
    };
    let spec = CampSpec {
        athletes: 2,
        jumps: 2,
        session_jumps: None,
        seed: 1,
        date: parse_date("2026-01-15")?,
        hill: synthetic_hill(),
        transition: Default::default(),
        gyro_noise: None,
        mag_noise: None,
        clocks: None,
        model: None,
    };
    println!(
        "telemark demo: {} athletes × {} jumps × both skis, simulated into {}",
        spec.athletes,
        spec.jumps,
        dir.display()
    );
    let written = write_camp(&dir.join("camp"), &spec)?;
    let simulated = started.elapsed();
    let t = Instant::now();
    let outcome = batch(
        &dir.join("camp").join("camp.toml"),
        &dir.join("results"),
        &BatchOptions {
            jobs: opts.jobs,
            shard: None,
            max_iterations: None,
            model: None,
            resume: false,
            report: false,
            correlated_errors: false,
        },
    )?;
    let batched = t.elapsed();
    let jobs = opts.jobs.unwrap_or_else(|| {
        std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
    });
    println!(
        "simulated {} recordings in {:.1} s, estimated them in {:.1} s on {jobs} threads; outputs in {}",
        written.len(),
        simulated.as_secs_f64(),
        batched.as_secs_f64(),
        dir.join("results").display()
    );
    print!("{}", table(&outcome)?);
    println!(
        "total {:.1} s; summary: {}",
        started.elapsed().as_secs_f64(),
        outcome.summary_path.display()
    );
    let failed = outcome.failed();
    if failed > 0 {
        bail!("{failed} of {} recordings failed", outcome.items.len());
    }
    Ok(())
}

fn table(outcome: &BatchOutcome) -> Result<String> {
    let mut max_err = [0.0f64; 12];
    let mut max_z = [0.0f64; 12];
    let mut max_rel = [0.0f64; 12];
    let mut rows = Vec::new();
    for item in &outcome.items {
        let Ok(e) = &item.result else { continue };
        let file = &item.recording.file;
        let truth = load_true_parameters(&file.with_extension("truth.json"))?;
        for (i, (name, _)) in PARAMETERS.iter().enumerate() {
            let Some(t) = truth.parameters.iter().find(|p| p.name == *name) else {
                bail!("{}: no true `{name}`", file.display());
            };
            let err = (e.values[i] - t.value).abs();
            max_err[i] = max_err[i].max(err);
            if t.value != 0.0 {
                max_rel[i] = max_rel[i].max(err / t.value.abs());
            }
            if let Some(s) = e.std[i] {
                max_z[i] = max_z[i].max(err / s);
            }
        }
        rows.push(attitude_errors(
            &item.recording.id,
            file,
            item.recording.phases.as_deref(),
            e,
        )?);
    }
    let mut s = String::new();
    let _ = writeln!(
        s,
        "\nestimated vs true parameters ({} recordings; σ = Cramér-Rao bound)",
        rows.len()
    );
    let _ = writeln!(
        s,
        "  {:<13} {:>6} {:>12} {:>10} {:>14}",
        "parameter", "unit", "max |error|", "max rel.", "max |error|/σ"
    );
    for (i, (name, unit)) in PARAMETERS.iter().enumerate() {
        let rel = if i < 3 {
            "-".to_owned()
        } else {
            format!("{:.2} %", 100.0 * max_rel[i])
        };
        let _ = writeln!(
            s,
            "  {name:<13} {unit:>6} {:>12.4} {rel:>10} {:>14.2}",
            max_err[i], max_z[i]
        );
    }
    let _ = writeln!(
        s,
        "\nattitude error vs truth, degrees (roll, pitch and yaw pooled; σ = achievable σ of attitude.csv)"
    );
    let _ = writeln!(
        s,
        "  {:<14} {:<13} {:>5} | {:>8} {:>8} {:>10} | {:>8} {:>8} {:>10}",
        "recording", "status", "iter", "max", "RMS", "max err/σ", "max", "RMS", "max err/σ"
    );
    let _ = writeln!(
        s,
        "  {:<14} {:<13} {:>5} | {:^28} | {:^28}",
        "", "", "", "up to landing", "whole recording"
    );
    for r in &rows {
        let _ = writeln!(
            s,
            "  {:<14} {:<13} {:>5} | {:>8.3} {:>8.3} {:>10.2} | {:>8.3} {:>8.3} {:>10.2}",
            r.id,
            r.status,
            r.iterations,
            r.landing_max,
            r.landing_rms,
            r.landing_sigma_ratio,
            r.whole_max,
            r.whole_rms,
            r.whole_sigma_ratio
        );
    }
    for item in &outcome.items {
        if let Err(msg) = &item.result {
            let _ = writeln!(s, "  {:<14} failed: {msg}", item.recording.id);
        }
    }
    Ok(s)
}

/// Attitude errors of one estimate against `<id>.truth.csv`; landing from the accelerometer.
fn attitude_errors(
    id: &str,
    file: &Path,
    phases: Option<&Path>,
    e: &super::Estimated,
) -> Result<AttitudeErrors> {
    let truth = load_truth_attitude(&file.with_extension("truth.csv"))?;
    if truth.len() != e.time.len() {
        bail!(
            "{}: the truth has {} samples, the estimate {}",
            file.display(),
            truth.len(),
            e.time.len()
        );
    }
    let rec = load_recording(file, Units::default())?;
    let takeoff = match phases {
        Some(p) => load_phases(p)?.takeoff,
        None => f64::NEG_INFINITY,
    };
    let landing = rec
        .time
        .iter()
        .zip(&rec.acc)
        .find(|(t, a)| {
            **t > takeoff
                && (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt() > LANDING_IMPACT_G * GRAVITY
        })
        .map_or(f64::INFINITY, |(t, _)| *t);
    let (mut lmax, mut lsum, mut ln, mut lz) = (0.0f64, 0.0, 0usize, 0.0f64);
    let (mut wmax, mut wsum, mut wz) = (0.0f64, 0.0, 0.0f64);
    for (k, (t, a)) in truth.iter().enumerate() {
        for ((est, std), truth) in e.attitude_deg[k].iter().zip(&e.attitude_std_deg[k]).zip(a) {
            let err = wrap(est - truth).abs();
            wmax = wmax.max(err);
            wsum += err * err;
            wz = wz.max(err / std);
            if *t <= landing {
                lmax = lmax.max(err);
                lsum += err * err;
                ln += 1;
                lz = lz.max(err / std);
            }
        }
    }
    Ok(AttitudeErrors {
        id: id.to_owned(),
        status: e.status.as_str(),
        iterations: e.params.iterations,
        landing_max: lmax,
        landing_rms: (lsum / ln.max(1) as f64).sqrt(),
        landing_sigma_ratio: lz,
        whole_max: wmax,
        whole_rms: (wsum / (3 * truth.len()).max(1) as f64).sqrt(),
        whole_sigma_ratio: wz,
    })
}
