//! `telemark estimate`: one recording, its phases and the hill → attitude, sensor errors, report.

use std::ops::Range;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use rayon::prelude::*;
use telemark_estimator::detect::{DetectSettings, split_jumps};
use telemark_estimator::estimate::{
    self as est, ClassConsistency, CostMode, HillGeometry, MlEstimate, NoiseSettings,
    Sensitivities, Settings, TrackRest,
};
use telemark_estimator::lm::IterationRecord;
use telemark_models::Model;

use crate::formats::field::{Date, reference_field};
use crate::formats::hill::Hill;
use crate::formats::output::{
    AttitudeRow, BridgedReport, ClassReport, ConsistencyReport, DisturbanceReport, NOISE_COLUMNS,
    NoiseValue, PARAMETERS, Parameter, Params, StartReport, Status, write_attitude, write_params,
};
use crate::formats::phases::{Phases, parse_phases};
use crate::formats::provenance::{JumpOf, OutputFile, Provenance};
use crate::formats::recording::{Recording, Units, check_mag_norm, parse_recording_with_gaps};
use crate::formats::shown;

mod sources;
mod words;

pub use sources::read_sources;
use sources::truth_path;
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

fn log_line(names: &[String], rec: &IterationRecord) -> String {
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

/// One jump found in a recording by the phase detector.
#[derive(Debug, Clone)]
pub struct DetectedJump {
    /// Its samples in the recording: all of it for a recording of one jump; for a session, from
    /// the jump's start stillness to the next jump's (see `split_jumps`).
    pub samples: Range<usize>,
    /// As a phases file would give them, on the recording's time axis.
    pub phases: Phases,
    /// A line saying what was detected, then the detector's warnings.
    pub notes: Vec<String>,
}

/// The jumps found in the recording itself (no phases file given), each with its phases as a
/// phases file would give them. A recording of one jump gives one; a session recording (the
/// sensor left running through several jumps) is split into its jumps. A doubtful detection is
/// an error that asks for a phases file.
pub fn detect_jumps(rec: &Recording, hill: &Hill) -> Result<Vec<DetectedJump>> {
    let geometry = HillGeometry {
        gamma: hill.inrun_angle_deg.to_radians(),
        alpha: hill.takeoff_angle_deg.to_radians(),
    };
    let segments = split_jumps(
        &rec.time,
        &rec.gyro,
        &rec.acc,
        &rec.mag,
        geometry,
        &DetectSettings::default(),
    )
    .map_err(|e| anyhow!("{}: automatic phase detection: {e}", rec.path.display()))?;
    let count = segments.len();
    Ok(segments
        .into_iter()
        .map(|segment| {
            let detection = segment.detection;
            let phases = Phases::from(&est::Phases::from_times(
                &detection.phases,
                TrackRest::WindowEndingAtInrun,
            ));
            let what = if count == 1 {
                "phases detected from the recording".to_owned()
            } else {
                format!(
                    "phases detected in samples {}-{} ({:.2}-{:.2} s) of the recording",
                    segment.samples.start,
                    segment.samples.end - 1,
                    rec.time[segment.samples.start],
                    rec.time[segment.samples.end - 1]
                )
            };
            let mut notes = vec![format!("no phases file: {what}: {}", detection.phases)];
            notes.extend(detection.warnings.iter().map(ToString::to_string));
            DetectedJump {
                samples: segment.samples,
                phases,
                notes,
            }
        })
        .collect())
}

/// Fills in the landing of phases from a file without one, from the detector when it finds
/// the same take-off (within 0.2 s); says what was done.
fn detect_landing(rec: &Recording, hill: &Hill, phases: &mut Phases) -> String {
    let geometry = HillGeometry {
        gamma: hill.inrun_angle_deg.to_radians(),
        alpha: hill.takeoff_angle_deg.to_radians(),
    };
    let detected = telemark_estimator::detect::detect(
        &rec.time,
        &rec.gyro,
        &rec.acc,
        &rec.mag,
        geometry,
        &DetectSettings::default(),
    );
    let path = phases.source.path.display().to_string();
    match detected {
        Ok(d)
            if (d.phases.takeoff - phases.takeoff).abs() <= 0.2
                && d.phases.landing > phases.takeoff =>
        {
            phases.landing = Some(d.phases.landing);
            format!(
                "{path} has no landing: the landing was detected at {:.2} s",
                d.phases.landing
            )
        }
        Ok(d) => format!(
            "{path} has no landing, and the detector's take-off ({:.2} s) is not the file's \
             ({:.2} s): the flight and the ground after it share one noise class",
            d.phases.takeoff, phases.takeoff
        ),
        Err(e) => format!(
            "{path} has no landing, and none was detected ({e}): the flight and the ground \
             after it share one noise class"
        ),
    }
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
    let model = super::orientation::model_by_name(&opts.model)?;
    let sources = read_sources(recording, phases, opts)?;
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
        _ => detect_jumps(&rec, &opts.hill)?,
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
    // Per jump, so that a magnetic disturbance during one jump of a session fails only that one.
    let norm = field.iter().map(|v| v * v).sum::<f64>().sqrt();
    check_mag_norm(rec, opts.units.mag, norm)?;

    let input = channels(rec);
    let est_phases = est::Phases::from(phases);
    let geometry = HillGeometry {
        gamma: opts.hill.inrun_angle_deg.to_radians(),
        alpha: opts.hill.takeoff_angle_deg.to_radians(),
    };
    // The reference field, for a model that has it as constants.
    let constants: Vec<(&str, f64)> = [
        ("mag_ref_x", field[0]),
        ("mag_ref_y", field[1]),
        ("mag_ref_z", field[2]),
    ]
    .into_iter()
    .filter(|(name, _)| model.constants().iter().any(|c| c.name == *name))
    .collect();
    let settings = Settings {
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
        ..Settings::default()
    };
    let mut settings = settings;
    if let Some(m) = opts.max_iterations {
        settings.lm.max_iterations = m;
    }
    let r = est::estimate(model, &input, &est_phases, &geometry, &constants, &settings)
        .with_context(|| format!("{}: the estimation failed", recording.display()))?;

    let angles = super::orientation::check_model(model, &input, recording)?;
    check_singularity(recording, &r, angles[1], model.name())?;
    let (values, std, rel_std) = the_twelve(model, &r, angles)?;
    let status = if r.converged {
        Status::Ok
    } else {
        Status::NotConverged
    };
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
    let mut params = params_json(&r, opts, &values, &std, &rel_std, &warnings, verdict);
    params.parameters.extend(other_parameters(&r));
    let noise = noise_columns(&r);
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

    robustness_reports(model, &r, &mut params);

    // One row per recorded sample: the samples inserted to bridge a gap stay internal.
    let recorded: Vec<usize> = (0..r.time.len()).filter(|&k| r.recorded[k]).collect();
    let mut attitude_deg = Vec::with_capacity(recorded.len());
    let mut attitude_std_deg = Vec::with_capacity(recorded.len());
    for &k in &recorded {
        let y = r.output(k);
        attitude_deg.push([
            wrap_deg(y[angles[0]].to_degrees()),
            y[angles[1]].to_degrees(),
            wrap_deg(y[angles[2]].to_degrees()),
        ]);
        attitude_std_deg.push(angles.map(|i| r.output_std[k * r.ny + i].to_degrees()));
    }
    let time: Vec<f64> = recorded.iter().map(|&k| r.time[k]).collect();
    let rows: Vec<AttitudeRow> = (0..recorded.len())
        .map(|j| AttitudeRow {
            time_s: time[j],
            angles_deg: attitude_deg[j],
            std_deg: attitude_std_deg[j],
        })
        .collect();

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
        title: format!(
            "{}{} on {} ({}, {})",
            recording
                .file_name()
                .map_or_else(String::new, |f| f.to_string_lossy().into_owned()),
            jump.map_or_else(String::new, |j| format!(", {j}")),
            // The hill's name without its parenthesised remarks, to keep the title short.
            opts.hill.name.split(" (").next().unwrap_or_default(),
            opts.cost.name(),
            status.as_str()
        ),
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
    })
}

