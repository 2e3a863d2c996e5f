//! `estimate` of a recording without a hill (issue #12): the orientation of any 9-axis IMU
//! relative to a local-level north-east-down frame whose north is magnetic north (the horizontal
//! part of the field the sensor reads), by the model `imu_9d` unless `--model` names another.
//!
//! There is no jump, so no pseudo attitude: the rest windows come from the generic detector
//! (`telemark_estimator::rest`), which also gives the gyro-bias guess and the initial state
//! (the attitude gravity and the field give at the first rest, carried back to the first sample
//! by the gyro if the recording starts in motion);
//! every other sample is of the noise class `motion`. Outputs, each written atomically:
//! - `attitude.csv` as for a jump (the reference frame is NED instead of the hill frame);
//! - `orientation_std.csv`: per sample the achievable σ of the rotation's heading (about the
//!   vertical), inclination (about the horizontal axes) and total angle, the σ of the error
//!   measures of the BROAD benchmark (`telemark score`);
//! - `params.json`: every θ entry of the model under its own name and unit (angles in degrees),
//!   the noise, the consistency check and the log;
//! - `report.svg`: the orientation with its σ, the corrected sensors and the consistency check.

use std::path::Path;

use anyhow::{Context, Result, bail};
use telemark_estimator::estimate::{
    self as est, CostMode, HillGeometry, MlEstimate, NoiseSettings, Sensitivities, Settings,
};
use telemark_estimator::rest::{RestSettings, rest_windows};
use telemark_models::Model;

use super::estimate::report_inputs::{noise_report, noise_sigma};
use super::estimate::{
    Attitude, attitude_of, disturbance_spans, log_line, noise_parameters, params_with,
    robustness_reports, theta_entry,
};
use crate::formats::output::{
    AttitudeRow, Parameter, Params, Status, write_atomic, write_attitude, write_params,
};
use crate::formats::plausibility::{
    EARTH_FIELD_MIDDLE_UT, check_acc_norm, check_gyro_range, check_mag_axes, check_mag_norm,
};
use crate::formats::recording::{Recording, Units, parse_recording_with_gaps, saturated_samples};
use crate::report::{ReportData, Strip, write_report};

/// The model of a recording without a hill unless `--model` names another.
pub const DEFAULT_MODEL: &str = "imu_9d";

/// How to estimate a recording without a hill.
#[derive(Debug, Clone)]
pub struct OrientationOptions {
    pub model: String,
    pub units: Units,
    pub cost: CostMode,
    pub sensitivities: Sensitivities,
    /// Levenberg-Marquardt iteration limit; `None` = the estimator's default.
    pub max_iterations: Option<usize>,
    pub noise: NoiseSettings,
    /// Longest gap bridged, s (see `--max-gap`).
    pub max_gap: f64,
}

/// What an orientation estimate wrote.
#[derive(Debug, Clone)]
pub struct Oriented {
    pub status: Status,
    pub params: Params,
    /// Rest windows found, s.
    pub rest: Vec<(f64, f64)>,
    pub warnings: Vec<String>,
    /// The rows of `attitude.csv`.
    pub attitude: Vec<AttitudeRow>,
}

/// The recording's channels under the names a model's inputs and outputs use. With
/// `drop_held`, a measured sensor's reading equal on all three axes to the one before is a held
/// sample (a logger that repeats the last value of a slower sensor: a third of BROAD's
/// magnetometer rows), no new measurement, so it is marked held: a model that reads it as an
/// output leaves it out, one that takes it as an input takes it as it is, as it does the gyro.
pub(crate) fn channels(rec: &Recording, drop_held: bool) -> est::Recording {
    let mut r = est::Recording::new(rec.time.clone());
    for (sensor, values, measured) in [
        ("gyro", &rec.gyro, false),
        ("acc", &rec.acc, drop_held),
        ("mag", &rec.mag, drop_held),
    ] {
        let held: Vec<bool> = (0..values.len())
            .map(|k| measured && k > 0 && values[k] == values[k - 1])
            .collect();
        for (i, axis) in ["x", "y", "z"].iter().enumerate() {
            let name = format!("{sensor}_{axis}");
            r = r
                .with_channel(&name, values.iter().map(|v| v[i]).collect())
                .with_held(&name, held.clone());
        }
    }
    for (axis, saturated) in ["x", "y", "z"].iter().zip(saturated_samples(rec)) {
        r = r.with_saturated(&format!("gyro_{axis}"), saturated);
    }
    r
}

