//! What the jump analysis reads back from a batch's outputs: `summary.csv`, each estimate's
//! `attitude.csv` and `params.json`, and the landing time (from the manifest's phases file, or
//! detected in the recording as `estimate` detected it). Reading the written files, not the
//! estimate's in-memory results, keeps this module independent of how the estimate is made.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};

use crate::formats::camp::{Camp, CampRecording};
use crate::formats::output::load_params;
use crate::formats::phases::load_phases;
use crate::formats::recording::load_recording;

/// One ski's estimated attitude, as `attitude.csv` holds it: degrees, yaw relative to the hill
/// axis, and the achievable σ of each angle.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Attitude {
    /// s, strictly increasing, on the ski's own clock.
    pub time: Vec<f64>,
    /// Roll, pitch, yaw, degrees.
    pub angles: Vec<[f64; 3]>,
    /// Their σ, degrees.
    pub std: Vec<[f64; 3]>,
}

/// The attitude at one instant: angles and σ, degrees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeAt {
    pub angles: [f64; 3],
    pub std: [f64; 3],
}

/// `a - b` wrapped into (−180°, 180°].
pub fn wrap_deg(d: f64) -> f64 {
    let w = (d + 180.0).rem_euclid(360.0) - 180.0;
    if w == -180.0 { 180.0 } else { w }
}

impl Attitude {
    /// Linear interpolation at `t` (yaw and roll along the shorter way round); `None` outside
    /// the recording.
    pub fn at(&self, t: f64) -> Option<AttitudeAt> {
        let (first, last) = (*self.time.first()?, *self.time.last()?);
        if !(first..=last).contains(&t) {
            return None;
        }
        let i = self
            .time
            .partition_point(|&x| x <= t)
            .min(self.time.len() - 1);
        let i = i.max(1);
        let (t0, t1) = (self.time[i - 1], self.time[i]);
        let s = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
        let (a0, a1) = (self.angles[i - 1], self.angles[i]);
        let (s0, s1) = (self.std[i - 1], self.std[i]);
        Some(AttitudeAt {
            angles: std::array::from_fn(|j| {
                let d = if j == 1 {
                    a1[j] - a0[j]
                } else {
                    wrap_deg(a1[j] - a0[j])
                };
                a0[j] + s * d
            }),
            std: std::array::from_fn(|j| s0[j] + s * (s1[j] - s0[j])),
        })
    }

    /// The median sample interval, s.
    pub fn sample_interval(&self) -> f64 {
        let mut d: Vec<f64> = self.time.windows(2).map(|w| w[1] - w[0]).collect();
        if d.is_empty() {
            return f64::NAN;
        }
        let mid = d.len() / 2;
        *d.select_nth_unstable_by(mid, f64::total_cmp).1
    }
}

/// The columns of `attitude.csv` the analysis needs: the angles and their σ (not the
/// quaternion that follows them).
const ANGLE_COLUMNS: usize = 7;

fn attitude_columns() -> &'static [&'static str] {
    &crate::formats::output::ATTITUDE_COLUMNS[..ANGLE_COLUMNS]
}

/// A CSV file opened, with its header.
pub fn open_csv(
    path: &Path,
    trim: csv::Trim,
) -> Result<(csv::Reader<std::fs::File>, csv::StringRecord)> {
    let mut reader = csv::ReaderBuilder::new()
        .trim(trim)
        .from_path(path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    let header = reader
        .headers()
        .with_context(|| format!("{}:1: cannot read the header", path.display()))?
        .clone();
    Ok((reader, header))
}

/// Reads `attitude.csv`; a mistake is reported with the file, line and column.
pub fn load_attitude(path: &Path) -> Result<Attitude> {
    let (mut reader, header) = open_csv(path, csv::Trim::All)?;
    let index = column_indices(path, &header, attitude_columns())?;
    let mut a = Attitude::default();
    for (row, record) in reader.records().enumerate() {
        let line = row + 2;
        let record = record.with_context(|| format!("{}:{line}: not CSV", path.display()))?;
        let mut v = [0.0; ANGLE_COLUMNS];
        for (k, &i) in index.iter().enumerate() {
            v[k] = number(path, line, attitude_columns()[k], record.get(i))?;
        }
        if a.time.last().is_some_and(|&t| v[0] <= t) {
            bail!(
                "{}:{line}: column `time_s`: {} s does not come after the previous sample's",
                path.display(),
                v[0]
            );
        }
        a.time.push(v[0]);
        a.angles.push([v[1], v[2], v[3]]);
        a.std.push([v[4], v[5], v[6]]);
    }
    if a.time.len() < 2 {
        bail!("{}: fewer than two samples", path.display());
    }
    Ok(a)
}

/// The positions of `columns` in `header`, or an error naming the first one missing.
pub fn column_indices(
    path: &Path,
    header: &csv::StringRecord,
    columns: &[&str],
) -> Result<Vec<usize>> {
    columns
        .iter()
        .map(|c| {
            header
                .iter()
                .position(|h| h.trim_start_matches('\u{feff}') == *c)
                .ok_or_else(|| anyhow!("{}:1: missing column `{c}`", path.display()))
        })
        .collect()
}

/// A finite number from a CSV field, or an error naming the file, line and column.
pub fn number(path: &Path, line: usize, column: &str, field: Option<&str>) -> Result<f64> {
    let text = field.unwrap_or("");
    match text.parse::<f64>() {
        Ok(x) if x.is_finite() => Ok(x),
        _ => bail!(
            "{}:{line}: column `{column}`: `{}` is not a finite number",
            path.display(),
            text.chars().take(40).collect::<String>()
        ),
    }
}

/// One row of `summary.csv`, the fields the analysis and the report use.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SummaryEntry {
    pub id: String,
    /// `ok`, `not_converged` or `failed`.
    pub status: String,
    pub error: String,
    pub iterations: Option<usize>,
    /// Every other column by name, as text (empty where the estimate has no value).
    pub columns: HashMap<String, String>,
}

