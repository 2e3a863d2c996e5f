//! `telemark estimate`: one recording, its phases and the hill → attitude, sensor errors, report.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use rayon::prelude::*;
use telemark_estimator::estimate::{
    self as est, ClassConsistency, CostMode, HillGeometry, MlEstimate, NoiseSettings,
    Sensitivities, Settings,
};
use telemark_estimator::lm::IterationRecord;
use telemark_models::Model;

use crate::formats::FormatError;
use crate::formats::field::{Date, reference_field};
use crate::formats::hill::Hill;
use crate::formats::mounting::check_mounting;
use crate::formats::output::{
    AttitudeRow, BridgedReport, ClassReport, ConsistencyReport, DisturbanceReport, NOISE_COLUMNS,
    NoiseValue, PARAMETERS, Parameter, Params, StartReport, Status, write_attitude, write_params,
};
use crate::formats::phases::{Phases, parse_phases};
use crate::formats::plausibility::{check_gyro_range, check_mag_axes, check_mag_norm};
use crate::formats::provenance::{JumpOf, OutputFile, Provenance};
use crate::formats::recording::{Recording, Units, parse_recording_with_gaps};
use crate::formats::shown;

mod detection;
mod params;
pub(crate) mod report_inputs;
pub(crate) use params::{
    disturbance_spans, noise_parameters, params_with, robustness_reports, theta_entry,
};
use params::{noise_columns, noise_unit, other_parameters, params_json, the_twelve};
mod sources;
mod words;

use detection::detect_landing;
pub use detection::{DetectedJump, detect_jumps};
use sources::truth_path;
pub use sources::{Sources, read_sources, sources_with};
use words::{step_outcome, verdict};

/// The model every command estimates with.
pub const MODEL: &str = "ski_euler";

/// A smoothed pitch closer than this to ±90° is refused: the z-y-x Euler angles are singular
/// there (`tan θ` and `1/cos θ` in the kinematics), so roll and yaw are meaningless.
pub const SINGULAR_PITCH_MARGIN_DEG: f64 = 5.0;

/// Relative finite-difference steps: forward as the estimator's default, central as its
/// `sensitivity_schemes` test (second-order accurate, so a larger step is the better trade-off).
const FD_FORWARD_STEP: f64 = 1e-6;
const FD_CENTRAL_STEP: f64 = 1e-4;

/// How to estimate a recording.
#[derive(Debug, Clone)]
pub struct EstimateOptions {
    /// The model (`telemark models`); [`MODEL`] unless the user names another. Its states are
    /// the Euler angles or map to them through its outputs `roll`, `pitch`, `yaw`.
    pub model: String,
    pub hill: Hill,
    /// Date of the jump, for the World Magnetic Model.
    pub date: Date,
    /// Reference field override, north-east-down, µT.
    pub mag_ref_ned_ut: Option<[f64; 3]>,
    pub units: Units,
    pub cost: CostMode,
    pub sensitivities: Sensitivities,
    /// Bound overrides `(params.json name, lower, upper)` in the units of `params.json`.
    pub bounds: Vec<(String, f64, f64)>,
    /// Levenberg-Marquardt iteration limit; `None` = the estimator's default (50).
    pub max_iterations: Option<usize>,
    pub noise: NoiseSettings,
    /// The longest gap bridged, s of missing time (`--max-gap`).
    pub max_gap: f64,
    /// Correct the σ for correlated measurement errors (`--correlated-errors`).
    pub correlated_errors: bool,
}

/// What an estimate wrote, kept in memory for `batch` and `demo`.
#[derive(Debug, Clone)]
pub struct Estimated {
    pub status: Status,
    pub params: Params,
    /// In the order and units of [`PARAMETERS`].
    pub values: [f64; 12],
    pub std: [Option<f64>; 12],
    pub rel_std: [Option<f64>; 12],
    /// Take-off time of the jump on the recording's time axis, s.
    pub takeoff: f64,
    pub time: Vec<f64>,
    /// Per sample, degrees, roll and yaw wrapped to [−180°, 180°).
    pub attitude_deg: Vec<[f64; 3]>,
    /// Achievable 1σ per sample, degrees.
    pub attitude_std_deg: Vec<[f64; 3]>,
    /// The noise σ used, in the order of [`NOISE_COLUMNS`].
    pub noise: [NoiseValue; 8],
    /// Every noise class within its consistency band.
    pub consistent: bool,
    /// Warnings of the run (also in `params.json`'s log).
    pub warnings: Vec<String>,
    /// The rows of `attitude.csv`.
    pub attitude: Vec<AttitudeRow>,
}

