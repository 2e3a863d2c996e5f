//! One fit from one start, how it is judged, and the estimate of the fit that is kept (see
//! [`super::run`]).

use telemark_models::Model;

use super::noise::{self, NoiseClass, NoiseTarget};
use super::objective::{FinalPass, MlObjective};
use super::robust::{self, Disturbance};
use super::{
    ClassConsistency, Consistency, CostMode, ErrorCorrelation, EstimateError, MlEstimate,
    Sensitivities, Settings, Setup, Start, correlation, covariance_or_zero, explained,
};
use crate::lm;

/// With noise parameters the optimiser also stops when the decrease is statistically nothing
/// (see [`lm::Settings::decrease_tolerance`]): near the optimum a variance converges linearly
/// under Gauss-Newton, so the relative tolerance alone spends iterations on decreases of 1e-5.
const NOISE_DECREASE_TOLERANCE: f64 = 1e-2;

/// The first stage (noise fixed) stops at a decrease this small (a move of about 1.4 σ): its
/// optimum is not the estimate, since freeing the noise moves the other parameters too, and the
/// second stage's first step, made within the quadratic region, covers what is left. Converged
/// to the full tolerance instead, the first stages of the README's camp (600 recordings) took
/// 1 197 steps instead of 950 (each a sensitivity pass), the second stages as many, and every
/// estimate was the same within 0.035 σ. The first stage's gating rounds stop at it too: on
/// BROAD's trials 02, 21 and 29 they refitted three, two and four times, all but one refit for
/// decreases of 0.004-0.31, and now once, once and twice, the same scores to the digit
/// printed.
const FIRST_STAGE_DECREASE_TOLERANCE: f64 = 1.0;

/// The settings of the fits of `setup`.
pub(super) fn fit_settings(setup: &Setup, settings: &Settings) -> Settings {
    let mut s = settings.clone();
    // The final fit's information comes from the pass that also gives the states'
    // sensitivities ([`finish`]), so no run computes derivatives at its final point. That
    // pass visits the innovations first, as only the exact engine does, and `pem` is the cost
    // whose relaxation changes nothing.
    s.lm.final_derivatives =
        !(s.mode == CostMode::Pem && s.sensitivities == Sensitivities::Analytic);
    // That pass also confirms an end the optimiser made without derivatives ([`finish`]).
    s.lm.provisional_end = !s.lm.final_derivatives;
    if !setup.noise.parameters.is_empty() {
        s.lm.decrease_tolerance = s.lm.decrease_tolerance.max(NOISE_DECREASE_TOLERANCE);
    }
    s
}

/// Minimises the cost of `setup` from `theta0`.
fn minimize<'a, M: Model + ?Sized>(
    model: &'a M,
    setup: &'a Setup,
    theta0: &[f64],
    settings: &Settings,
) -> Result<(lm::Fit, MlObjective<'a, M>), EstimateError> {
    let mut obj = MlObjective::new(model, setup, settings.mode, settings.sensitivities);
    match lm::minimize(&mut obj, theta0, &setup.bounds, &settings.lm) {
        Ok(fit) => Ok((fit, obj)),
        Err(lm::LmError::NonFiniteStart) => {
            // Report the smoother's own error if it is the cause.
            obj.check_at(theta0)?;
            Err(EstimateError::Optimiser(
                "cost or derivatives at the initial guess are non-finite".into(),
            ))
        }
        Err(e) => Err(EstimateError::Optimiser(e.to_string())),
    }
}

/// A fit from one start, with the readings of its disturbances excluded.
pub(super) struct Candidate {
    pub label: String,
    pub fit: lm::Fit,
    /// The setup the fit was made on: `setup` with the disturbed readings excluded.
    pub setup: Setup,
    pub disturbances: Vec<Disturbance>,
    pub consistency: Consistency,
    /// Why the fit does not explain the data, if it does not ([`explained`]).
    pub unexplained: Option<String>,
}

impl Candidate {
    pub fn summary(&self, kept: bool) -> Start {
        Start {
            label: self.label.clone(),
            cost: self.fit.cost,
            iterations: self.fit.iterations,
            unexplained: self.unexplained.clone(),
            kept,
        }
    }
}

