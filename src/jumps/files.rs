//! The files of the jump analysis: `OUT/jumps/<folder>/metrics.json` (the jump, its clock
//! alignment, the summary numbers with σ, notes), `metrics.csv` (the time series with σ) and
//! `OUT/jumps.csv` (one row per jump), with their readers for the camp report.

use std::path::Path;

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};

use super::inputs::{column_indices, number};
use super::metrics::{JumpMetrics, SERIES, SUMMARY};
use crate::formats::output::write_atomic;

/// `metrics.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JumpFile {
    pub athlete: String,
    pub jump: String,
    /// The folder under `OUT/jumps/`.
    pub folder: String,
    /// `paired` (both skis), `single` (one ski) or `failed` (no ski with an estimate).
    pub status: String,
    pub left: Option<SkiFile>,
    pub right: Option<SkiFile>,
    /// The right ski's clock against the left's (paired jumps).
    pub clock: Option<ClockFile>,
    /// Take-off and landing on the reference clock (the left ski's, or the only ski's), s.
    pub takeoff_s: Option<f64>,
    pub landing_s: Option<f64>,
    pub metrics: Vec<MetricFile>,
    pub notes: Vec<String>,
}

/// One ski of a jump.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SkiFile {
    /// The summary's id (its outputs are in `OUT/<id>/`).
    pub id: String,
    /// `ok`, `not_converged` or `failed`.
    pub status: String,
    /// Why it failed, if it did.
    pub error: String,
}

/// The clock alignment of a paired jump.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClockFile {
    /// The right ski's clock minus the left's at the take-off, s, and its σ.
    pub offset_s: f64,
    pub offset_std_s: f64,
    /// The take-offs' difference, s.
    pub takeoff_offset_s: f64,
    /// The pitch curves' best shift, s, and its σ.
    pub pitch_offset_s: f64,
    pub pitch_offset_std_s: f64,
    /// The two agree within 3 σ (else the offset is the pitch curves').
    pub agree: bool,
    /// RMS of the overlaid pitch curves' difference, degrees.
    pub residual_deg: f64,
    pub samples: usize,
    /// Not measurable from one jump: always `null` (see README).
    pub drift_ppm: Option<f64>,
}

/// One summary number.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MetricFile {
    pub name: String,
    pub unit: String,
    pub value: Option<f64>,
    /// σ, the left and right skis' parts in quadrature.
    pub std: Option<f64>,
    pub std_left: Option<f64>,
    pub std_right: Option<f64>,
}

impl JumpFile {
    /// The summary number `name`, if it has a value.
    pub fn metric(&self, name: &str) -> Option<&MetricFile> {
        self.metrics
            .iter()
            .find(|m| m.name == name && m.value.is_some())
    }
}

/// The summary numbers of `m` as written.
pub fn metric_files(m: Option<&JumpMetrics>) -> Vec<MetricFile> {
    SUMMARY
        .iter()
        .map(|&(name, unit)| {
            let v = m.and_then(|m| m.summary.iter().find(|s| s.name == name)?.value);
            MetricFile {
                name: name.to_owned(),
                unit: unit.to_owned(),
                value: v.map(|v| v.value),
                std: v.map(|v| v.std()),
                std_left: v.map(|v| v.std_left),
                std_right: v.map(|v| v.std_right),
            }
        })
        .collect()
}

pub fn write_jump_file(path: &Path, jump: &JumpFile) -> Result<()> {
    write_atomic(path, |w| {
        serde_json::to_writer_pretty(&mut *w, jump).map_err(std::io::Error::other)?;
        writeln!(w)
    })?;
    Ok(())
}

pub fn load_jump_file(path: &Path) -> Result<JumpFile> {
    let bytes = std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
    serde_json::from_slice(&bytes)
        .map_err(|e| anyhow::anyhow!("{}:{}:{}: {e}", path.display(), e.line(), e.column()))
}

/// The header of `metrics.csv`: `time_s`, then `<series>_deg` and `<series>_std_deg`.
pub fn series_header() -> Vec<String> {
    let mut h = vec!["time_s".to_owned()];
    for s in &SERIES {
        h.push(format!("{}_deg", s.name));
        h.push(format!("{}_std_deg", s.name));
    }
    h
}

