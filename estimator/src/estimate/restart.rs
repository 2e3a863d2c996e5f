//! Further starts for a fit that does not explain the data (issue 15).
//!
//! The likelihood of a recording is far from convex in the magnetometer's biases and scale
//! factors: started tens of µT away (the ellipsoid guess refused because the sensor did not
//! turn enough, so the definition's zeros), the optimiser can settle where the gyro biases and
//! the attitude absorb the misfit. Such a fit does not explain the data ([`super::explained`]),
//! so [`super::run`] tries these starts in order until one does, each with the other
//! parameters at the initial guess:
//!
//! 1. the magnetometer calibrated on the attitude without it: the smoother at the initial guess
//!    without the magnetometer (gyro from the initial attitude, pseudo attitude on the in-run),
//!    then per axis the line of its readings against the calibrated field value
//!    ([`super::calibration`]); or, if the initial guess already is that calibration (a jump
//!    whose start it made nearer), the ellipsoid fit of the readings;
//! 2. its biases from the sphere of the field's known magnitude through the readings, scale
//!    factors zero;
//! 3. the definition's values (zeros), if the initial guess was not already them;
//! 4. in a recording with more than one rest, the first fit's estimate with one rest's sensor
//!    readings left out, for each rest in turn ([`without_each_rest`]): a sensor put down
//!    where the field is disturbed.

use telemark_models::Model;

use super::calibration::{dead_reckoned_guess, ellipsoid_guess, find_vector_sensor, sphere_guess};
use super::fit::Candidate;
use super::objective::MlObjective;
use super::{EstimateError, Settings, Setup};
use crate::phases::NoiseClass;

/// The further starts, labelled in words; a start that cannot be made gets a note instead.
pub(super) fn starts<M: Model + ?Sized>(
    model: &M,
    setup: &Setup,
    notes: &mut Vec<String>,
) -> Vec<(String, Vec<f64>)> {
    let (nx, nu, np) = (model.nx(), model.nu(), model.np());
    let theta0 = &setup.theta0;
    let Some(sensor) = find_vector_sensor(
        model,
        &setup.inputs[..nu],
        &theta0[nx..nx + np],
        &setup.constants,
    ) else {
        return Vec::new();
    };
    let (lower, upper) = (&setup.bounds.lower, &setup.bounds.upper);
    let within = |j: usize, v: f64| v >= lower[nx + j] && v <= upper[nx + j];
    let with = |bias: [f64; 3], scale: [f64; 3]| {
        let mut t = theta0.clone();
        for a in 0..3 {
            t[nx + sensor.bias[a]] = bias[a];
            t[nx + sensor.scale[a]] = scale[a];
        }
        t
    };
    let mut out = Vec::new();
    let defaults: Vec<f64> = model.parameters().iter().map(|p| p.initial).collect();
    let label = |what: &str| format!("a magnetometer {what}");
    match dead_reckoned_guess(model, setup, theta0, &sensor, within) {
        // The initial guess already is this calibration (see `dead_reckoned_start`): the
        // ellipsoid's is the alternative.
        Ok((bias, scale)) if with(bias, scale) == *theta0 => {
            if let Ok((bias, scale)) = ellipsoid_guess(&sensor, &setup.measurements, within) {
                out.push((
                    label("calibration from the ellipsoid of its readings"),
                    with(bias, scale),
                ));
            }
        }
        Ok((bias, scale)) => out.push((
            label("calibration on the attitude without it"),
            with(bias, scale),
        )),
        Err(why) => notes.push(format!(
            "no restart from a magnetometer calibration on the attitude without it: {why}"
        )),
    }
    match sphere_guess(&sensor, &setup.measurements, within) {
        Ok(bias) => out.push((
            label("bias from the sphere of the field's magnitude"),
            with(bias, [0.0; 3]),
        )),
        Err(why) => notes.push(format!(
            "no restart from the sphere of the field's magnitude: {why}"
        )),
    }
    let zeros = with(
        sensor.bias.map(|j| defaults[j]),
        sensor.scale.map(|j| defaults[j]),
    );
    if zeros != *theta0 {
        out.push(("the magnetometer's definition values".to_owned(), zeros));
    }
    out
}