/// Appends `later`'s log to `earlier`'s and counts both fits' iterations and evaluations
/// in `later`.
fn chain(mut earlier: lm::Fit, mut later: lm::Fit, width: usize) -> lm::Fit {
    for record in &mut earlier.log {
        if !record.step.is_empty() {
            record.step.resize(width, 0.0);
        }
    }
    later.iterations += earlier.iterations;
    later.evaluations += earlier.evaluations;
    earlier.log.append(&mut later.log);
    later.log = earlier.log;
    later
}

/// Fits `setup` from `start` and excludes the readings of disturbances by the rule of
/// [`robust`].
///
/// With noise parameters the fit has two stages: first the other parameters with the noise
/// fixed at `start`'s (the sensors' white noise), then all of them from there. Far from the
/// optimum the likelihood would otherwise explain the misfit by noise: one step inflates it by
/// up to 100×, and a variance coming down from above moves by at most ½ in `ln σ` per
/// Gauss-Newton step, which cost 10-20 iterations on jumps that take 5 with the noise fixed.
/// The gating runs in the first stage too: with its noise free the fit follows a disturbance
/// by inflating the gyro's noise (0.55 rad/s instead of 0.05 under a 33 µT anomaly on the
/// in-run), which hides it from the innovations, while with the white noise of the readings
/// it cannot. The iteration and evaluation limits hold for the two stages together, and for
/// each refit after a round of gating on its own. `excluded` are samples whose sensor readings
/// are left out from the start, as if a round of gating had flagged them (which the rounds may
/// undo).
pub(super) fn robust_fit<M: Model + ?Sized>(
    model: &M,
    setup: &Setup,
    (start, excluded): (&[f64], &[bool]),
    settings: &Settings,
    label: String,
) -> Result<Candidate, EstimateError> {
    let sensors = sensor_outputs(model);
    let seeded = excluded.contains(&true);
    let (gated_first, gated_second);
    let (fit, flags, last) = if setup.noise.parameters.is_empty() {
        let first_setup = if seeded {
            gated_first = setup.without_readings(excluded, sensors);
            &gated_first
        } else {
            setup
        };
        let (fit, obj) = minimize(model, first_setup, start, settings)?;
        gate(model, setup, fit, excluded.to_vec(), Some(obj), settings)?
    } else {
        let fixed = setup.with_noise_fixed_at(start);
        let first_setup = if seeded {
            gated_first = fixed.without_readings(excluded, sensors);
            &gated_first
        } else {
            &fixed
        };
        let mut first_settings = settings.clone();
        first_settings.lm.decrease_tolerance = settings
            .lm
            .decrease_tolerance
            .max(FIRST_STAGE_DECREASE_TOLERANCE);
        let (first, obj) = minimize(model, first_setup, &fixed.theta0, &first_settings)?;
        let (first, flags, obj) = gate(
            model,
            &fixed,
            first,
            excluded.to_vec(),
            Some(obj),
            &first_settings,
        )?;
        let mut start = start.to_vec();
        start[..first.theta.len()].copy_from_slice(&first.theta);
        let gated_fixed = fixed.without_readings(&flags, sensors);
        let mut obj = obj.unwrap_or_else(|| {
            MlObjective::new(model, &gated_fixed, settings.mode, settings.sensitivities)
        });
        noise_by_moments(&mut obj, &first.theta, &mut start, setup)?;
        // Its smoother's storage is as large as the second stage's: freed before that starts.
        drop(obj);
        let mut rest = settings.clone();
        rest.lm.max_iterations = rest.lm.max_iterations.saturating_sub(first.iterations);
        rest.lm.max_evaluations = rest.lm.max_evaluations.saturating_sub(first.evaluations);
        gated_second = setup.without_readings(&flags, sensors);
        let (second, obj) = minimize(model, &gated_second, &start, &rest)?;
        let fit = chain(first, second, setup.theta0.len());
        gate(model, setup, fit, flags, Some(obj), settings)?
    };
    let gated = setup.without_readings(&flags, sensors);
    let (disturbances, consistency) = {
        let mut obj = last.unwrap_or_else(|| {
            MlObjective::new(model, &gated, settings.mode, settings.sensitivities)
        });
        let disturbances = if flags.contains(&true) {
            let nis = obj.prediction_nis(&fit.theta, &setup.measurements, sensors)?;
            robust::stretches(&flags, &nis, &setup.time)
        } else {
            Vec::new()
        };
        let consistency = consistency_at(model, &mut obj, &fit.theta, &gated)?;
        (disturbances, consistency)
    };
    let unexplained = explained(&fit.theta, &gated.noise, &consistency);
    Ok(Candidate {
        label,
        fit,
        setup: gated,
        disturbances,
        consistency,
        unexplained,
    })
}