/// The model named `name`, or an error listing the models there are.
pub fn model_by_name(name: &str) -> Result<&'static dyn Model> {
    telemark_models::by_name(name).with_context(|| {
        let known: Vec<&str> = telemark_models::MODELS.iter().map(|m| m.name()).collect();
        format!(
            "unknown model `{name}`; the models are: {}",
            known.join(", ")
        )
    })
}

/// Refuses a model that needs a channel the recording does not have, or has no attitude.
pub(crate) fn check_model(
    model: &dyn Model,
    input: &est::Recording,
    path: &Path,
) -> Result<[usize; 3]> {
    let missing: Vec<&str> = model
        .inputs()
        .iter()
        .chain(model.outputs())
        .filter(|v| !v.observed.is_pseudo())
        .map(|v| v.name)
        .filter(|n| !["roll", "pitch", "yaw"].contains(n) && input.channel(n).is_none())
        .collect();
    if !missing.is_empty() {
        bail!(
            "{}: the model `{}` needs the columns {}, which the recording does not have",
            path.display(),
            model.name(),
            missing.join(", ")
        );
    }
    let angle = |name: &str| model.outputs().iter().position(|o| o.name == name);
    match (angle("roll"), angle("pitch"), angle("yaw")) {
        (Some(r), Some(p), Some(y)) => Ok([r, p, y]),
        _ => bail!(
            "the model `{}` has no outputs named roll, pitch and yaw, so it gives no orientation \
             to write",
            model.name()
        ),
    }
}

/// Estimates the orientation of `recording` and writes the outputs into `out`.
pub fn estimate_orientation(
    recording: &Path,
    opts: &OrientationOptions,
    out: &Path,
) -> Result<Oriented> {
    model_by_name(&opts.model)?;
    let bytes = crate::formats::read_bytes(recording)?;
    estimate_orientation_of(recording, &bytes, opts, out)
}

/// As [`estimate_orientation`], from the recording's bytes (a recording held in memory, as the
/// Python package hands it over), named `recording` in messages.
pub fn estimate_orientation_of(
    recording: &Path,
    bytes: &[u8],
    opts: &OrientationOptions,
    out: &Path,
) -> Result<Oriented> {
    let model = model_by_name(&opts.model)?;
    let rec = parse_recording_with_gaps(recording, bytes, opts.units, opts.max_gap)?;
    // Without a site there is no reference field, but the Earth's and gravity still bound
    // what the sensors read: a unit mistake would otherwise fit nonsense and report it ok.
    check_mag_norm(&rec, opts.units.mag, EARTH_FIELD_MIDDLE_UT)?;
    check_gyro_range(&rec, opts.units.gyro)?;
    check_acc_norm(&rec, opts.units.acc)?;
    check_mag_axes(&rec)?;
    let input = channels(&rec, true);
    let angles = check_model(model, &input, recording)?;
    let rest = rest_windows(&rec.time, &rec.gyro, &rec.acc, &RestSettings::default());
    // Without a rest the estimator says what its guesses start from instead.
    let mut warnings = Vec::new();
    let mut settings = Settings {
        mode: opts.cost,
        sensitivities: opts.sensitivities,
        noise: opts.noise.clone(),
        max_gap: opts.max_gap,
        // A generic recording's errors in motion are not white (see the module docs).
        correlated_errors: true,
        ..Settings::default()
    };
    if let Some(n) = opts.max_iterations {
        settings.lm.max_iterations = n;
    }
    let phases = est::Phases::without_jump(rest.clone());
    let level = HillGeometry {
        gamma: 0.0,
        alpha: 0.0,
    };
    let r = est::estimate(model, &input, &phases, &level, &[], &settings)
        .with_context(|| format!("{}: the estimate could not run", recording.display()))?;
    warnings.extend(r.warnings.iter().cloned());
    let status = if r.converged {
        Status::Ok
    } else {
        Status::NotConverged
    };
    let mut params = params_of(model, &r, opts, &warnings);
    robustness_reports(model, &r, &mut params);
    let attitude = write_outputs(out, model, (&rec, &input), &r, angles, &params, &rest)?;
    Ok(Oriented {
        status,
        params,
        rest,
        warnings,
        attitude,
    })
}

