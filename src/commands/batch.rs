//! `telemark batch`: every recording of a camp manifest, in parallel, past failures.

use std::io::IsTerminal as _;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use anyhow::{Context, Result, anyhow, bail};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;

use super::estimate::{
    EstimateOptions, Estimated, MODEL, Outcome, estimate_recording, guarded, jump_folder,
    parse_cost, parse_sensitivities, read_sources,
};
use crate::formats::camp::{Camp, CampRecording, load_camp};
use crate::formats::output::{Status, SummaryRow, write_summary};

mod resume;

/// `--shard K/N`: the recordings at 1-based positions K, K+N, K+2N, … of the manifest, so
/// `--shard $SLURM_ARRAY_TASK_ID/N` with `#SBATCH --array=1-N` covers a camp exactly once.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// 1-based, `1..=count`.
    pub index: usize,
    pub count: usize,
}

impl Shard {
    /// Whether the recording at 0-based manifest position `i` belongs to this shard.
    pub fn contains(self, i: usize) -> bool {
        i % self.count == self.index - 1
    }
}

impl FromStr for Shard {
    type Err = anyhow::Error;
    fn from_str(s: &str) -> Result<Self> {
        let bad =
            || anyhow!("--shard `{s}`: expected K/N with 1 ≤ K ≤ N (K is 1-based, e.g. 1/4 … 4/4)");
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count) = (
            k.trim().parse::<usize>().map_err(|_| bad())?,
            n.trim().parse::<usize>().map_err(|_| bad())?,
        );
        if count == 0 || index == 0 || index > count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

/// How to run a batch.
#[derive(Debug, Clone, Default)]
pub struct BatchOptions {
    /// Parallel estimates; default the available cores.
    pub jobs: Option<usize>,
    pub shard: Option<Shard>,
    /// Levenberg-Marquardt iteration limit of every estimate (default the estimator's).
    pub max_iterations: Option<usize>,
    /// The model of every estimate instead of the manifest's (default ski_euler).
    pub model: Option<String>,
    /// Skip the recordings whose outputs are complete and were made from the same inputs and
    /// settings (see `resume`), reading their summary rows back from those outputs.
    pub resume: bool,
    /// Also write the camp report `OUT/report.html` (after the jump analysis).
    pub report: bool,
    /// Correct every estimate's σ for correlated measurement errors, as the manifest's
    /// `correlated_errors` does.
    pub correlated_errors: bool,
}

/// One estimate's outcome: a recording's, or one jump's of a session recording.
#[derive(Debug)]
pub struct BatchItem {
    pub recording: CampRecording,
    /// The jump within a session recording; `None` for a recording of one jump.
    pub jump: Option<SessionJump>,
    pub result: Result<Estimated, String>,
}

/// Which jump of a session recording an item is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SessionJump {
    /// 1-based position in the recording.
    pub number: usize,
    /// Take-off time on the recording's time axis, s.
    pub takeoff: f64,
}

impl BatchItem {
    /// What to tell the user as it happens: a failure or a run that did not converge.
    fn note(&self) -> Option<String> {
        match &self.result {
            Ok(e) if e.status == Status::NotConverged => {
                Some(format!("warning: {}: not converged", self.id()))
            }
            Err(e) => Some(format!("error: {}: {e}", self.id())),
            Ok(_) => None,
        }
    }

    /// The summary's id: the manifest id, and for a jump of a session `<id>/jump-NN`, which is
    /// also its output folder relative to the batch's.
    pub fn id(&self) -> String {
        match self.jump {
            None => self.recording.id.clone(),
            Some(j) => format!("{}/{}", self.recording.id, jump_folder(j.number)),
        }
    }
}

/// What a batch did.
#[derive(Debug)]
pub struct BatchOutcome {
    pub camp: Camp,
    /// Recordings of the batch (of the shard).
    pub recordings: usize,
    /// The estimates made in this run, in manifest order and, within a session, in recording
    /// order (not those `--resume` skipped).
    pub items: Vec<BatchItem>,
    /// Recordings `--resume` skipped: their outputs were complete and current.
    pub skipped: usize,
    /// Recordings `--resume` estimated again, with the reason (outputs missing, partial or
    /// stale), in manifest order.
    pub rerun: Vec<(String, String)>,
    /// The summary's rows, in manifest order: skipped recordings' read back from their outputs.
    pub rows: Vec<SummaryRow>,
    pub summary_path: PathBuf,
    /// The jump analysis and the report (not for a shard: it needs the whole camp).
    pub analysis: Option<crate::jumps::AfterBatch>,
}