impl SummaryEntry {
    /// The number in column `name`, if there is one.
    pub fn value(&self, name: &str) -> Option<f64> {
        self.columns
            .get(name)?
            .parse()
            .ok()
            .filter(|x: &f64| x.is_finite())
    }
}

/// Reads `summary.csv` (by column names, so columns added later do not matter).
pub fn load_summary(path: &Path) -> Result<Vec<SummaryEntry>> {
    let (mut reader, header) = open_csv(path, csv::Trim::None)?;
    let index = column_indices(path, &header, &["id", "status", "error", "iterations"])?;
    let mut rows = Vec::new();
    for (row, record) in reader.records().enumerate() {
        let line = row + 2;
        let record = record.with_context(|| format!("{}:{line}: not CSV", path.display()))?;
        let field = |i: usize| record.get(index[i]).unwrap_or("").to_owned();
        let columns = header
            .iter()
            .zip(record.iter())
            .map(|(h, v)| (h.to_owned(), v.to_owned()))
            .collect();
        rows.push(SummaryEntry {
            id: field(0),
            status: field(1),
            error: field(2),
            iterations: field(3).parse().ok(),
            columns,
        });
    }
    Ok(rows)
}

/// One estimate of the batch (a recording, or one jump of a session recording) with the
/// manifest entry it came from.
#[derive(Debug, Clone)]
pub struct Estimate {
    /// The summary's id: `<id>` or `<id>/jump-NN`.
    pub id: String,
    pub entry: CampRecording,
    /// Which jump of a session recording; `None` for a recording of one jump.
    pub jump_in_recording: Option<usize>,
    pub summary: SummaryEntry,
    /// The folder of its outputs.
    pub dir: PathBuf,
}

impl Estimate {
    /// Whether it has outputs to analyse (converged or not).
    pub fn has_outputs(&self) -> bool {
        self.summary.status != "failed"
    }
}

/// The estimates of `camp` in manifest order, matched to the summary's rows; a manifest entry
/// without a row (the batch was interrupted before it) is left out.
pub fn estimates(camp: &Camp, summary: &[SummaryEntry], out: &Path) -> Vec<Estimate> {
    let mut by_id: HashMap<&str, Vec<&SummaryEntry>> = HashMap::new();
    for row in summary {
        let recording = row.id.split('/').next().unwrap_or(&row.id);
        by_id.entry(recording).or_default().push(row);
    }
    let mut list = Vec::new();
    for entry in &camp.recordings {
        for row in by_id.get(entry.id.as_str()).into_iter().flatten() {
            let jump_in_recording = row
                .columns
                .get("jump_in_recording")
                .and_then(|j| j.parse().ok());
            list.push(Estimate {
                id: row.id.clone(),
                entry: entry.clone(),
                jump_in_recording,
                summary: (*row).clone(),
                dir: out.join(&row.id),
            });
        }
    }
    list
}

/// Take-off and landing of an estimate on its recording's clock, s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlightTimes {
    pub takeoff: f64,
    pub landing: Option<f64>,
}

/// The take-off the estimate used (`params.json`'s provenance) and the landing: the phases
/// file's, or else the one the detector finds for that take-off in the recording, as
/// `estimate` found it. The landing is `None`, with the reason, when neither has one.
pub fn flight_times(e: &Estimate, camp: &Camp) -> Result<(FlightTimes, Option<String>)> {
    let params_path = e.dir.join("params.json");
    let params = load_params(&params_path)?;
    let takeoff = params
        .provenance
        .map(|p| p.jump.takeoff_s)
        .or_else(|| e.summary.value("takeoff_s"))
        .ok_or_else(|| anyhow!("{}: no take-off time", params_path.display()))?;
    if let Some(path) = &e.entry.phases
        && let Some(landing) = load_phases(path)?.landing
    {
        return Ok((
            FlightTimes {
                takeoff,
                landing: Some(landing),
            },
            None,
        ));
    }
    let landing = detected_landing(&e.entry, takeoff, camp);
    Ok(match landing {
        Ok(l) => (
            FlightTimes {
                takeoff,
                landing: Some(l),
            },
            None,
        ),
        Err(why) => (
            FlightTimes {
                takeoff,
                landing: None,
            },
            Some(why),
        ),
    })
}

/// The landing the detector finds after `takeoff` in the recording.
fn detected_landing(entry: &CampRecording, takeoff: f64, camp: &Camp) -> Result<f64, String> {
    let units = camp.units_of(entry);
    let rec = load_recording(&entry.file, units).map_err(|e| e.to_string())?;
    let jumps = crate::commands::detect_jumps(&rec, &camp.hill, &units.axes)
        .map_err(|e| format!("{e:#}"))?;
    jumps
        .iter()
        .find(|j| (j.phases.takeoff - takeoff).abs() < 0.05)
        .and_then(|j| j.phases.landing)
        .filter(|&l| l > takeoff)
        .ok_or_else(|| {
            format!(
                "{}: no landing detected after the take-off at {takeoff:.2} s",
                entry.file.display()
            )
        })
}