/// `params.json` of an orientation estimate: θ under its own names (angles in degrees).
fn params_of(
    model: &dyn Model,
    r: &MlEstimate,
    opts: &OrientationOptions,
    warnings: &[String],
) -> Params {
    let mut parameters: Vec<Parameter> = (0..r.noise_layout.first)
        .map(|i| theta_entry(r, i, r.sigma[i]))
        .collect();
    parameters.extend(noise_parameters(r));
    let mut log = warnings.to_vec();
    log.extend(r.log.iter().map(|l| log_line(&r.names, l)));
    log.push(if r.converged {
        format!(
            "the model `{}` converged after {} iterations",
            model.name(),
            r.iterations
        )
    } else {
        format!(
            "the model `{}` did not converge ({}): {}",
            model.name(),
            r.status,
            r.unexplained.as_deref().unwrap_or("see the warnings above")
        )
    });
    params_with(r, (opts.cost, opts.sensitivities), parameters, log)
}

/// Per recorded sample (`recorded`: the estimate's samples that are the recording's, in order),
/// the achievable σ of the rotation error about the vertical (heading), about the horizontal
/// axes (inclination) and in all (the root of the trace), rad: the angles' covariance
/// `G (P^s + J C Jᵀ) Gᵀ` carried to a small rotation in the reference frame (see
/// [`rotation_std_of_euler`]). `input` holds the recording's channels.
pub fn rotation_stds(
    model: &dyn Model,
    r: &MlEstimate,
    input: &est::Recording,
    angles: [usize; 3],
    recorded: &[usize],
) -> Vec<[f64; 3]> {
    let nx = r.nx;
    let p = &r.theta[nx..nx + model.np()];
    let c: Vec<f64> = model.constants().iter().map(|c| c.default).collect();
    let columns: Vec<&[f64]> = model
        .inputs()
        .iter()
        .map(|v| input.channel(v.name).expect("checked by check_model"))
        .collect();
    let mut u = vec![0.0; model.nu()];
    let mut dgdx = vec![0.0; model.ny() * nx];
    let mut cov = vec![0.0; nx * nx];
    let mut out = Vec::with_capacity(recorded.len());
    for (j, &k) in recorded.iter().enumerate() {
        for (slot, column) in u.iter_mut().zip(&columns) {
            *slot = column[j];
        }
        let at = telemark_models::Point {
            x: r.state(k),
            u: &u,
            p,
            c: &c,
        };
        model.dgdx(&at, &mut dgdx);
        r.achievable_cov(k, &mut cov);
        let g = |a: usize, s: usize| dgdx[angles[a] * nx + s];
        let euler_cov: [[f64; 3]; 3] = std::array::from_fn(|a| {
            std::array::from_fn(|b| {
                (0..nx)
                    .map(|s| g(a, s) * (0..nx).map(|t| cov[s * nx + t] * g(b, t)).sum::<f64>())
                    .sum()
            })
        });
        let y = r.output(k);
        out.push(rotation_std_of_euler(
            &euler_cov,
            y[angles[1]],
            y[angles[2]],
        ));
    }
    out
}

/// The heading, inclination and total σ (rad) of the rotation error of z-y-x angles whose
/// covariance is `euler_cov` (roll, pitch, yaw), at this pitch and yaw: `Σ_δ = E Σ Eᵀ`.
pub fn rotation_std_of_euler(euler_cov: &[[f64; 3]; 3], pitch: f64, yaw: f64) -> [f64; 3] {
    let e = [
        [yaw.cos() * pitch.cos(), -yaw.sin(), 0.0],
        [yaw.sin() * pitch.cos(), yaw.cos(), 0.0],
        [-pitch.sin(), 0.0, 1.0],
    ];
    let var = |row: usize| -> f64 {
        (0..3)
            .map(|a| e[row][a] * (0..3).map(|b| euler_cov[a][b] * e[row][b]).sum::<f64>())
            .sum::<f64>()
            .max(0.0)
    };
    let (vx, vy, vz) = (var(0), var(1), var(2));
    [vz.sqrt(), (vx + vy).sqrt(), (vx + vy + vz).sqrt()]
}

