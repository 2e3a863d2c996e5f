//! Jump analysis (issue #13): the two skis of a jump together.
//!
//! After a batch, every jump of the camp manifest is found (`pairing`: the `athlete`, `jump`
//! and `ski` fields), its two skis' clocks aligned on the jump itself, and the metrics a coach
//! reads (`metrics`: V-angle, roll, pitch, asymmetry, with σ) computed from the two estimated
//! attitudes, read back from the batch's files (`inputs`), and written (`files`) to
//! `OUT/jumps/<athlete>-<jump>/metrics.json`, `metrics.csv` and `OUT/jumps.csv`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use rayon::prelude::*;

pub mod files;
pub mod inputs;
pub mod metrics;
pub mod pairing;

use files::{ClockFile, JumpFile, SkiFile};
use inputs::{Attitude, Estimate, FlightTimes, load_attitude};
use metrics::{Flight, OnClock};
use pairing::JumpGroup;

/// The jump analysis' file of one row per jump.
pub const JUMPS_CSV: &str = "jumps.csv";
/// The folder of the per-jump files.
pub const JUMPS_DIR: &str = "jumps";

/// Above this RMS of the overlaid pitch curves, degrees, an alignment is reported as doubtful.
pub const DOUBTFUL_RESIDUAL_DEG: f64 = 1.0;

/// What the analysis wrote.
#[derive(Debug)]
pub struct JumpsOutcome {
    pub jumps: Vec<JumpFile>,
    pub path: PathBuf,
}

impl JumpsOutcome {
    pub fn count(&self, status: &str) -> usize {
        self.jumps.iter().filter(|j| j.status == status).count()
    }

    /// `300 jumps: 298 paired, 1 single, 1 failed; metrics in OUT/jumps.csv`.
    pub fn sentence(&self) -> String {
        format!(
            "{} jumps: {} paired, {} single, {} failed; metrics in {}",
            self.jumps.len(),
            self.count("paired"),
            self.count("single"),
            self.count("failed"),
            self.path.display()
        )
    }
}

/// What `batch` adds after its summary: the jump analysis and, if asked, the camp report.
#[derive(Debug)]
pub struct AfterBatch {
    pub jumps: JumpsOutcome,
    pub report: Option<PathBuf>,
}

/// The jump analysis of a finished batch in `out`, and the report if `report`.
pub fn after_batch(
    camp: &crate::formats::camp::Camp,
    out: &Path,
    report: bool,
) -> Result<AfterBatch> {
    let jumps = analyse(camp, out)?;
    let report = report.then(|| crate::html::write_report(out)).transpose()?;
    Ok(AfterBatch { jumps, report })
}

/// Analyses every jump of `camp` from the batch outputs in `out` (its `summary.csv` and the
/// estimates' folders), writing `out/jumps/<folder>/` and `out/jumps.csv`. A jump that cannot
/// be analysed is written with its reasons; only an unreadable summary is an error.
pub fn analyse(camp: &crate::formats::camp::Camp, out: &Path) -> Result<JumpsOutcome> {
    let summary = inputs::load_summary(&out.join("summary.csv"))?;
    let groups = pairing::group(inputs::estimates(camp, &summary, out));
    let jumps: Vec<JumpFile> = groups
        .par_iter()
        .map(|g| {
            let (file, metrics) = analyse_jump(g, camp);
            let dir = out.join(JUMPS_DIR).join(&g.folder);
            write_jump(&dir, &file, metrics.as_ref()).map(|()| file)
        })
        .collect::<Result<_>>()?;
    let path = out.join(JUMPS_CSV);
    files::write_jumps_csv(&path, &jumps)?;
    Ok(JumpsOutcome { jumps, path })
}

fn write_jump(dir: &Path, file: &JumpFile, metrics: Option<&metrics::JumpMetrics>) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    files::write_jump_file(&dir.join("metrics.json"), file)?;
    match metrics {
        Some(m) => files::write_series(&dir.join("metrics.csv"), m),
        None => {
            // A jump without metrics has no series; an old one would mislead.
            let stale = dir.join("metrics.csv");
            if stale.exists() {
                std::fs::remove_file(&stale)
                    .with_context(|| format!("{}: cannot remove", stale.display()))?;
            }
            Ok(())
        }
    }
}

/// One ski ready for the analysis, or why it is not.
struct SkiData {
    attitude: Attitude,
    flight: FlightTimes,
}

fn ski_data(
    e: &Estimate,
    camp: &crate::formats::camp::Camp,
    notes: &mut Vec<String>,
) -> Option<SkiData> {
    if !e.has_outputs() {
        notes.push(format!(
            "{}: the estimate failed: {}",
            e.id, e.summary.error
        ));
        return None;
    }
    if e.summary.status == "not_converged" {
        notes.push(format!(
            "{}: the estimate did not converge; its best iterate is used",
            e.id
        ));
    }
    let mut read = || -> Result<SkiData> {
        let attitude = load_attitude(&e.dir.join("attitude.csv"))?;
        let (flight, why) = inputs::flight_times(e, camp)?;
        if let Some(why) = why {
            notes.push(why);
        }
        Ok(SkiData { attitude, flight })
    };
    match read() {
        Ok(d) => Some(d),
        Err(err) => {
            notes.push(format!("{}: {err:#}", e.id));
            None
        }
    }
}

