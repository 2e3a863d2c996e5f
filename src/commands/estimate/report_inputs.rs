//! Everything `report.svg` shows, gathered from the estimate.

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
            readings: check
                .pseudo_readings
                .as_ref()
                .map(|c| entry(c, "pseudo readings")),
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