/// `paper`, `fem` or `pem`.
pub fn parse_cost(s: &str) -> Result<CostMode> {
    match s {
        "paper" => Ok(CostMode::Paper),
        "fem" => Ok(CostMode::Fem),
        "pem" => Ok(CostMode::Pem),
        _ => bail!("unknown cost `{s}`; expected paper, fem or pem"),
    }
}

/// `analytic`, `fd-forward` or `fd-central`.
pub fn parse_sensitivities(s: &str) -> Result<Sensitivities> {
    match s {
        "analytic" => Ok(Sensitivities::Analytic),
        "fd-forward" => Ok(Sensitivities::FdForward {
            rel_step: FD_FORWARD_STEP,
        }),
        "fd-central" => Ok(Sensitivities::FdCentral {
            rel_step: FD_CENTRAL_STEP,
        }),
        _ => bail!("unknown sensitivities `{s}`; expected analytic, fd-forward or fd-central"),
    }
}

fn sensitivities_name(s: Sensitivities) -> &'static str {
    match s {
        Sensitivities::Analytic => "analytic",
        Sensitivities::FdForward { .. } => "fd-forward",
        Sensitivities::FdCentral { .. } => "fd-central",
    }
}

/// Parses `NAME=LO:HI`, NAME one of the `params.json` names, LO and HI in its unit there
/// (degrees for `roll0`, `pitch0`, `yaw0`); `LO == HI` fixes the parameter.
pub fn parse_bound(s: &str) -> Result<(String, f64, f64)> {
    let usage = || {
        let names: Vec<&str> = PARAMETERS.iter().map(|(n, _)| *n).collect();
        format!(
            "--bounds `{s}`: expected NAME=LO:HI with NAME one of {}",
            names.join(", ")
        )
    };
    let (name, range) = s.split_once('=').ok_or_else(|| anyhow!(usage()))?;
    let name = name.trim();
    if !PARAMETERS.iter().any(|(n, _)| *n == name) {
        bail!(usage());
    }
    let (lo, hi) = range.split_once(':').ok_or_else(|| anyhow!(usage()))?;
    let num = |x: &str| {
        x.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| !v.is_nan())
            .ok_or_else(|| anyhow!("--bounds `{s}`: `{x}` is not a number"))
    };
    let (lo, hi) = (num(lo)?, num(hi)?);
    if lo > hi {
        bail!(
            "--bounds `{s}`: the lower bound {} is above the upper bound {}",
            shown(lo),
            shown(hi)
        );
    }
    Ok((name.to_owned(), lo, hi))
}

/// θ name of the estimator for a `params.json` name, and the factor from the `params.json`
/// unit to the estimator's.
fn theta_name(name: &str) -> (String, f64) {
    match name {
        "roll0" => ("initial_roll".into(), 1f64.to_radians()),
        "pitch0" => ("initial_pitch".into(), 1f64.to_radians()),
        "yaw0" => ("initial_yaw".into(), 1f64.to_radians()),
        other => (other.into(), 1.0),
    }
}

/// Wraps an angle in degrees to [−180°, 180°).
fn wrap_deg(x: f64) -> f64 {
    (x + 180.0).rem_euclid(360.0) - 180.0
}

/// The recording's channels, named as the model's inputs and outputs (every sample kept), the
/// saturated gyro readings marked.
fn channels(rec: &Recording) -> est::Recording {
    super::orientation::channels(rec, false)
}

/// One optimiser step of `params.json`'s log.
pub(super) fn log_line(names: &[String], rec: &IterationRecord) -> String {
    let outcome = step_outcome(rec.accepted, rec.rejection.as_ref());
    let active: Vec<&str> = rec
        .active_bounds
        .iter()
        .filter_map(|&i| names.get(i).map(String::as_str))
        .collect();
    format!(
        "iteration {}: cost {:.6} -> {:.6}, damping {:.3e}, step {:.3e}, gain {:.3}, {outcome}{}",
        rec.iteration,
        rec.cost_before,
        rec.cost,
        rec.damping,
        rec.step_norm,
        rec.gain_ratio,
        if active.is_empty() {
            String::new()
        } else {
            format!(", at bounds: {}", active.join(" "))
        }
    )
}