/// The 12 of [`PARAMETERS`] in their units, with their σ and relative σ. A model whose
/// states are not the Euler angles (a quaternion) gives the initial attitude as its angle
/// outputs at the first sample, with their achievable σ (which is the Cramér-Rao σ there, the
/// smoother's own covariance of the initial state being part of it).
#[allow(clippy::type_complexity)]
fn the_twelve(
    model: &dyn Model,
    r: &MlEstimate,
    angles: [usize; 3],
) -> Result<([f64; 12], [Option<f64>; 12], [Option<f64>; 12])> {
    let mut values = [0.0; 12];
    let mut std = [None; 12];
    let mut rel_std = [None; 12];
    for (i, (name, _)) in PARAMETERS.iter().enumerate() {
        let (theta, k) = theta_name(name);
        match r.names.iter().position(|n| *n == theta) {
            Some(j) => {
                values[i] = r.theta[j] / k;
                std[i] = r.sigma[j].map(|s| s / k);
                rel_std[i] = r.relative_sigma[j];
            }
            None if i < 3 => {
                let (value, sigma) = (r.output(0)[angles[i]], r.output_std[angles[i]]);
                values[i] = value / k;
                std[i] = sigma.is_finite().then_some(sigma / k);
                rel_std[i] = std[i].map(|s| s / values[i].abs());
            }
            None => bail!(
                "the model `{}` has no parameter `{theta}`: a jump's outputs need the sensor \
                 errors of ski_euler",
                model.name()
            ),
        }
    }
    Ok((values, std, rel_std))
}