fn write_outputs(
    out: &Path,
    model: &dyn Model,
    (rec, input): (&Recording, &est::Recording),
    r: &MlEstimate,
    angles: [usize; 3],
    params: &Params,
    rest: &[(f64, f64)],
) -> Result<Vec<AttitudeRow>> {
    std::fs::create_dir_all(out)
        .with_context(|| format!("{}: cannot create the output folder", out.display()))?;
    let Attitude {
        recorded,
        time,
        attitude_deg,
        attitude_std_deg,
        rows,
    } = attitude_of(r, angles);
    let rotation = rotation_stds(model, r, input, angles, &recorded);
    let report_tmp = out.join(".report.svg.partial");
    let report = report_data(
        model,
        rec,
        r,
        params,
        (rest, &recorded),
        (&attitude_deg, &attitude_std_deg),
        rotation.first(),
    );
    if let Err(e) = write_report_owned(&report_tmp, &report) {
        let _ = std::fs::remove_file(&report_tmp);
        return Err(e.context(format!("{}: cannot write report.svg", out.display())));
    }
    write_attitude(&out.join("attitude.csv"), &rows)?;
    write_atomic(&out.join("orientation_std.csv"), |w| {
        writeln!(
            w,
            "time_s,heading_std_deg,inclination_std_deg,total_std_deg"
        )?;
        for (t, sigma) in time.iter().zip(&rotation) {
            let [h, i, total] = sigma.map(f64::to_degrees);
            writeln!(w, "{t},{h:.6},{i:.6},{total:.6}")?;
        }
        Ok(())
    })?;
    write_params(&out.join("params.json"), params)?;
    std::fs::rename(&report_tmp, out.join("report.svg"))
        .with_context(|| format!("{}: cannot write report.svg", out.display()))?;
    Ok(rows)
}

/// What `report.svg` shows of an orientation estimate: no phases and no pseudo attitude; the
/// magnetometer as measured and as the model predicts it (outputs `mag_x`, `mag_y`, `mag_z`),
/// the gyro less the parameters named `gyro_bias_x`, … where the model has them; as the initial
/// attitude's σ, the heading, inclination and total σ of the first sample (`initial_rotation`,
/// rad), since the model's initial states need not be angles (a quaternion's are not).
fn report_data<'a>(
    model: &dyn Model,
    rec: &'a Recording,
    r: &'a MlEstimate,
    params: &Params,
    (rest, recorded): (&[(f64, f64)], &[usize]),
    (attitude_deg, std_deg): (&'a [[f64; 3]], &'a [[f64; 3]]),
    initial_rotation: Option<&[f64; 3]>,
) -> OwnedReport<'a> {
    let n = recorded.len();
    let time: Vec<f64> = recorded.iter().map(|&k| r.time[k]).collect();
    let output = |name: &str| model.outputs().iter().position(|o| o.name == name);
    let mag_index = ["mag_x", "mag_y", "mag_z"].map(output);
    let mag_estimated = recorded
        .iter()
        .map(|&k| mag_index.map(|i| i.map_or(f64::NAN, |i| r.output(k)[i])))
        .collect();
    let bias = ["gyro_bias_x", "gyro_bias_y", "gyro_bias_z"].map(|name| {
        r.names
            .iter()
            .position(|n| n == name)
            .map_or(0.0, |i| r.theta[i])
    });
    let gyro_corrected = rec
        .gyro
        .iter()
        .map(|g| [g[0] - bias[0], g[1] - bias[1], g[2] - bias[2]])
        .collect();
    let class_of: Vec<usize> = recorded
        .iter()
        .map(|&k| r.noise_layout.class_of[k].index())
        .collect();
    let classes = est::NoiseClass::ALL.map(|c| c.name().to_owned()).to_vec();
    let noise_params: Vec<&Parameter> = params
        .parameters
        .iter()
        .skip(r.noise_layout.first)
        .collect();
    let sigmas = noise_params
        .iter()
        .zip(r.noise())
        .map(|(p, n)| noise_sigma(p, n.at_bound))
        .collect();
    let relative = (r.nx..r.noise_layout.first)
        .map(|i| (r.names[i].clone(), r.relative_sigma[i]))
        .collect();
    let initial_attitude_std_deg = initial_rotation
        .map(|sigma| {
            ["heading", "inclination", "total"]
                .into_iter()
                .zip(sigma)
                .map(|(name, s)| (name.to_owned(), Some(s.to_degrees())))
                .collect()
        })
        .unwrap_or_default();
    OwnedReport {
        title: format!("{} ({})", rec.path.display(), model.name()),
        strips: vec![Strip::from_samples(
            "noise class",
            classes,
            &time,
            &class_of,
        )],
        time,
        attitude_deg,
        std_deg,
        pseudo_deg: vec![[f64::NAN; 3]; n],
        static_windows: rest.iter().map(|&(a, b)| [a, b]).collect(),
        mag_measured: &rec.mag,
        mag_estimated,
        gyro_corrected,
        parameters: relative,
        initial_attitude_std_deg,
        magnetic_disturbances: disturbance_spans(r),
        noise: noise_report(None, sigmas, &params.consistency),
    }
}