/// The σ in `start` that have no guess from the readings — the pseudo attitude's and the
/// disturbed outputs' — by moments of the innovations of the first stage (`obj` at its fit
/// `theta`), `E[ν²] = (H P Hᵀ)_rr + σ²`.
fn noise_by_moments<M: Model + ?Sized>(
    obj: &mut MlObjective<'_, M>,
    theta: &[f64],
    start: &mut [f64],
    setup: &Setup,
) -> Result<(), EstimateError> {
    for (a, p) in setup.noise.parameters.iter().enumerate() {
        let (outputs, classes) = match &p.target {
            NoiseTarget::Pseudo { outputs } => (outputs.clone(), None),
            NoiseTarget::OutputInClasses { output, classes } => {
                (vec![*output], Some(classes.as_slice()))
            }
            _ => continue,
        };
        if let Some(var) = obj.measurement_variance_by_moments(theta, &outputs, classes)? {
            let i = setup.noise.first + a;
            let (lo, hi) = (setup.bounds.lower[i], setup.bounds.upper[i]);
            start[i] = if var > 0.0 {
                (0.5 * var.ln()).clamp(lo, hi)
            } else {
                lo
            };
        }
    }
    Ok(())
}

/// Rounds of the rule of [`robust`] on `base` from `fit` with the readings `flags` excludes:
/// flag, exclude, refine, until the flags no longer change or a refit decreases the cost by
/// less than the optimiser's decrease tolerance (with noise parameters 0.01: a move of θ by
/// about 0.1 σ).
///
/// `fitted` is the objective `fit` was made with (on `base` without the readings of `flags`),
/// whose smoother already ran at the fit's θ: the first round reads its innovations instead
/// of running again. It is handed back if the flags did not change, for the same reason.
#[allow(clippy::type_complexity)]
fn gate<'a, M: Model + ?Sized>(
    model: &'a M,
    base: &'a Setup,
    mut fit: lm::Fit,
    mut flags: Vec<bool>,
    mut fitted: Option<MlObjective<'a, M>>,
    settings: &Settings,
) -> Result<(lm::Fit, Vec<bool>, Option<MlObjective<'a, M>>), EstimateError> {
    let sensors = sensor_outputs(model);
    let n = base.time.len();
    for _ in 0..robust::MAX_ROUNDS {
        let nis = match fitted.as_mut() {
            Some(obj) => obj.prediction_nis(&fit.theta, &base.measurements, sensors)?,
            None => {
                let gated = base.without_readings(&flags, sensors);
                MlObjective::new(model, &gated, settings.mode, settings.sensitivities)
                    .prediction_nis(&fit.theta, &base.measurements, sensors)?
            }
        };
        let new = robust::flag(&nis);
        let count = new.iter().filter(|f| **f).count();
        if new == flags || count as f64 > robust::MAX_FLAGGED * n as f64 {
            break;
        }
        flags = new;
        // Its storage is as large as the refit's: freed before that starts.
        fitted = None;
        let gated = base.without_readings(&flags, sensors);
        let (refined, _) = minimize(model, &gated, &fit.theta, settings)?;
        let decrease = refined
            .log
            .first()
            .map_or(0.0, |r| r.cost_before - refined.cost);
        fit = chain(fit, refined, base.theta0.len());
        // A refit that moved the cost by what the optimiser itself calls nothing has settled
        // the estimate; further rounds only extend the stretches over their flanks (the
        // filter runs uncorrected through an excluded stretch, so its flanks' innovations grow
        // by a few readings a round) and move it less still.
        if decrease < settings.lm.decrease_tolerance {
            break;
        }
    }
    Ok((fit, flags, fitted))
}

