//! What `params.json` says of an estimate: the 12 parameters, the noise, the model's further
//! parameters, the consistency check and the robust fit's lists.

use super::*;
use crate::formats::output::{ErrorCorrelationReport, KappaReport};

/// The 12 of [`PARAMETERS`] in their units, with their σ and relative σ. A model whose
/// states are not the Euler angles (a quaternion) gives the initial attitude as its angle
/// outputs at the first sample, with their achievable σ (which is the Cramér-Rao σ there, the
/// smoother's own covariance of the initial state being part of it).
#[allow(clippy::type_complexity)]
pub(super) fn the_twelve(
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
pub(super) fn other_parameters(r: &MlEstimate) -> Vec<Parameter> {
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
pub(super) fn params_json(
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
        error_correlation: error_correlation_report(r),
    }
}

/// θ entry `i` of an estimate under its own name with the σ `sigma`, angles in degrees.
pub(crate) fn theta_entry(r: &MlEstimate, i: usize, sigma: Option<f64>) -> Parameter {
    let k = if r.units[i] == "rad" {
        180.0 / std::f64::consts::PI
    } else {
        1.0
    };
    Parameter {
        name: r.names[i].clone(),
        unit: if k == 1.0 { r.units[i] } else { "deg" }.to_owned(),
        value: r.theta[i] * k,
        std: sigma.map(|s| s * k),
        rel_std: sigma.and_then(|s| (r.theta[i] != 0.0).then(|| s / r.theta[i].abs())),
    }
}

/// `params.json`'s correction of the σ for correlated errors, if it was made: κ of the
/// measured outputs' noise, and every θ entry before the noise with its corrected σ.
fn error_correlation_report(r: &MlEstimate) -> Option<ErrorCorrelationReport> {
    let c = r.error_correlation.as_ref()?;
    Some(ErrorCorrelationReport {
        kappa: r
            .noise_layout
            .parameters
            .iter()
            .zip(&c.kappa)
            .filter_map(|(p, kappa)| {
                kappa.map(|kappa| KappaReport {
                    name: p.name.clone(),
                    kappa,
                })
            })
            .collect(),
        parameters: (0..r.noise_layout.first)
            .map(|i| theta_entry(r, i, c.sigma[i]))
            .collect(),
    })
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
        pseudo_readings: r
            .consistency
            .declared
            .as_ref()
            .map(|(c, names)| ClassReport {
                class: names.join("+"),
                ..class_report(c)
            }),
        within: r.consistency.all_within(),
    }
}

/// `params.json`'s `bridged`: a gap once with all its inputs, saturated readings per axis,
/// each with the largest achievable attitude σ inside.
pub(super) fn bridged_report(model: &dyn Model, r: &MlEstimate) -> Vec<BridgedReport> {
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
pub(super) fn noise_unit(column: &str) -> &'static str {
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
pub(super) fn noise_columns(r: &MlEstimate) -> [NoiseValue; 8] {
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