/// Writes `metrics.csv`: time since the take-off, every series and its σ (empty where a ski
/// is missing).
pub fn write_series(path: &Path, m: &JumpMetrics) -> Result<()> {
    write_atomic(path, |w| {
        writeln!(w, "{}", series_header().join(","))?;
        for (k, t) in m.time.iter().enumerate() {
            write!(w, "{t:.4}")?;
            for col in &m.series {
                match col[k] {
                    Some(v) => write!(w, ",{:.4},{:.4}", v.value, v.std())?,
                    None => write!(w, ",,")?,
                }
            }
            writeln!(w)?;
        }
        Ok(())
    })?;
    Ok(())
}

/// `metrics.csv` read back: the times and, per series of [`SERIES`], `(value, σ)` per time.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SeriesFile {
    pub time: Vec<f64>,
    pub series: Vec<Vec<Option<(f64, f64)>>>,
}

impl SeriesFile {
    pub fn column(&self, name: &str) -> Option<&[Option<(f64, f64)>]> {
        let i = SERIES.iter().position(|s| s.name == name)?;
        self.series.get(i).map(Vec::as_slice)
    }
}

pub fn load_series(path: &Path) -> Result<SeriesFile> {
    let mut reader = csv::ReaderBuilder::new()
        .from_path(path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    let header = reader.headers()?.clone();
    let names = series_header();
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    let index = column_indices(path, &header, &names)?;
    let mut file = SeriesFile {
        time: Vec::new(),
        series: vec![Vec::new(); SERIES.len()],
    };
    for (row, record) in reader.records().enumerate() {
        let line = row + 2;
        let record = record.with_context(|| format!("{}:{line}: not CSV", path.display()))?;
        file.time
            .push(number(path, line, "time_s", record.get(index[0]))?);
        for (s, col) in file.series.iter_mut().enumerate() {
            let (vi, si) = (index[1 + 2 * s], index[2 + 2 * s]);
            let value = record.get(vi).unwrap_or("");
            col.push(if value.is_empty() {
                None
            } else {
                Some((
                    number(path, line, names[1 + 2 * s], Some(value))?,
                    number(path, line, names[2 + 2 * s], record.get(si))?,
                ))
            });
        }
    }
    Ok(file)
}

/// The leading columns of `jumps.csv`; then `<summary>` and `<summary>_std` for every
/// summary number, then `notes`.
const JUMP_COLUMNS: [&str; 10] = [
    "folder",
    "athlete",
    "jump",
    "status",
    "left_id",
    "right_id",
    "clock_offset_s",
    "clock_offset_std_s",
    "takeoff_s",
    "flight_s",
];

/// Writes `OUT/jumps.csv`.
pub fn write_jumps_csv(path: &Path, jumps: &[JumpFile]) -> Result<()> {
    write_atomic(path, |w| {
        let mut csv = csv::Writer::from_writer(w);
        let mut header: Vec<String> = JUMP_COLUMNS.map(String::from).to_vec();
        for (name, _) in SUMMARY {
            header.push(name.to_owned());
            header.push(format!("{name}_std"));
        }
        header.push("notes".to_owned());
        csv.write_record(&header)?;
        let opt = |x: Option<f64>| x.map(|v| format!("{v:.6}")).unwrap_or_default();
        for j in jumps {
            let mut row = vec![
                j.folder.clone(),
                j.athlete.clone(),
                j.jump.clone(),
                j.status.clone(),
                j.left.as_ref().map(|s| s.id.clone()).unwrap_or_default(),
                j.right.as_ref().map(|s| s.id.clone()).unwrap_or_default(),
                opt(j.clock.as_ref().map(|c| c.offset_s)),
                opt(j.clock.as_ref().map(|c| c.offset_std_s)),
                opt(j.takeoff_s),
                opt(j.landing_s.zip(j.takeoff_s).map(|(l, t)| l - t)),
            ];
            for m in &j.metrics {
                row.push(opt(m.value));
                row.push(opt(m.std));
            }
            row.push(j.notes.join("; "));
            csv.write_record(&row)?;
        }
        csv.flush()
    })?;
    Ok(())
}

/// The folders listed in `OUT/jumps.csv`, in order.
pub fn load_jump_folders(path: &Path) -> Result<Vec<String>> {
    let mut reader = csv::ReaderBuilder::new()
        .from_path(path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    let header = reader.headers()?.clone();
    let index = column_indices(path, &header, &["folder"])?[0];
    let mut folders = Vec::new();
    for (row, record) in reader.records().enumerate() {
        let record = record.with_context(|| format!("{}:{}: not CSV", path.display(), row + 2))?;
        folders.push(record.get(index).unwrap_or("").to_owned());
    }
    Ok(folders)
}