/// The measured outputs of `model` (a bit set): every output but the pseudo attitude's and the
/// definition's pseudo readings.
pub(super) fn sensor_outputs<M: Model + ?Sized>(model: &M) -> u64 {
    model
        .outputs()
        .iter()
        .enumerate()
        .filter(|(_, o)| !noise::PSEUDO.contains(&o.name) && !o.observed.is_pseudo())
        .fold(0u64, |m, (i, _)| m | 1 << i)
}

/// The consistency check at θ (see [`super::consistency`]): the measured outputs per noise
/// class, the pseudo attitude on its own, and the definition's pseudo readings on theirs.
fn consistency_at<M: Model + ?Sized>(
    model: &M,
    obj: &mut MlObjective<M>,
    theta: &[f64],
    setup: &Setup,
) -> Result<Consistency, EstimateError> {
    let sensors = sensor_outputs(model);
    let declared_outputs: Vec<usize> = model
        .outputs()
        .iter()
        .enumerate()
        .filter(|(_, o)| o.observed.is_pseudo())
        .map(|(i, _)| i)
        .collect();
    let declared = declared_outputs.iter().fold(0u64, |m, i| m | 1 << i);
    let all = if model.ny() >= 64 {
        u64::MAX
    } else {
        (1u64 << model.ny()) - 1
    };
    let pseudo = all & !sensors & !declared;
    let class_of = &setup.noise.class_of;
    let index: Vec<usize> = class_of.iter().map(|c| c.index()).collect();
    let per_class = obj.normalised_innovations(theta, sensors, &index, NoiseClass::ALL.len())?;
    let mut samples = [0usize; NoiseClass::ALL.len()];
    for (k, c) in class_of.iter().enumerate() {
        if setup.measurements.mask(k) & sensors != 0 {
            samples[c.index()] += 1;
        }
    }
    let samples_of = |outputs: u64| {
        (0..class_of.len())
            .filter(|&k| setup.measurements.mask(k) & outputs != 0)
            .count()
    };
    let zeros = vec![0; class_of.len()];
    let pseudo_sum = obj.normalised_innovations(theta, pseudo, &zeros, 1)?[0];
    let declared_check = if declared == 0 {
        None
    } else {
        let (nis, dof) = obj.normalised_innovations(theta, declared, &zeros, 1)?[0];
        let readings = samples_of(declared);
        let names = declared_outputs.iter().map(|&i| model.outputs()[i].name);
        (dof > 0).then(|| {
            (
                ClassConsistency::new(NoiseClass::Track, readings, nis, dof),
                names.collect(),
            )
        })
    };
    Ok(Consistency {
        classes: NoiseClass::ALL
            .into_iter()
            .zip(per_class)
            .filter(|(_, (_, dof))| *dof > 0)
            .map(|(c, (nis, dof))| ClassConsistency::new(c, samples[c.index()], nis, dof))
            .collect(),
        pseudo: (pseudo_sum.1 > 0).then(|| {
            ClassConsistency::new(
                NoiseClass::Track,
                samples_of(pseudo),
                pseudo_sum.0,
                pseudo_sum.1,
            )
        }),
        declared: declared_check,
    })
}