/// What [`estimate_recording`] did.
#[derive(Debug)]
pub enum Outcome {
    /// One jump (a phases file was given, or one jump was detected), written into the output
    /// folder itself.
    Single(Box<Estimated>),
    /// A session recording of several jumps, each estimated on its own samples and written into
    /// `<out>/jump-01/`, `<out>/jump-02/`, … (`jump_folder`), in recording order.
    Session(Vec<JumpOutcome>),
}

/// One jump of a session recording.
#[derive(Debug)]
pub struct JumpOutcome {
    /// 1-based position in the recording.
    pub number: usize,
    /// How many jumps the recording holds.
    pub count: usize,
    /// Take-off time on the recording's time axis, s: what identifies the jump in the raw data.
    pub takeoff: f64,
    pub out_dir: PathBuf,
    /// The estimate, or why this jump failed (the other jumps are still estimated).
    pub result: Result<Estimated>,
}

impl JumpOutcome {
    /// `jump 2 of 3 (take-off at 81.23 s)`, for messages.
    pub fn label(&self) -> String {
        format!(
            "jump {} of {} (take-off at {:.2} s)",
            self.number, self.count, self.takeoff
        )
    }
}

/// The folder of jump `number` (1-based) of a session inside the output folder: `jump-01`, ….
pub fn jump_folder(number: usize) -> String {
    format!("jump-{number:02}")
}

/// Runs `f`, turning a panic into an error naming the recording: one broken estimate must not
/// take down the others of a session or a batch.
pub fn guarded<T>(recording: &Path, f: impl FnOnce() -> Result<T>) -> Result<T> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).unwrap_or_else(|_| {
        bail!(
            "{}: internal error (the estimator panicked); please report it",
            recording.display()
        )
    })
}

/// Estimates a recording and writes `attitude.csv`, `params.json` and `report.svg` into
/// `out_dir`, or, for a session recording of several jumps (no phases file given), each jump's
/// into its own `out_dir/jump-NN/`. Nothing is written for a jump unless every check of it passed
/// (see the module docs of [`crate::commands`]). A run that did not converge is not an error: its
/// best iterate is written with `converged: false` and the status is [`Status::NotConverged`].
///
/// # Errors
/// Whatever stops the whole recording: an unreadable recording or phases file, a failed
/// detection, no reference field; and for a single jump its estimate's failure. A session's
/// jumps fail one by one, in [`Outcome::Session`].
pub fn estimate_recording(
    recording: &Path,
    phases: Option<&Path>,
    opts: &EstimateOptions,
    out_dir: &Path,
) -> Result<Outcome> {
    super::orientation::model_by_name(&opts.model)?;
    let sources = read_sources(recording, phases, opts)?;
    estimate_sources(recording, phases, sources, opts, out_dir)
}