/// The model's parameters beyond the 12 of [`PARAMETERS`] (an accelerometer's biases, gyro
/// scale factors), as `params.json` lists them after the noise.
fn other_parameters(r: &MlEstimate) -> Vec<Parameter> {
    let known: Vec<String> = PARAMETERS.iter().map(|(n, _)| theta_name(n).0).collect();
    (r.nx..r.noise_layout.first)
        .filter(|&i| !known.contains(&r.names[i]))
        .map(|i| Parameter {
            name: r.names[i].clone(),
            unit: r.units[i].to_owned(),
            value: r.theta[i],
            std: r.sigma[i],
            rel_std: r.relative_sigma[i],
        })
        .collect()
}

/// `params.json` of an estimate: the 12 parameters in their `params.json` units, the estimated
/// noise, the consistency check and the log.
fn params_json(
    r: &MlEstimate,
    opts: &EstimateOptions,
    values: &[f64; 12],
    std: &[Option<f64>; 12],
    rel_std: &[Option<f64>; 12],
    warnings: &[String],
    verdict: String,
) -> Params {
    let mut log = warnings.to_vec();
    log.extend(r.log.iter().map(|l| log_line(&r.names, l)));
    log.push(verdict);
    let mut parameters: Vec<Parameter> = PARAMETERS
        .iter()
        .enumerate()
        .map(|(i, (name, unit))| Parameter {
            name: (*name).to_owned(),
            unit: (*unit).to_owned(),
            value: values[i],
            std: std[i],
            rel_std: rel_std[i],
        })
        .collect();
    parameters.extend(noise_parameters(r));
    params_with(r, (opts.cost, opts.sensitivities), parameters, log)
}

/// `params.json` of an estimate with these parameters and log (the robust fit's lists, the
/// noise used and the provenance left to fill).
pub(crate) fn params_with(
    r: &MlEstimate,
    (cost, sensitivities): (CostMode, Sensitivities),
    parameters: Vec<Parameter>,
    log: Vec<String>,
) -> Params {
    Params {
        parameters,
        converged: r.converged,
        iterations: r.iterations,
        cost: r.cost,
        cost_mode: cost.name().to_owned(),
        sensitivities: sensitivities_name(sensitivities).to_owned(),
        noise_mode: r.noise_layout.mode.name().to_owned(),
        consistency: consistency_report(r),
        noise_used: Vec::new(),
        bridged: Vec::new(),
        magnetic_disturbances: Vec::new(),
        starts: Vec::new(),
        log,
        provenance: None,
    }
}