/// The owned parts of a [`ReportData`] of an orientation estimate.
struct OwnedReport<'a> {
    title: String,
    time: Vec<f64>,
    attitude_deg: &'a [[f64; 3]],
    std_deg: &'a [[f64; 3]],
    pseudo_deg: Vec<[f64; 3]>,
    static_windows: Vec<[f64; 2]>,
    magnetic_disturbances: Vec<[f64; 2]>,
    mag_measured: &'a [[f64; 3]],
    mag_estimated: Vec<[f64; 3]>,
    gyro_corrected: Vec<[f64; 3]>,
    parameters: Vec<(String, Option<f64>)>,
    initial_attitude_std_deg: Vec<(String, Option<f64>)>,
    strips: Vec<Strip>,
    noise: crate::report::NoiseReport,
}

fn write_report_owned(path: &Path, o: &OwnedReport) -> Result<()> {
    write_report(
        path,
        &ReportData {
            title: o.title.clone(),
            time: &o.time,
            attitude_deg: o.attitude_deg,
            attitude_std_deg: o.std_deg,
            pseudo_deg: &o.pseudo_deg,
            phase_marks: &[],
            static_windows: &o.static_windows,
            magnetic_disturbances: &o.magnetic_disturbances,
            mag_measured: o.mag_measured,
            mag_estimated: &o.mag_estimated,
            gyro_corrected: &o.gyro_corrected,
            initial_attitude_std_deg: &o.initial_attitude_std_deg,
            parameters: &o.parameters,
            truth_deg: None,
            strips: &o.strips,
            noise: Some(&o.noise),
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::commands::score::errors;
    use crate::formats::output::quaternion_of_euler;
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};

    #[test]
    fn the_rotation_sigma_is_that_of_the_benchmarks_error_angles() {
        // Independent reference: Monte Carlo of small angle errors with this covariance, each
        // turned into the benchmark's error angles through quaternions (`score::errors`).
        let (roll, pitch, yaw) = (0.4, -0.6, 2.2);
        let s = 1e-3;
        let l = [
            [s, 0.0, 0.0],
            [0.3 * s, 0.8 * s, 0.0],
            [-0.5 * s, 0.2 * s, 1.5 * s],
        ];
        let cov: [[f64; 3]; 3] = std::array::from_fn(|a| {
            std::array::from_fn(|b| (0..3).map(|c| l[a][c] * l[b][c]).sum())
        });
        let [h, i, t] = rotation_std_of_euler(&cov, pitch, yaw);
        let truth = quaternion_of_euler([roll, pitch, yaw]);
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        let n = 20_000;
        let mut sq = [0.0; 3];
        for _ in 0..n {
            let z: [f64; 3] = std::array::from_fn(|_| StandardNormal.sample(&mut rng));
            let d: [f64; 3] = std::array::from_fn(|a| (0..3).map(|c| l[a][c] * z[c]).sum());
            let est = quaternion_of_euler([roll + d[0], pitch + d[1], yaw + d[2]]);
            let e = errors(est, truth);
            sq = [
                sq[0] + e[1] * e[1],
                sq[1] + e[2] * e[2],
                sq[2] + e[0] * e[0],
            ];
        }
        let rms = sq.map(|v| (v / n as f64).sqrt());
        for (name, mc, sigma) in [
            ("heading", rms[0], h),
            ("inclination", rms[1], i),
            ("total", rms[2], t),
        ] {
            assert!(
                (mc / sigma - 1.0).abs() < 0.03,
                "{name}: Monte Carlo {mc:.3e}, σ {sigma:.3e}"
            );
        }
    }
}