/// As [`estimate_recording`], from inputs already read ([`read_sources`], or [`sources_with`]
/// for a recording held in memory, named `recording` in messages and outputs).
pub fn estimate_sources(
    recording: &Path,
    phases: Option<&Path>,
    sources: Sources,
    opts: &EstimateOptions,
    out_dir: &Path,
) -> Result<Outcome> {
    let model = super::orientation::model_by_name(&opts.model)?;
    let rec = parse_recording_with_gaps(recording, &sources.recording, opts.units, opts.max_gap)?;
    let mut jumps = match (phases, &sources.phases) {
        (Some(path), Some(bytes)) => {
            let mut phases = parse_phases(path, bytes)?;
            let mut notes: Vec<String> = phases
                .check_against(&rec)?
                .iter()
                .map(ToString::to_string)
                .collect();
            if phases.landing.is_none() {
                notes.push(detect_landing(&rec, &opts.hill, &mut phases));
            }
            vec![DetectedJump {
                samples: 0..rec.time.len(),
                phases,
                notes,
            }]
        }
        _ => detect_jumps(&rec, &opts.hill, &opts.units.axes)?,
    };
    let count = jumps.len();
    let provenance = |number: usize, jump: &DetectedJump| Provenance {
        jump: JumpOf {
            number,
            count,
            takeoff_s: jump.phases.takeoff,
        },
        ..sources.provenance.clone()
    };
    let field = reference_field(&opts.hill, opts.date, opts.mag_ref_ned_ut)?;
    if jumps.len() == 1 {
        // The only segment spans the whole recording.
        let jump = jumps.remove(0);
        let provenance = provenance(1, &jump);
        let e = estimate_jump(
            model,
            &rec,
            &jump.phases,
            jump.notes,
            field,
            opts,
            out_dir,
            None,
            provenance,
        )?;
        return Ok(Outcome::Single(Box::new(e)));
    }
    let outcomes = jumps
        .into_par_iter()
        .enumerate()
        .map(|(i, jump)| {
            let number = i + 1;
            let dir = out_dir.join(jump_folder(number));
            let label = format!("jump {number} of {count}");
            let provenance = provenance(number, &jump);
            let result = guarded(recording, || {
                let part = rec.slice(jump.samples);
                estimate_jump(
                    model,
                    &part,
                    &jump.phases,
                    jump.notes,
                    field,
                    opts,
                    &dir,
                    Some(&label),
                    provenance,
                )
            });
            JumpOutcome {
                number,
                count,
                takeoff: jump.phases.takeoff,
                out_dir: dir,
                result,
            }
        })
        .collect();
    Ok(Outcome::Session(outcomes))
}

/// The checks of what a jump's sensors read against what they can read, per jump, so that a
/// magnetic disturbance during one jump of a session fails only that one.
fn check_sensors(
    rec: &Recording,
    phases: &Phases,
    field: [f64; 3],
    geometry: &HillGeometry,
    opts: &EstimateOptions,
) -> Result<(), FormatError> {
    let norm = field.iter().map(|v| v * v).sum::<f64>().sqrt();
    check_mag_norm(rec, opts.units.mag, norm)?;
    check_gyro_range(rec, opts.units.gyro)?;
    check_mag_axes(rec)?;
    check_mounting(
        rec,
        phases,
        (geometry.gamma, geometry.alpha),
        &opts.units.axes,
    )
}

/// Adds to `params` what the model estimates beyond the paper's 12, the noise it used and the
/// robustness reports; returns the noise columns of the summary.
fn add_model_parameters(
    model: &dyn Model,
    r: &est::MlEstimate,
    params: &mut Params,
) -> [NoiseValue; 8] {
    params.parameters.extend(other_parameters(r));
    let noise = noise_columns(r);
    params.noise_used = NOISE_COLUMNS
        .iter()
        .zip(&noise)
        .map(|(name, n)| Parameter {
            name: (*name).to_owned(),
            unit: noise_unit(name).to_owned(),
            value: n.value.unwrap_or(f64::NAN),
            std: n.std,
            rel_std: n.rel_std,
        })
        .collect();
    robustness_reports(model, r, params);
    noise
}

/// The report's title: the file, the jump of a session, the hill and the cost.
fn report_title(
    recording: &Path,
    jump: Option<&str>,
    opts: &EstimateOptions,
    status: Status,
) -> String {
    format!(
        "{}{} on {} ({}, {})",
        recording
            .file_name()
            .map_or_else(String::new, |f| f.to_string_lossy().into_owned()),
        jump.map_or_else(String::new, |j| format!(", {j}")),
        // The hill's name without its parenthesised remarks, to keep the title short.
        opts.hill.name.split(" (").next().unwrap_or_default(),
        opts.cost.name(),
        status.as_str()
    )
}