/// The estimate of the kept candidate: Cramér-Rao bounds, the trajectory with its achievable
/// σ, the warnings. `setup` is the estimation's (all readings), `starts` what was tried.
pub(super) fn finish<M: Model + ?Sized>(
    model: &M,
    setup: &Setup,
    kept: Candidate,
    starts: Vec<Start>,
    start_notes: Vec<String>,
    settings: &Settings,
) -> Result<MlEstimate, EstimateError> {
    let (
        Candidate {
            fit,
            setup: gated,
            disturbances,
            consistency,
            unexplained,
            ..
        },
        LastPass {
            pass,
            error_correlation,
        },
    ) = final_pass(model, kept, settings)?;
    let (cr, trajectory) = (pass.cramer_rao, pass.trajectory);
    let n = fit.theta.len();
    let at_bound = gated.bounds.at_bound(&fit.theta);
    let (sigma, relative_sigma, correlated) = match &cr {
        Ok(c) => {
            let mut corr = vec![false; n];
            for p in &c.correlated_pairs {
                corr[p.i] = true;
                corr[p.j] = true;
            }
            (c.sigma.clone(), c.relative_sigma.clone(), corr)
        }
        Err(_) => (vec![None; n], vec![None; n], vec![false; n]),
    };
    let mut warnings = setup.warnings.clone();
    warnings.extend(start_notes);
    if !disturbances.is_empty() {
        warnings.push(disturbance_note(&disturbances));
    }
    warnings.extend(consistency.warnings());
    if let Some(why) = &unexplained {
        warnings.push(format!(
            "{why}: the estimate has not explained the data, most likely a local minimum from a \
             poor initial guess, or the recording does not fit the model (magnetic disturbance, \
             wrong hill or phases); it is not reported as converged"
        ));
    }
    if let Err(e) = &cr {
        warnings.push(format!("no Cramér-Rao bounds: {e}"));
    }
    warnings.extend(bound_note(setup, &fit.theta, &at_bound));
    if !fit.converged {
        warnings.push(format!("not converged: {}", fit.status));
    }
    let relative_sigma = relative_sigma
        .iter()
        .enumerate()
        .map(|(i, r)| {
            // A noise parameter's σ_η already is the relative σ of its σ.
            if setup.noise.range().contains(&i) {
                sigma[i]
            } else {
                *r
            }
        })
        .collect();
    Ok(MlEstimate {
        mode: settings.mode,
        names: setup.names.clone(),
        units: setup.units.clone(),
        theta0: setup.theta0.clone(),
        bounds: setup.bounds.clone(),
        sigma,
        relative_sigma,
        at_bound,
        correlated,
        cramer_rao: cr,
        converged: fit.converged && unexplained.is_none(),
        status: fit.status,
        consistency,
        unexplained,
        iterations: fit.iterations,
        evaluations: fit.evaluations,
        cost: fit.cost,
        log: fit.log,
        theta: fit.theta,
        time: setup.time.clone(),
        states: trajectory.states,
        state_std: trajectory.state_std,
        achievable_std: trajectory.achievable_std,
        achievable_cov: trajectory.achievable_cov,
        outputs: trajectory.outputs,
        output_std: trajectory.output_std,
        nx: setup.nx,
        ny: model.ny(),
        noise_layout: setup.noise.clone(),
        recorded: setup.recorded.clone(),
        bridged: setup.bridged.clone(),
        disturbances,
        error_correlation,
        starts,
        warnings,
    })
}

/// The final sensitivity pass of the kept candidate, with its correlation correction if asked
/// for: the Cramér-Rao bounds and the trajectory.
struct LastPass {
    pass: FinalPass,
    error_correlation: Option<ErrorCorrelation>,
}

