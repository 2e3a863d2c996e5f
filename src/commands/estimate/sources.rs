//! What an estimate reads, and how its provenance describes it for `batch --resume`.

use std::path::{Path, PathBuf};

use anyhow::Result;
use telemark_estimator::estimate::{PerClass, Sensitivities};

use super::{EstimateOptions, sensitivities_name};
use crate::formats::provenance::{InputFile, Provenance};
use crate::formats::read_bytes;
use crate::formats::recording::{AccUnit, Axes, Units};
use crate::formats::shown;

/// The inputs of an estimate, read once: parsed and hashed from the same bytes.
pub struct Sources {
    pub recording: Vec<u8>,
    pub phases: Option<Vec<u8>>,
    /// Of every output set the estimate writes (its jump not yet filled in).
    pub provenance: Provenance,
}

/// Reads the files an estimate of `recording` uses — the recording, the phases file if given,
/// and the truth beside the recording if there is one (the report draws it) — and describes
/// them with the effective settings for `params.json`'s provenance: what `batch --resume`
/// compares existing outputs with.
pub fn read_sources(
    recording: &Path,
    phases: Option<&Path>,
    opts: &EstimateOptions,
) -> Result<Sources> {
    sources_with(recording, read_bytes(recording)?, phases, opts)
}

/// As [`read_sources`], with the recording's bytes already in hand (a recording handed over in
/// memory, as the Python package does, under the name `recording`).
pub fn sources_with(
    recording: &Path,
    recording_bytes: Vec<u8>,
    phases: Option<&Path>,
    opts: &EstimateOptions,
) -> Result<Sources> {
    let mut inputs = vec![InputFile::new("recording", recording, &recording_bytes)];
    let phases_bytes = match phases {
        Some(path) => {
            let bytes = read_bytes(path)?;
            inputs.push(InputFile::new("phases", path, &bytes));
            Some(bytes)
        }
        None => None,
    };
    let truth = truth_path(recording);
    if truth.is_file() {
        inputs.push(InputFile::new("truth", &truth, &read_bytes(&truth)?));
    }
    Ok(Sources {
        recording: recording_bytes,
        phases: phases_bytes,
        provenance: Provenance::new(inputs, settings_record(opts)),
    })
}

/// `<id>.truth.csv` beside `<id>.csv`: the truth of a simulated recording.
pub(super) fn truth_path(recording: &Path) -> PathBuf {
    recording.with_extension("truth.csv")
}

/// The effective settings of an estimate, for its provenance. Every option is destructured by
/// name, so that a new option does not compile until it is recorded here too.
fn settings_record(opts: &EstimateOptions) -> serde_json::Value {
    let EstimateOptions {
        model,
        hill,
        date,
        mag_ref_ned_ut,
        units:
            Units {
                gyro,
                acc,
                mag,
                axes,
            },
        cost,
        sensitivities,
        bounds,
        max_iterations,
        noise,
        max_gap,
        correlated_errors,
    } = opts;
    let per_class = |p: &PerClass| {
        let classes: serde_json::Map<String, serde_json::Value> = p
            .classes
            .iter()
            .map(|(c, v)| (c.name().to_owned(), serde_json::json!(v)))
            .collect();
        serde_json::json!({ "all": p.all, "classes": classes })
    };
    let noise = serde_json::json!({
        "mode": noise.mode.name(),
        "gyro": per_class(&noise.input_std),
        "mag": per_class(&noise.output_std),
        "pseudo_rad": per_class(&noise.pseudo_std),
        "p0": noise.p0,
    });
    let fd_rel_step = match *sensitivities {
        Sensitivities::Analytic => None,
        Sensitivities::FdForward { rel_step } | Sensitivities::FdCentral { rel_step } => {
            Some(rel_step)
        }
    };
    let bounds: Vec<String> = bounds
        .iter()
        .map(|(name, lo, hi)| format!("{name}={}:{}", shown(*lo), shown(*hi)))
        .collect();
    let mut record = serde_json::json!({
        "model": model,
        "hill": hill,
        "date": date.to_string(),
        "mag_ref_ned_ut": mag_ref_ned_ut,
        "gyro_unit": gyro.name(),
        "mag_unit": mag.name(),
        "cost": cost.name(),
        "sensitivities": sensitivities_name(*sensitivities),
        "fd_rel_step": fd_rel_step,
        "bounds": bounds,
        "max_iterations": max_iterations,
        "noise": noise,
        "max_gap_s": max_gap,
    });
    // Only where they differ from the defaults, so that the records of outputs made before
    // they existed still match.
    if *acc != AccUnit::default() {
        record["acc_unit"] = serde_json::json!(acc.name());
    }
    if *axes != Axes::default() {
        record["axes"] = serde_json::json!(axes.name());
    }
    if *correlated_errors {
        record["correlated_errors"] = serde_json::json!(true);
    }
    record
}