/// Estimates one jump: `rec` holds its samples (a whole recording, or a slice of a session on
/// the session's time axis) and `phases` its phases; writes the three outputs into `out_dir`.
/// `jump` (`jump 2 of 3`) goes into the report's title.
#[allow(clippy::too_many_arguments)]
fn estimate_jump(
    model: &dyn Model,
    rec: &Recording,
    phases: &Phases,
    mut warnings: Vec<String>,
    field: [f64; 3],
    opts: &EstimateOptions,
    out_dir: &Path,
    jump: Option<&str>,
    provenance: Provenance,
) -> Result<Estimated> {
    let recording = rec.path.as_path();
    let geometry = opts.hill.geometry();
    check_sensors(rec, phases, field, &geometry, opts)?;

    let input = channels(rec);
    let angles = super::orientation::check_model(model, &input, recording)?;
    let est_phases = est::Phases::from(phases);
    let constants = reference_constants(model, field);
    let settings = jump_settings(opts);
    let r = est::estimate(model, &input, &est_phases, &geometry, &constants, &settings)
        .with_context(|| format!("{}: the estimation failed", recording.display()))?;
    check_singularity(recording, &r, angles[1], model.name())?;
    let (values, std, rel_std) = the_twelve(model, &r, angles)?;
    let status = if r.converged {
        Status::Ok
    } else {
        Status::NotConverged
    };
    let verdict = merge_warnings(&mut warnings, &r);
    let mut params = params_json(&r, opts, &values, &std, &rel_std, &warnings, verdict);
    let noise = add_model_parameters(model, &r, &mut params);

    let Attitude {
        recorded,
        time,
        attitude_deg,
        attitude_std_deg,
        rows,
    } = attitude_of(&r, angles);

    // Build the report before writing anything, so a failure there leaves no partial set.
    let report = report_inputs::Inputs {
        model,
        recording: rec,
        phases,
        input: &input,
        est_phases: &est_phases,
        geometry: &geometry,
        estimate: &r,
        recorded: &recorded,
        attitude_deg: &attitude_deg,
        attitude_std_deg: &attitude_std_deg,
        // The initial attitude by its σ in degrees, the sensor parameters by their relative σ.
        initial_attitude_std_deg: PARAMETERS[..3]
            .iter()
            .zip(std)
            .map(|((n, _), s)| ((*n).to_owned(), s))
            .collect(),
        parameters: PARAMETERS[3..]
            .iter()
            .zip(&rel_std[3..])
            .map(|((n, _), s)| ((*n).to_owned(), *s))
            .collect(),
        noise: report_inputs::noise(&r, &params, opts),
        title: report_title(recording, jump, opts, status),
    };
    write_outputs(out_dir, &report, &rows, &mut params, provenance)?;

    Ok(Estimated {
        status,
        params,
        values,
        std,
        rel_std,
        takeoff: phases.takeoff,
        time,
        attitude_deg,
        attitude_std_deg,
        noise,
        consistent: r.consistency.all_within(),
        warnings,
        attitude: rows,
    })
}

/// The reference field as constants, for a model that has them (`mag_ref_x`, …).
fn reference_constants(model: &dyn Model, field: [f64; 3]) -> Vec<(&'static str, f64)> {
    [
        ("mag_ref_x", field[0]),
        ("mag_ref_y", field[1]),
        ("mag_ref_z", field[2]),
    ]
    .into_iter()
    .filter(|(name, _)| model.constants().iter().any(|c| c.name == *name))
    .collect()
}

/// The estimator's settings of a jump from the command's options (bounds in θ's units).
fn jump_settings(opts: &EstimateOptions) -> Settings {
    let mut settings = Settings {
        mode: opts.cost,
        sensitivities: opts.sensitivities,
        bounds: opts
            .bounds
            .iter()
            .map(|(n, lo, hi)| {
                let (name, k) = theta_name(n);
                (name, lo * k, hi * k)
            })
            .collect(),
        noise: opts.noise.clone(),
        max_gap: opts.max_gap,
        correlated_errors: opts.correlated_errors,
        ..Settings::default()
    };
    if let Some(m) = opts.max_iterations {
        settings.lm.max_iterations = m;
    }
    settings
}

/// Adds the estimator's warnings to the phases' (without repeating what those, or the verdict,
/// say) and returns the verdict in words, also a warning when the fit did not converge.
fn merge_warnings(warnings: &mut Vec<String>, r: &MlEstimate) -> String {
    let told_no_static = !warnings.is_empty(); // the phases' only warning: no static window
    for w in &r.warnings {
        // The estimator says the same about a missing static window in its own words, and its
        // `not converged: <status>` is the verdict below, in words.
        let repeat = told_no_static && w.starts_with("no sample in a static window")
            || w.starts_with("not converged: ");
        if !repeat && !warnings.contains(w) {
            warnings.push(w.clone());
        }
    }
    let verdict = verdict(
        r.status,
        r.converged,
        r.unexplained.as_deref(),
        r.iterations,
        r.evaluations,
    );
    if !r.converged {
        warnings.push(verdict.clone());
    }
    verdict
}