/// Runs [`LastPass`] at the candidate's θ. A [`lm::Fit::provisional`] end is confirmed there
/// by the pass's own gradient and information ([`lm::confirms_end`]); one that is not is
/// fitted on to an end that is not provisional, judged again, and the pass made there.
fn final_pass<M: Model + ?Sized>(
    model: &M,
    mut kept: Candidate,
    settings: &Settings,
) -> Result<(Candidate, LastPass), EstimateError> {
    loop {
        let gated = &kept.setup;
        let fit = &kept.fit;
        let mut obj = MlObjective::new(model, gated, settings.mode, settings.sensitivities);
        // With the correction, the states are spread with its covariance and its share added.
        let (error_correlation, spread_cov, share) =
            if settings.correlated_errors && !gated.noise.parameters.is_empty() {
                let (correlation, cov, share) =
                    correlation::corrected(&mut obj, gated, &fit.theta, &settings.cramer_rao)?;
                (Some(correlation), Some(cov), share)
            } else {
                (None, None, Vec::new())
            };
        let pass = match fit.cramer_rao(&gated.bounds, &settings.cramer_rao) {
            Some(cramer_rao) => {
                let cov = spread_cov.unwrap_or_else(|| {
                    covariance_or_zero(cramer_rao.as_ref().ok(), fit.theta.len())
                });
                FinalPass {
                    trajectory: obj.trajectory_adding(&fit.theta, &cov, share)?,
                    cramer_rao,
                    derivatives: None,
                }
            }
            None => obj.bounds_and_trajectory(
                &fit.theta,
                &gated.bounds,
                &settings.cramer_rao,
                spread_cov,
                share,
            )?,
        };
        drop(obj);
        // A fit with derivatives at its end is not provisional.
        let confirmed = !fit.provisional
            || pass
                .derivatives
                .as_ref()
                .is_some_and(|(gradient, information)| {
                    let log_std: Vec<usize> = gated.noise.range().collect();
                    lm::confirms_end(
                        &fit.theta,
                        gradient,
                        information,
                        &gated.bounds,
                        &log_std,
                        &settings.lm,
                    )
                });
        if confirmed {
            return Ok((
                kept,
                LastPass {
                    pass,
                    error_correlation,
                },
            ));
        }
        let mut rest = settings.clone();
        rest.lm.provisional_end = false;
        rest.lm.max_iterations = rest.lm.max_iterations.saturating_sub(fit.iterations);
        rest.lm.max_evaluations = rest.lm.max_evaluations.saturating_sub(fit.evaluations);
        let (more, mut fitted) = minimize(model, gated, &fit.theta, &rest)?;
        let consistency = consistency_at(model, &mut fitted, &more.theta, gated)?;
        let unexplained = explained(&more.theta, &gated.noise, &consistency);
        drop(fitted);
        let width = gated.theta0.len();
        kept.fit = chain(kept.fit, more, width);
        kept.consistency = consistency;
        kept.unexplained = unexplained;
    }
}

/// One sentence on the excluded disturbances.
/// A sentence on the model parameters that ended on a bound the user left open (not the noise,
/// whose σ at a bound the reports show): the recording does not determine them within their
/// range, or they take up what the model does not describe. On BROAD's fast-translation trial
/// 15, which the board turns through few orientations, a magnetometer scale factor of
/// `imu_9d` ran to −50 % and the estimate was `ok` without a word.
fn bound_note(setup: &Setup, theta: &[f64], at_bound: &[bool]) -> Option<String> {
    let b = &setup.bounds;
    let ended: Vec<String> = (setup.nx..setup.noise.first)
        .filter(|&i| at_bound[i] && b.lower[i] < b.upper[i])
        .map(|i| {
            let side = if theta[i] <= b.lower[i] {
                "lower"
            } else {
                "upper"
            };
            format!("{} ended at its {side} bound, {}", setup.names[i], theta[i])
        })
        .collect();
    (!ended.is_empty()).then(|| {
        format!(
            "{}: a parameter on its bound is either not determined by the recording within its \
             range or takes up what the model does not describe, and has no σ",
            ended.join("; ")
        )
    })
}

fn disturbance_note(d: &[Disturbance]) -> String {
    let samples: usize = d.iter().map(|s| s.samples).sum();
    let listed: Vec<String> = d
        .iter()
        .take(5)
        .map(|s| format!("{:.2}-{:.2} s", s.start, s.end))
        .collect();
    let more = if d.len() > 5 {
        format!(" and {} more", d.len() - 5)
    } else {
        String::new()
    };
    format!(
        "{samples} sensor readings in {} stretch{} ({}{more}) lie far outside their predicted \
         distribution, as a magnetic disturbance does: they are left out of the estimate",
        d.len(),
        if d.len() == 1 { "" } else { "es" },
        listed.join(", ")
    )
}
