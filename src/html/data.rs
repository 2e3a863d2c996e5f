//! The data the camp report embeds: everything the page draws, decimated and in compact
//! units so that a camp of 600 recordings stays a few megabytes. Angles are integers in
//! 0.1°, their σ integers in 0.01°; series are resampled on uniform times (`t0`, `dt`).

use std::collections::HashMap;
use std::path::Path;

use anyhow::Result;
use rayon::prelude::*;
use serde::Serialize;

use crate::jumps::files::{JumpFile, SeriesFile, load_jump_file, load_series};
use crate::jumps::inputs::{Attitude, SummaryEntry, load_attitude, load_summary};
use crate::jumps::metrics::SUMMARY;
use crate::jumps::{JUMPS_CSV, JUMPS_DIR};

/// Points of a recording's whole-length attitude, and of its σ.
pub const RECORDING_POINTS: usize = 100;
pub const RECORDING_STD_POINTS: usize = 25;
/// Sample interval of a jump's flight series, s.
pub const FLIGHT_DT: f64 = 0.05;
/// The series of `metrics.csv` the page draws (the V-angle's σ too).
pub const DRAWN_SERIES: [&str; 10] = [
    "v_angle",
    "v_angle_horizontal",
    "roll_left",
    "roll_right",
    "pitch_left",
    "pitch_right",
    "pitch_slope_left",
    "pitch_slope_right",
    "opening_asymmetry",
    "roll_asymmetry",
];

/// Series on uniform times: `t0 + k·dt`.
#[derive(Serialize)]
pub struct Uniform {
    pub t0: f64,
    pub dt: f64,
    /// One array per series; `null` where there is no value.
    pub v: Vec<Vec<Option<i32>>>,
}

#[derive(Serialize)]
pub struct Recording {
    pub id: String,
    /// `ok`, `not_converged`, `failed`.
    pub st: String,
    pub err: String,
    pub it: Option<usize>,
    /// Every noise class within its consistency band.
    pub cons: Option<bool>,
    /// σ of roll0, pitch0, yaw0 (deg), the largest relative σ of the gyro biases and of the
    /// magnetometer parameters (%).
    pub sig: [Option<f64>; 5],
    /// Roll, pitch, yaw (0.1°) and, on their own coarser grid, their σ (0.01°).
    pub att: Option<Uniform>,
    pub std: Option<Uniform>,
}

#[derive(Serialize)]
pub struct Jump {
    pub f: String,
    /// Index into `athletes`.
    pub a: usize,
    pub j: String,
    pub st: String,
    /// Indices into `recs` (left, right).
    pub l: Option<usize>,
    pub r: Option<usize>,
    /// Clock offset and σ, s.
    pub o: Option<[f64; 2]>,
    /// Take-off on the left ski's clock (the only ski's for one alone) and flight time, s.
    pub to: Option<f64>,
    pub fl: Option<f64>,
    /// The summary numbers in the order of `metrics`, `[value, σ]`.
    pub m: Vec<Option<[f64; 2]>>,
    pub n: Vec<String>,
    /// [`DRAWN_SERIES`] over the flight (0.1°), then the V-angle's σ (0.01°).
    pub ts: Option<Uniform>,
}