/// The attitude of the recorded samples (those inserted to bridge a gap stay internal), in
/// degrees, from the model's angle outputs `angles` with their achievable σ.
pub(crate) struct Attitude {
    pub recorded: Vec<usize>,
    pub time: Vec<f64>,
    pub attitude_deg: Vec<[f64; 3]>,
    pub attitude_std_deg: Vec<[f64; 3]>,
    pub rows: Vec<AttitudeRow>,
}

pub(crate) fn attitude_of(r: &MlEstimate, angles: [usize; 3]) -> Attitude {
    let recorded: Vec<usize> = (0..r.time.len()).filter(|&k| r.recorded[k]).collect();
    let time: Vec<f64> = recorded.iter().map(|&k| r.time[k]).collect();
    let attitude_deg: Vec<[f64; 3]> = recorded
        .iter()
        .map(|&k| {
            let y = r.output(k);
            [
                wrap_deg(y[angles[0]].to_degrees()),
                y[angles[1]].to_degrees(),
                wrap_deg(y[angles[2]].to_degrees()),
            ]
        })
        .collect();
    let attitude_std_deg: Vec<[f64; 3]> = recorded
        .iter()
        .map(|&k| angles.map(|i| r.output_std[k * r.ny + i].to_degrees()))
        .collect();
    let rows = (0..recorded.len())
        .map(|j| AttitudeRow {
            time_s: time[j],
            angles_deg: attitude_deg[j],
            std_deg: attitude_std_deg[j],
        })
        .collect();
    Attitude {
        recorded,
        time,
        attitude_deg,
        attitude_std_deg,
        rows,
    }
}

/// Writes a jump's output set into `out_dir`: the report first, under a temporary name (if
/// plotting fails, nothing has been written), then `attitude.csv`, then `params.json` with the
/// provenance naming the other two by their content, and last the report under its name. An
/// interruption anywhere leaves a set that `batch --resume` sees as incomplete.
fn write_outputs(
    out_dir: &Path,
    report: &report_inputs::Inputs,
    rows: &[AttitudeRow],
    params: &mut Params,
    mut provenance: Provenance,
) -> Result<()> {
    std::fs::create_dir_all(out_dir)
        .with_context(|| format!("{}: cannot create the output folder", out_dir.display()))?;
    let report_tmp = out_dir.join(".report.svg.partial");
    if let Err(e) = report_inputs::write(&report_tmp, report) {
        let _ = std::fs::remove_file(&report_tmp);
        return Err(e.context(format!("{}: cannot write report.svg", out_dir.display())));
    }
    let attitude = out_dir.join("attitude.csv");
    write_attitude(&attitude, rows)?;
    provenance.outputs = vec![
        OutputFile::of("attitude.csv", &attitude)?,
        OutputFile::of("report.svg", &report_tmp)?,
    ];
    params.provenance = Some(provenance);
    write_params(&out_dir.join("params.json"), params)?;
    std::fs::rename(&report_tmp, out_dir.join("report.svg"))
        .with_context(|| format!("{}: cannot write report.svg", out_dir.display()))?;
    Ok(())
}

/// Refuses an attitude that passes within [`SINGULAR_PITCH_MARGIN_DEG`] of ±90° pitch.
fn check_singularity(recording: &Path, r: &MlEstimate, pitch: usize, model: &str) -> Result<()> {
    let limit = 90.0 - SINGULAR_PITCH_MARGIN_DEG;
    for k in 0..r.time.len() {
        let pitch = r.output(k)[pitch].to_degrees();
        if pitch.abs() > limit {
            bail!(
                "{}: at t = {:.3} s the smoothed pitch is {pitch:.1}°, within {SINGULAR_PITCH_MARGIN_DEG}° of ±90°: \
                 the Euler angles of the model `{model}` are singular there (gimbal lock), so its roll and yaw are meaningless; \
                 no output written",
                recording.display(),
                r.time[k]
            );
        }
    }
    Ok(())
}