/// What `params.json` lists of the robust fit: the bridged stretches, the magnetic
/// disturbances left out and the starts tried.
pub(crate) fn robustness_reports(model: &dyn Model, r: &MlEstimate, params: &mut Params) {
    params.bridged = bridged_report(model, r);
    params.magnetic_disturbances = r
        .disturbances
        .iter()
        .map(|d| DisturbanceReport {
            from_s: d.start,
            to_s: d.end,
            samples: d.samples,
            peak_nis: d.peak,
        })
        .collect();
    params.starts = r
        .starts
        .iter()
        .map(|s| StartReport {
            start: s.label.clone(),
            cost: s.cost,
            iterations: s.iterations,
            explained: s.unexplained.is_none(),
            kept: s.kept,
        })
        .collect();
}

/// The magnetic disturbances as the report shades them: each stretch covers its readings'
/// sampling intervals, so that a single flagged sample is still visible.
pub(crate) fn disturbance_spans(r: &MlEstimate) -> Vec<[f64; 2]> {
    let half_step = |a: usize, b: usize| 0.5 * (r.time[b] - r.time[a]);
    let last = r.time.len() - 1;
    r.disturbances
        .iter()
        .map(|d| {
            [
                d.start - half_step(d.first.saturating_sub(1), d.first),
                d.end + half_step(d.last, (d.last + 1).min(last)),
            ]
        })
        .collect()
}

/// The estimated noise σ as `params.json` lists them (angles in degrees, as everywhere in the
/// outputs).
pub(crate) fn noise_parameters(r: &MlEstimate) -> Vec<Parameter> {
    r.noise()
        .iter()
        .map(|n| {
            let k = if n.parameter.unit == "rad" {
                180.0 / std::f64::consts::PI
            } else {
                1.0
            };
            Parameter {
                name: n.parameter.name.clone(),
                unit: if k == 1.0 { n.parameter.unit } else { "deg" }.to_owned(),
                value: n.sigma * k,
                std: n.std.map(|s| s * k),
                rel_std: n.rel_std,
            }
        })
        .collect()
}

/// `params.json`'s consistency check of an estimate.
pub(crate) fn consistency_report(r: &MlEstimate) -> ConsistencyReport {
    let class_report = |c: &ClassConsistency| ClassReport {
        class: c.class.name().to_owned(),
        samples: c.samples,
        degrees_of_freedom: c.dof,
        mean: c.mean(),
        lower: c.lower / c.dof as f64,
        upper: c.upper / c.dof as f64,
        within: c.within(),
    };
    ConsistencyReport {
        band: est::BAND_PROBABILITY,
        classes: r.consistency.classes.iter().map(class_report).collect(),
        pseudo_attitude: r.consistency.pseudo.as_ref().map(class_report),
        within: r.consistency.all_within(),
    }
}

/// `params.json`'s `bridged`: a gap once with all its inputs, saturated readings per axis,
/// each with the largest achievable attitude σ inside.
fn bridged_report(model: &dyn Model, r: &MlEstimate) -> Vec<BridgedReport> {
    let mut out: Vec<(usize, usize, BridgedReport)> = Vec::new();
    for run in &r.bridged {
        let input = model.inputs()[run.input].name.to_owned();
        if let Some((_, _, b)) = out
            .iter_mut()
            .find(|(f, t, b)| (*f, *t) == (run.from, run.to) && b.kind == run.kind.name())
        {
            b.inputs.push(input);
            continue;
        }
        let inside = (run.from + 1..run.to)
            .flat_map(|k| r.achievable_std[k * r.nx..k * r.nx + 3].iter().copied())
            .fold(0.0, f64::max);
        out.push((
            run.from,
            run.to,
            BridgedReport {
                kind: run.kind.name().to_owned(),
                inputs: vec![input],
                from_s: run.start,
                to_s: run.end,
                samples: run.unknown(),
                max_std_deg: inside.to_degrees(),
            },
        ));
    }
    out.into_iter().map(|(_, _, b)| b).collect()
}

/// The unit of a [`NOISE_COLUMNS`] column as `params.json` gives it.
fn noise_unit(column: &str) -> &'static str {
    if column.starts_with("gyro") {
        "rad/s"
    } else if column.starts_with("mag") {
        "uT"
    } else {
        "deg"
    }
}