fn ski_file(e: &Estimate) -> SkiFile {
    SkiFile {
        id: e.id.clone(),
        status: e.summary.status.clone(),
        error: e.summary.error.clone(),
    }
}

/// Pairs, aligns and measures one jump.
fn analyse_jump(
    g: &JumpGroup,
    camp: &crate::formats::camp::Camp,
) -> (JumpFile, Option<metrics::JumpMetrics>) {
    let mut notes = g.notes.clone();
    let left = g.left.as_ref().and_then(|e| ski_data(e, camp, &mut notes));
    let right = g.right.as_ref().and_then(|e| ski_data(e, camp, &mut notes));
    let mut file = JumpFile {
        athlete: g.athlete.clone(),
        jump: g.jump.clone(),
        folder: g.folder.clone(),
        status: match (&left, &right) {
            (Some(_), Some(_)) => "paired",
            (None, None) => "failed",
            _ => "single",
        }
        .to_owned(),
        left: g.left.as_ref().map(ski_file),
        right: g.right.as_ref().map(ski_file),
        clock: None,
        takeoff_s: None,
        landing_s: None,
        metrics: files::metric_files(None),
        notes: Vec::new(),
    };
    let mut offset = 0.0;
    if let (Some(l), Some(r)) = (&left, &right) {
        match pairing::align(&l.attitude, &r.attitude, l.flight.takeoff, r.flight.takeoff) {
            Ok(fit) => {
                offset = fit.offset_s;
                if fit.at_edge {
                    notes.push(format!(
                        "the clock alignment found its best shift at the edge of ±{} s around the take-offs' difference: doubtful",
                        pairing::SEARCH_S
                    ));
                } else if fit.residual_deg > DOUBTFUL_RESIDUAL_DEG {
                    notes.push(format!(
                        "the two skis' pitch curves differ by {:.2}° RMS after the alignment: doubtful",
                        fit.residual_deg
                    ));
                }
                if !fit.agree {
                    notes.push(format!(
                        "the take-offs' difference and the pitch curves' shift disagree by {:.0} ms: a take-off time is taken to be wrong and the pitch curves alone align the clocks",
                        1e3 * (fit.pitch_offset_s - fit.takeoff_offset_s).abs()
                    ));
                }
                file.clock = Some(ClockFile {
                    offset_s: fit.offset_s,
                    offset_std_s: fit.offset_std_s,
                    takeoff_offset_s: fit.takeoff_offset_s,
                    pitch_offset_s: fit.pitch_offset_s,
                    pitch_offset_std_s: fit.pitch_offset_std_s,
                    agree: fit.agree,
                    residual_deg: fit.residual_deg,
                    samples: fit.samples,
                    drift_ppm: None,
                });
            }
            Err(why) => {
                notes.push(format!("the clocks could not be aligned: {why}"));
                file.status = "single".to_owned();
            }
        }
    }
    let paired = file.clock.is_some();
    let on_left = left.as_ref().map(|l| OnClock {
        attitude: &l.attitude,
        offset: 0.0,
    });
    let on_right = right
        .as_ref()
        .filter(|_| paired || left.is_none())
        .map(|r| OnClock {
            attitude: &r.attitude,
            offset,
        });
    // Times on the reference clock: the left ski's, or the right's when it is alone.
    let flight = flight_on_reference(
        left.as_ref(),
        right.as_ref().filter(|_| on_right.is_some()),
        offset,
        &mut notes,
    );
    let metrics = match (flight, on_left.or(on_right)) {
        (Some(flight), Some(_)) if flight.duration() >= 0.5 => {
            let m = metrics::compute(on_left, on_right, flight);
            notes.extend(m.notes.iter().cloned());
            file.takeoff_s = Some(flight.takeoff);
            file.landing_s = Some(flight.landing);
            file.metrics = files::metric_files(Some(&m));
            Some(m)
        }
        (Some(flight), Some(_)) => {
            notes.push(format!(
                "a flight of {:.2} s is too short to measure",
                flight.duration()
            ));
            None
        }
        _ => None,
    };
    file.notes = notes;
    (file, metrics)
}

/// The flight on the reference clock, from the left ski's take-off and landing (the right's,
/// moved onto that clock, where the left has none).
fn flight_on_reference(
    left: Option<&SkiData>,
    right: Option<&SkiData>,
    offset: f64,
    notes: &mut Vec<String>,
) -> Option<Flight> {
    let on_left = |r: &SkiData| FlightTimes {
        takeoff: r.flight.takeoff - offset,
        landing: r.flight.landing.map(|l| l - offset),
    };
    let (l, r) = (left.map(|l| l.flight), right.map(on_left));
    let landings = (l.and_then(|l| l.landing), r.and_then(|r| r.landing));
    if let (Some(a), Some(b)) = landings
        && (a - b).abs() > 0.1
    {
        notes.push(format!(
            "the two skis' landings are {:.2} s apart after the clock alignment",
            (a - b).abs()
        ));
    }
    let takeoff = l.or(r)?.takeoff;
    let landing = l.and_then(|l| l.landing).or(r.and_then(|r| r.landing));
    match landing {
        Some(landing) => Some(Flight { takeoff, landing }),
        None => {
            notes.push("no landing time: no flight to measure".to_owned());
            None
        }
    }
}