/// Further starts for a recording with more than one rest, one per rest: the estimate `fitted`
/// (its noise back at the initial guess) with that rest's sensor readings left out, as if the
/// gating had flagged them, each with its label.
///
/// A sensor put down where the field is disturbed (on a steel table, by a laptop) reads a
/// steady field there that the rest of the recording contradicts, so the innovation gating
/// cannot find it: the fit turns the initial attitude and the calibration to explain it, and
/// the innovations stay small where they are disturbed and grow where they are not. Left out,
/// the rest's readings lie far outside their predicted distribution, and the gating keeps them
/// out; a rest that was not disturbed is let back in by the gating's first round.
pub(super) fn without_each_rest(
    setup: &Setup,
    fitted: &[f64],
) -> Vec<(String, Vec<f64>, Vec<bool>)> {
    let classes = &setup.noise.class_of;
    let mut rests: Vec<(usize, usize)> = Vec::new();
    for (k, c) in classes.iter().enumerate() {
        if *c != NoiseClass::Still {
            continue;
        }
        match rests.last_mut() {
            Some(last) if last.1 + 1 == k => last.1 = k,
            _ => rests.push((k, k)),
        }
    }
    if rests.len() < 2 {
        return Vec::new();
    }
    let mut start = fitted.to_vec();
    let noise = setup.noise.first..setup.noise.first + setup.noise.parameters.len();
    start[noise.clone()].copy_from_slice(&setup.theta0[noise]);
    rests
        .into_iter()
        .map(|(first, last)| {
            let mut excluded = vec![false; classes.len()];
            excluded[first..=last].fill(true);
            let label = format!(
                "the first fit's estimate, the readings of the rest at {:.1}-{:.1} s left out",
                setup.time[first], setup.time[last]
            );
            (label, start.clone(), excluded)
        })
        .collect()
}

/// The candidate to keep: the last if it explains the data (the starts stop at the first that
/// does), otherwise the one with the lowest cost on the readings every candidate kept.
pub(super) fn choose<M: Model + ?Sized>(
    model: &M,
    setup: &Setup,
    tried: &[Candidate],
    settings: &Settings,
) -> Result<usize, EstimateError> {
    let last = tried.len() - 1;
    if tried[last].unexplained.is_none() || last == 0 {
        return Ok(last);
    }
    let n = setup.time.len();
    let sensors = super::fit::sensor_outputs(model);
    let mut excluded = vec![false; n];
    for c in tried {
        for d in &c.disturbances {
            excluded[d.first..=d.last].fill(true);
        }
    }
    let common = setup.without_readings(&excluded, sensors);
    let mut obj = MlObjective::new(model, &common, settings.mode, settings.sensitivities);
    let mut best = (0, f64::INFINITY);
    for (i, c) in tried.iter().enumerate() {
        let Ok(e) = crate::lm::Objective::evaluate(&mut obj, &c.fit.theta, false);
        if e.cost < best.1 {
            best = (i, e.cost);
        }
    }
    Ok(best.0)
}

/// What the starts gave, in one sentence.
pub(super) fn note(tried: &[Candidate], kept: usize) -> String {
    let first = &tried[0];
    let why = first
        .unexplained
        .as_deref()
        .unwrap_or("it does not explain the data");
    let others: Vec<String> = tried[1..]
        .iter()
        .map(|c| {
            format!(
                "{} (cost {:.1} after {} iterations{})",
                c.label,
                c.fit.cost,
                c.fit.iterations,
                if c.unexplained.is_some() {
                    ", not explained"
                } else {
                    ", explained"
                }
            )
        })
        .collect();
    let verdict = if tried[kept].unexplained.is_none() {
        format!(
            "the fit from {} explains the data and is kept",
            tried[kept].label
        )
    } else {
        format!(
            "none explains the data; the fit from {} has the lowest cost and is kept",
            tried[kept].label
        )
    };
    format!(
        "the fit from {} (cost {:.1}) did not explain the data ({why}); further starts: {}; {verdict}",
        first.label,
        first.fit.cost,
        others.join("; ")
    )
}