/// The σ used for every column of [`NOISE_COLUMNS`] (ski_euler's gyro, magnetometer and
/// pseudo attitude), with the Cramér-Rao σ where it was estimated.
fn noise_columns(r: &MlEstimate) -> [NoiseValue; 8] {
    let layout = &r.noise_layout;
    let noise = layout.noise_at(&r.theta);
    let nu = 3;
    let classes = noise.input_std.len() / nu;
    let estimated = |slot: Option<usize>| {
        slot.and_then(|a| r.noise().into_iter().find(|n| n.index == layout.first + a))
    };
    let mut out = [NoiseValue::default(); 8];
    for (column, name) in out.iter_mut().zip(NOISE_COLUMNS) {
        let (value, slot, k) = if let Some(class) = name.strip_prefix("gyro_noise@") {
            let c = est::NoiseClass::parse(class).map_or(0, |c| c.index().min(classes - 1));
            let dir = layout.directions.input.get(c * nu).copied().flatten();
            (noise.input_std[c * nu], dir, 1.0)
        } else {
            let i = match name {
                "mag_x_noise" => 3,
                "mag_y_noise" => 4,
                "mag_z_noise" => 5,
                _ => 0,
            };
            let dir = layout.directions.output.get(i).copied().flatten();
            let k = if i == 0 {
                180.0 / std::f64::consts::PI
            } else {
                1.0
            };
            (noise.output_std[i], dir, k)
        };
        let e = estimated(slot);
        *column = NoiseValue {
            value: Some(value * k),
            std: e.as_ref().and_then(|e| e.std).map(|s| s * k),
            rel_std: e.as_ref().and_then(|e| e.rel_std),
        };
    }
    out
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

/// Everything `report.svg` shows, gathered from the estimate.
pub(crate) mod report_inputs {
    use super::*;
    use crate::report::{Consistency, ConsistencyEntry, NoiseReport, NoiseSigma, Strip};
    use telemark_estimator::estimate::NoiseMode;

    pub(super) struct Inputs<'a> {
        pub model: &'a dyn Model,
        pub recording: &'a Recording,
        pub phases: &'a Phases,
        pub input: &'a est::Recording,
        pub est_phases: &'a est::Phases,
        pub geometry: &'a HillGeometry,
        pub estimate: &'a MlEstimate,
        /// The estimate's samples that were recorded, in order: the recording's samples.
        pub recorded: &'a [usize],
        /// Per recorded sample.
        pub attitude_deg: &'a [[f64; 3]],
        pub attitude_std_deg: &'a [[f64; 3]],
        pub initial_attitude_std_deg: Vec<(String, Option<f64>)>,
        pub parameters: Vec<(String, Option<f64>)>,
        pub noise: NoiseReport,
        pub title: String,
    }

    /// The report's noise row: the estimated noise parameters as `params.json` has them, or
    /// the σ used and why they are fixed; and the consistency check.
    pub(super) fn noise(r: &MlEstimate, params: &Params, opts: &EstimateOptions) -> NoiseReport {
        let sigma = noise_sigma;
        let estimated = r.noise();
        let (fixed, sigmas) = if estimated.is_empty() {
            let why = match (r.noise_layout.mode, opts.noise.mode) {
                (NoiseMode::Paper, _) => "by --noise paper: the paper's values".to_owned(),
                (_, NoiseMode::Fixed) => "by --noise fixed: the values given".to_owned(),
                _ if opts.cost != CostMode::Pem => format!(
                    "at their initial guess: the {} cost cannot estimate the noise",
                    opts.cost.name()
                ),
                _ => "at their initial guess".to_owned(),
            };
            let used = params.noise_used.iter().map(|p| sigma(p, false));
            (Some(why), used.collect())
        } else {
            // After the 12 parameters, `params.json` has the noise parameters in this order.
            let rows = params.parameters[PARAMETERS.len()..].iter().zip(&estimated);
            (None, rows.map(|(p, n)| sigma(p, n.at_bound)).collect())
        };
        noise_report(fixed, sigmas, &params.consistency)
    }

    /// One row of the report's noise table, from its `params.json` entry.
    pub(crate) fn noise_sigma(p: &Parameter, at_bound: bool) -> NoiseSigma {
        NoiseSigma {
            name: p.name.clone(),
            unit: match p.unit.as_str() {
                "uT" => "µT",
                "deg" => "°",
                other => other,
            }
            .to_owned(),
            value: p.value,
            std: p.std,
            at_bound,
        }
    }

    /// The report's noise row from its σ and `params.json`'s consistency check.
    pub(crate) fn noise_report(
        fixed: Option<String>,
        sigmas: Vec<NoiseSigma>,
        check: &ConsistencyReport,
    ) -> NoiseReport {
        let entry = |c: &ClassReport, label: &str| ConsistencyEntry {
            label: label.to_owned(),
            mean: c.mean,
            lower: c.lower,
            upper: c.upper,
            degrees_of_freedom: c.degrees_of_freedom,
        };
        NoiseReport {
            fixed,
            sigmas,
            consistency: Consistency {
                band: check.band,
                classes: check.classes.iter().map(|c| entry(c, &c.class)).collect(),
                pseudo: check
                    .pseudo_attitude
                    .as_ref()
                    .map(|c| entry(c, "pseudo attitude")),
            },
        }
    }

    /// Writes `report.svg` with `crate::report`.
    pub(super) fn write(path: &Path, i: &Inputs) -> Result<()> {
        let r = i.estimate;
        let n = i.recorded.len();
        let time: Vec<f64> = i.recorded.iter().map(|&k| r.time[k]).collect();
        let z = est::build_measurements(i.model, i.input, i.est_phases, i.geometry)?;
        let output = |name: &str| i.model.outputs().iter().position(|o| o.name == name);
        let angles = ["roll", "pitch", "yaw"].map(output);
        let pseudo_deg: Vec<[f64; 3]> = (0..n)
            .map(|k| {
                angles.map(|s| {
                    s.and_then(|s| z.get(k, s))
                        .map_or(f64::NAN, f64::to_degrees)
                })
            })
            .collect();
        // The magnetometer as the model predicts it at the smoothed states.
        let mag = ["mag_x", "mag_y", "mag_z"].map(output);
        let mag_estimated: Vec<[f64; 3]> = i
            .recorded
            .iter()
            .map(|&k| mag.map(|m| m.map_or(f64::NAN, |m| r.output(k)[m])))
            .collect();
        let bias = ["gyro_bias_x", "gyro_bias_y", "gyro_bias_z"].map(|b| {
            r.names
                .iter()
                .position(|n| n == b)
                .map_or(0.0, |j| r.theta[j])
        });
        let gyro_corrected: Vec<[f64; 3]> = i
            .recording
            .gyro
            .iter()
            .map(|w| [w[0] - bias[0], w[1] - bias[1], w[2] - bias[2]])
            .collect();
        let ph = i.phases;
        let phase_marks = [
            ("in-run", ph.inrun_start),
            ("transition", ph.transition_start),
            ("table", ph.table_start),
            ("take-off", ph.takeoff),
        ];
        // Simulated data: `<id>.truth.csv` beside `<id>.csv` (for a jump of a session, the
        // rows of its samples).
        let truth_path = truth_path(&i.recording.path);
        let truth: Option<Vec<[f64; 3]>> = if truth_path.is_file() {
            let t = crate::formats::truth::load_truth_attitude(&truth_path)?;
            crate::formats::truth::attitude_at(&t, &time)
        } else {
            None
        };
        let class_of: Vec<usize> = i
            .recorded
            .iter()
            .map(|&k| r.noise_layout.class_of[k].index())
            .collect();
        let classes = est::NoiseClass::ALL.map(|c| c.name().to_owned()).to_vec();
        let noise_classes = Strip::from_samples("noise class", classes, &time, &class_of);
        let disturbed = disturbance_spans(r);
        let data = crate::report::ReportData {
            title: i.title.clone(),
            time: &time,
            attitude_deg: i.attitude_deg,
            attitude_std_deg: i.attitude_std_deg,
            pseudo_deg: &pseudo_deg,
            phase_marks: &phase_marks,
            static_windows: &ph.static_windows,
            magnetic_disturbances: &disturbed,
            mag_measured: &i.recording.mag,
            mag_estimated: &mag_estimated,
            gyro_corrected: &gyro_corrected,
            initial_attitude_std_deg: &i.initial_attitude_std_deg,
            parameters: &i.parameters,
            truth_deg: truth.as_deref(),
            strips: &[noise_classes],
            noise: Some(&i.noise),
        };
        crate::report::write_report(path, &data)
    }
}