#[derive(Serialize)]
pub struct CampData {
    pub title: String,
    pub series: Vec<&'static str>,
    pub metrics: Vec<[&'static str; 2]>,
    pub athletes: Vec<String>,
    pub recs: Vec<Recording>,
    pub jumps: Vec<Jump>,
}

fn deci(x: f64) -> Option<i32> {
    x.is_finite().then(|| (x * 10.0).round() as i32)
}

fn centi(x: f64) -> Option<i32> {
    x.is_finite().then(|| (x * 100.0).round() as i32)
}

/// `points` uniform samples over the recording of one of its columns.
fn resample(
    a: &Attitude,
    points: usize,
    pick: impl Fn(&crate::jumps::inputs::AttitudeAt) -> [f64; 3],
    unit: fn(f64) -> Option<i32>,
) -> Uniform {
    let (first, last) = (a.time[0], a.time[a.time.len() - 1]);
    let dt = (last - first) / (points - 1) as f64;
    let mut v: Vec<Vec<Option<i32>>> = (0..3).map(|_| Vec::with_capacity(points)).collect();
    for k in 0..points {
        let at = a.at((first + k as f64 * dt).min(last));
        for (j, col) in v.iter_mut().enumerate() {
            col.push(at.as_ref().and_then(|x| unit(pick(x)[j])));
        }
    }
    Uniform { t0: first, dt, v }
}

fn recording(row: &SummaryEntry, out: &Path) -> Recording {
    let attitude = (row.status != "failed")
        .then(|| load_attitude(&out.join(&row.id).join("attitude.csv")).ok())
        .flatten();
    let max_rel = |names: &[&str]| {
        names
            .iter()
            .filter_map(|n| row.value(&format!("{n}_rel_std")))
            .map(|x| 100.0 * x)
            .reduce(f64::max)
    };
    Recording {
        id: row.id.clone(),
        st: row.status.clone(),
        err: row.error.clone(),
        it: row.iterations,
        cons: row.columns.get("consistent").and_then(|c| c.parse().ok()),
        sig: [
            row.value("roll0_std"),
            row.value("pitch0_std"),
            row.value("yaw0_std"),
            max_rel(&["gyro_bias_x", "gyro_bias_y", "gyro_bias_z"]),
            max_rel(&[
                "mag_bias_x",
                "mag_bias_y",
                "mag_bias_z",
                "mag_scale_x",
                "mag_scale_y",
                "mag_scale_z",
            ]),
        ],
        att: attitude
            .as_ref()
            .map(|a| resample(a, RECORDING_POINTS, |x| x.angles, deci)),
        std: attitude
            .as_ref()
            .map(|a| resample(a, RECORDING_STD_POINTS, |x| x.std, centi)),
    }
}

/// The flight series of a jump on a [`FLIGHT_DT`] grid (nearest earlier sample).
fn flight_series(s: &SeriesFile) -> Option<Uniform> {
    let (first, last) = (*s.time.first()?, *s.time.last()?);
    let points = ((last - first) / FLIGHT_DT).floor() as usize + 1;
    let columns: Vec<&[Option<(f64, f64)>]> = DRAWN_SERIES
        .iter()
        .map(|n| s.column(n).unwrap_or(&[]))
        .collect();
    let mut v: Vec<Vec<Option<i32>>> = (0..=DRAWN_SERIES.len())
        .map(|_| Vec::with_capacity(points))
        .collect();
    for k in 0..points {
        let t = first + k as f64 * FLIGHT_DT;
        let i = s.time.partition_point(|&x| x <= t + 1e-9).saturating_sub(1);
        for (c, col) in columns.iter().enumerate() {
            v[c].push(col.get(i).copied().flatten().and_then(|(x, _)| deci(x)));
        }
        let sigma = columns[0]
            .get(i)
            .copied()
            .flatten()
            .and_then(|(_, s)| centi(s));
        v[DRAWN_SERIES.len()].push(sigma);
    }
    Some(Uniform {
        t0: first,
        dt: FLIGHT_DT,
        v,
    })
}

/// Gathers everything the page shows from the batch's outputs in `out`.
pub fn gather(out: &Path) -> Result<CampData> {
    let summary = load_summary(&out.join("summary.csv"))?;
    let folders = crate::jumps::files::load_jump_folders(&out.join(JUMPS_CSV))?;
    let jump_files: Vec<(JumpFile, Option<SeriesFile>)> = folders
        .par_iter()
        .map(|f| -> Result<_> {
            let dir = out.join(JUMPS_DIR).join(f);
            let file = load_jump_file(&dir.join("metrics.json"))?;
            let series = dir.join("metrics.csv");
            let series = if series.exists() {
                Some(load_series(&series)?)
            } else {
                None
            };
            Ok((file, series))
        })
        .collect::<Result<_>>()?;
    let recs: Vec<Recording> = summary.par_iter().map(|r| recording(r, out)).collect();
    let index: HashMap<&str, usize> = recs
        .iter()
        .enumerate()
        .map(|(i, r)| (r.id.as_str(), i))
        .collect();
    let mut athletes: Vec<String> = Vec::new();
    let mut jumps = Vec::new();
    for (file, series) in &jump_files {
        let a = match athletes.iter().position(|x| x == &file.athlete) {
            Some(a) => a,
            None => {
                athletes.push(file.athlete.clone());
                athletes.len() - 1
            }
        };
        let rec = |ski: &Option<crate::jumps::files::SkiFile>| {
            ski.as_ref().and_then(|s| index.get(s.id.as_str()).copied())
        };
        jumps.push(Jump {
            f: file.folder.clone(),
            a,
            j: file.jump.clone(),
            st: file.status.clone(),
            l: rec(&file.left),
            r: rec(&file.right),
            o: file.clock.as_ref().map(|c| [c.offset_s, c.offset_std_s]),
            to: file.takeoff_s,
            fl: file.landing_s.zip(file.takeoff_s).map(|(l, t)| l - t),
            m: SUMMARY
                .iter()
                .map(|(name, _)| {
                    file.metric(name)
                        .and_then(|m| Some([m.value?, m.std.unwrap_or(f64::NAN)]))
                })
                .collect(),
            n: file.notes.clone(),
            ts: series.as_ref().and_then(flight_series),
        });
    }
    let title = out
        .canonicalize()
        .ok()
        .and_then(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
        .unwrap_or_else(|| out.display().to_string());
    Ok(CampData {
        title,
        series: DRAWN_SERIES.to_vec(),
        metrics: SUMMARY.iter().map(|&(n, u)| [n, u]).collect(),
        athletes,
        recs,
        jumps,
    })
}