impl BatchOutcome {
    pub fn failed(&self) -> usize {
        self.count(Status::Failed)
    }

    pub fn count(&self, status: Status) -> usize {
        self.rows.iter().filter(|r| r.status == status).count()
    }
}

/// What became of one recording of the batch.
struct Done {
    items: Vec<BatchItem>,
    rows: Vec<SummaryRow>,
    /// `Some(None)`: skipped by `--resume`; `Some(Some(reason))`: estimated again.
    resumed: Option<Option<String>>,
}

/// The summary file: `summary.csv`, or `summary-K-of-N.csv` for `--shard K/N` so that the
/// shards of an array job can share one output folder without overwriting each other.
pub fn summary_name(shard: Option<Shard>) -> String {
    match shard {
        None => "summary.csv".to_owned(),
        Some(s) => format!("summary-{}-of-{}.csv", s.index, s.count),
    }
}

/// Estimates every recording of the manifest (of the shard) into `out/<id>/` and writes the
/// summary. An entry without phases whose recording holds several jumps gives one estimate and
/// one summary row per jump, in `out/<id>/jump-NN/` with the id `<id>/jump-NN`. A recording or
/// a jump that fails is reported in the summary and the batch goes on; only a manifest that
/// cannot be used at all is an error here.
pub fn batch(manifest: &Path, out: &Path, opts: &BatchOptions) -> Result<BatchOutcome> {
    let camp = load_camp(manifest)?;
    let d = &camp.defaults;
    let estimate_opts = EstimateOptions {
        model: opts
            .model
            .clone()
            .or_else(|| d.model.clone())
            .unwrap_or_else(|| MODEL.to_owned()),
        hill: camp.hill.clone(),
        date: camp.date,
        mag_ref_ned_ut: d.mag_ref_ned_ut,
        units: d.units,
        cost: match &d.cost {
            Some(c) => parse_cost(c)?,
            None => Default::default(),
        },
        sensitivities: match &d.sensitivities {
            Some(s) => parse_sensitivities(s)
                .with_context(|| format!("{}: [defaults] sensitivities", manifest.display()))?,
            None => Default::default(),
        },
        bounds: Vec::new(),
        max_iterations: opts.max_iterations,
        noise: d
            .noise
            .settings()
            .map_err(|e| anyhow::anyhow!("{}: [defaults] {e}", manifest.display()))?,
        max_gap: d
            .max_gap
            .unwrap_or(crate::formats::recording::DEFAULT_MAX_GAP_S),
        correlated_errors: opts.correlated_errors || d.correlated_errors,
    };
    let chosen: Vec<&CampRecording> = camp
        .recordings
        .iter()
        .enumerate()
        .filter(|(i, _)| opts.shard.is_none_or(|s| s.contains(*i)))
        .map(|(_, r)| r)
        .collect();
    std::fs::create_dir_all(out)
        .with_context(|| format!("{}: cannot create the output folder", out.display()))?;

    let jobs = opts.jobs.unwrap_or_else(|| {
        std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
    });
    if jobs == 0 {
        bail!("--jobs must be at least 1");
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .context("cannot start the worker threads")?;
    let interactive = std::io::stderr().is_terminal();
    let target = if interactive {
        ProgressDrawTarget::stderr()
    } else {
        ProgressDrawTarget::hidden()
    };
    let bar = ProgressBar::with_draw_target(Some(chosen.len() as u64), target);
    bar.set_style(
        ProgressStyle::with_template(
            "{bar:40} {pos}/{len} recordings  {elapsed} (eta {eta})  {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let say = |note: String| {
        // Above the bar on a terminal; plain lines in a log file.
        if interactive {
            bar.println(note);
        } else {
            eprintln!("{note}");
        }
    };
    // Longest recordings first (by file size), each taken by whichever worker is free: no
    // long recording is left to run alone at the end while the other cores idle.
    let mut order: Vec<usize> = (0..chosen.len()).collect();
    let size = |i: usize| std::fs::metadata(&chosen[i].file).map_or(0, |m| m.len());
    order.sort_by_cached_key(|&i| std::cmp::Reverse(size(i)));
    let mut done: Vec<(usize, Done)> = pool.install(|| {
        order
            .into_iter()
            .par_bridge()
            .map(|i| {
                let r = chosen[i];
                let dir = out.join(&r.id);
                // An entry's own axes, for a sensor mounted unlike the camp's others.
                let estimate_opts = &EstimateOptions {
                    units: camp.units_of(r),
                    ..estimate_opts.clone()
                };
                let resumed = opts.resume.then(|| {
                    let current = read_sources(&r.file, r.phases.as_deref(), estimate_opts);
                    match current {
                        Ok(sources) => resume::current_rows(r, &sources.provenance, &dir),
                        Err(e) => Err(format!("{e:#}")),
                    }
                });
                let done = match resumed {
                    Some(Ok(rows)) => Done {
                        items: Vec::new(),
                        rows,
                        resumed: Some(None),
                    },
                    resumed => {
                        let reason = resumed.map(|r| r.err());
                        if let Some(Some(why)) = &reason {
                            say(format!("resume: {}: {why}; estimating it again", r.id));
                        }
                        let items = estimate(r, estimate_opts, &dir);
                        for note in items.iter().filter_map(BatchItem::note) {
                            say(note);
                        }
                        Done {
                            rows: items.iter().map(summary_row).collect(),
                            items,
                            resumed: reason,
                        }
                    }
                };
                bar.set_message(r.id.clone());
                bar.inc(1);
                (i, done)
            })
            .collect()
    });
    bar.finish_and_clear();
    done.sort_by_key(|(i, _)| *i);

    let mut outcome = BatchOutcome {
        camp: camp.clone(),
        recordings: chosen.len(),
        items: Vec::new(),
        skipped: 0,
        rerun: Vec::new(),
        rows: Vec::new(),
        summary_path: out.join(summary_name(opts.shard)),
        analysis: None,
    };
    for (r, (_, d)) in chosen.iter().zip(done) {
        match d.resumed {
            Some(None) => outcome.skipped += 1,
            Some(Some(why)) => outcome.rerun.push((r.id.clone(), why)),
            None => {}
        }
        outcome.items.extend(d.items);
        outcome.rows.extend(d.rows);
    }
    write_summary(&outcome.summary_path, &outcome.rows)?;
    if opts.shard.is_none() {
        outcome.analysis = Some(crate::jumps::after_batch(&outcome.camp, out, opts.report)?);
    }
    Ok(outcome)
}

/// Estimates one recording of the batch into `dir`: one item, or one per jump of a session.
fn estimate(r: &CampRecording, opts: &EstimateOptions, dir: &Path) -> Vec<BatchItem> {
    let run = guarded(&r.file, || {
        estimate_recording(&r.file, r.phases.as_deref(), opts, dir)
    });
    // The attitude rows are in the recording's attitude.csv by now; a camp of hundreds would
    // otherwise hold every one of them until the summary is written.
    let item = |jump, result: Result<Estimated, String>| BatchItem {
        recording: r.clone(),
        jump,
        result: result.map(|e| Estimated {
            attitude: Vec::new(),
            ..e
        }),
    };
    match run {
        Ok(Outcome::Single(e)) => vec![item(None, Ok(*e))],
        Ok(Outcome::Session(jumps)) => jumps
            .into_iter()
            .map(|j| {
                let jump = SessionJump {
                    number: j.number,
                    takeoff: j.takeoff,
                };
                let label = j.label();
                let result = j.result.map_err(|e| format!("{label}: {e:#}"));
                item(Some(jump), result)
            })
            .collect(),
        Err(e) => vec![item(None, Err(format!("{e:#}")))],
    }
}

/// The summary row of an estimate made in this run: from what it wrote, as `--resume` reads
/// it back.
fn summary_row(item: &BatchItem) -> SummaryRow {
    let failed = |error: String| SummaryRow {
        id: item.id(),
        status: Status::Failed,
        error,
        iterations: None,
        cost: None,
        values: None,
        rel_std: None,
        jump_in_recording: item.jump.map(|j| j.number),
        takeoff_s: item.jump.map(|j| j.takeoff),
        initial_attitude_std: None,
        noise: None,
        consistent: None,
    };
    match &item.result {
        Ok(e) => resume::summary_row(item.id(), &e.params).unwrap_or_else(failed),
        Err(msg) => failed(msg.clone()),
    }
}
