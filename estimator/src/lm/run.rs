//! The iteration of [`super::minimize`]: a run's state between step attempts, and each
//! attempt's parts — the proposal, the test of the trial, and the move or the end.

use faer::Mat;

use super::secant::CurvatureTracker;
use super::{
    Bounds, ConvergenceReason, Counted, Evaluation, Fit, IterationRecord, LmError,
    NEGLIGIBLE_REMAINDER, Objective, Point, Rejection, Settings, Status, model, propose,
    remaining_decrease, scaled_norm, scaling,
};

/// A run between step attempts.
pub(super) struct Run<'s> {
    point: Point,
    settings: &'s Settings,
    bounds: &'s Bounds,
    log_std: Vec<usize>,
    damping: f64,
    nu: f64,
    iterations: usize,
    log: Vec<IterationRecord>,
    last_trial_non_finite: bool,
    /// The final point when its derivatives are skipped: θ and its cost.
    bare: Option<(Vec<f64>, f64)>,
    /// The Marquardt scaling at `point`.
    d: Vec<f64>,
    tracker: CurvatureTracker,
    /// The current point has just been reached and not yet tested by its remaining decrease.
    fresh_point: bool,
    provisional: bool,
}

/// The step the damped model proposes, worth trying.
struct Proposal {
    delta: Vec<f64>,
    trial: Vec<f64>,
    step_norm: f64,
    predicted: f64,
    tiny: bool,
}

enum Proposed {
    Step(Proposal),
    /// A step below the step tolerance: the run has converged.
    Negligible,
    /// No step to try (the QP failed, or the step predicts no decrease), with the reason.
    Failed(String),
}

impl<'s> Run<'s> {
    /// A run from `point`; `log_std` as [`Objective::log_std_entries`].
    pub(super) fn new(
        point: Point,
        settings: &'s Settings,
        bounds: &'s Bounds,
        log_std: Vec<usize>,
    ) -> Self {
        let d = scaling(&point.information, settings.diagonal_floor);
        Self {
            point,
            settings,
            bounds,
            log_std,
            damping: settings.initial_damping,
            nu: 2.0,
            iterations: 0,
            log: Vec::new(),
            last_trial_non_finite: false,
            bare: None,
            d,
            tracker: CurvatureTracker::default(),
            fresh_point: false,
            provisional: false,
        }
    }

    /// Attempts steps until the run ends.
    pub(super) fn iterate<O: Objective + ?Sized>(
        mut self,
        obj: &mut Counted<'_, O>,
    ) -> Result<Fit, LmError<O::Error>> {
        let status = loop {
            if let Some(status) = self.attempt(obj)? {
                break status;
            }
        };
        let mut fit = Fit::at(
            self.point,
            self.bare,
            status,
            self.iterations,
            obj,
            self.damping,
            self.log,
        );
        fit.provisional = self.provisional;
        Ok(fit)
    }

    /// One step attempt: `Some` when the run ends.
    fn attempt<O: Objective + ?Sized>(
        &mut self,
        obj: &mut Counted<'_, O>,
    ) -> Result<Option<Status>, LmError<O::Error>> {
        let s = self.settings;
        if self.iterations >= s.max_iterations {
            return Ok(Some(Status::MaxIterations));
        }
        if self.damping > s.max_damping {
            return Ok(Some(Status::Stalled));
        }
        // The model's curvature: the information, corrected along the last steps.
        let curvature = self.tracker.curvature(&self.point);
        if self.reached_optimum(&curvature) {
            return Ok(Some(Status::Converged {
                reason: ConvergenceReason::CostChange,
            }));
        }
        let mut proposal = match self.propose(&curvature) {
            Proposed::Step(proposal) => proposal,
            Proposed::Negligible => {
                return Ok(Some(Status::Converged {
                    reason: ConvergenceReason::StepSize,
                }));
            }
            Proposed::Failed(reason) => {
                self.log.push(IterationRecord::qp_failed(
                    self.iterations,
                    self.point.cost,
                    self.damping,
                    reason,
                ));
                self.raise_damping();
                return Ok(None);
            }
        };
        if obj.evaluations + 2 > s.max_evaluations {
            return Ok(Some(Status::MaxEvaluations));
        }

        let eval = obj.cost(&proposal.trial, s.trial_derivatives)?;
        let actual = self.point.cost - eval.cost;
        let gain = if eval.cost.is_finite() {
            actual / proposal.predicted
        } else {
            f64::NEG_INFINITY
        };
        let accepted = gain > s.min_gain_ratio && actual > 0.0;
        let mut record = self.record(&mut proposal, &eval, gain, accepted);
        if !accepted {
            self.last_trial_non_finite = !eval.cost.is_finite();
            record.rejection = Some(if self.last_trial_non_finite {
                Rejection::NonFiniteCost
            } else {
                Rejection::InsufficientDecrease
            });
            self.log.push(record);
            self.raise_damping();
            return Ok(None);
        }
        self.log.push(record);
        self.accept(obj, proposal, eval, (actual, gain), &curvature)
    }

    /// At a point just reached, whether the undamped model predicts a negligible decrease from
    /// there: then the run has converged without trying its step.
    fn reached_optimum(&mut self, curvature: &Mat<f64>) -> bool {
        let s = self.settings;
        std::mem::take(&mut self.fresh_point)
            && s.decrease_tolerance > 0.0
            && !self.point.relaxed
            && remaining_decrease(&self.point, curvature, self.bounds, &self.log_std)
                <= NEGLIGIBLE_REMAINDER * s.decrease_tolerance
    }

    /// The step of the model damped by the current λ.
    fn propose(&self, curvature: &Mat<f64>) -> Proposed {
        let s = self.settings;
        let mut damped = curvature.clone();
        for (i, di) in self.d.iter().enumerate() {
            damped[(i, i)] += self.damping * di;
        }
        let (delta, trial) = match propose(&self.point, &damped, self.bounds, &self.log_std) {
            Ok(step) => step,
            Err(failure) => return Proposed::Failed(failure.to_string()),
        };
        let step_norm = scaled_norm(&self.d, &delta);
        let predicted = -model(curvature, &self.point.gradient, &delta);
        let tiny = step_norm
            <= s.step_tolerance * (scaled_norm(&self.d, &self.point.theta) + s.step_tolerance);
        if tiny && !self.last_trial_non_finite {
            return Proposed::Negligible;
        }
        // Only an inaccurate QP solution predicts no decrease for a non-negligible step.
        if predicted.is_nan() || predicted <= 0.0 {
            return Proposed::Failed("no predicted decrease".to_owned());
        }
        Proposed::Step(Proposal {
            delta,
            trial,
            step_norm,
            predicted,
            tiny,
        })
    }

    /// The log's record of the trial of `proposal` (its step moves into the record).
    fn record(
        &self,
        proposal: &mut Proposal,
        eval: &Evaluation,
        gain: f64,
        accepted: bool,
    ) -> IterationRecord {
        let (trial, b) = (&proposal.trial, self.bounds);
        IterationRecord {
            iteration: self.iterations,
            cost_before: self.point.cost,
            cost: eval.cost,
            damping: self.damping,
            step: std::mem::take(&mut proposal.delta),
            step_norm: proposal.step_norm,
            predicted_decrease: proposal.predicted,
            gain_ratio: if eval.cost.is_finite() {
                gain
            } else {
                f64::NAN
            },
            accepted,
            rejection: None,
            active_bounds: (0..trial.len())
                .filter(|&i| trial[i] <= b.lower[i] || trial[i] >= b.upper[i])
                .collect(),
        }
    }

    /// After a rejected step: Nielsen's increase of λ.
    fn raise_damping(&mut self) {
        self.damping *= self.nu;
        self.nu *= 2.0;
    }

    /// After the accepted step to `proposal.trial` (its `eval`, actual decrease and gain
    /// ratio): the end of the run there, or the move to it.
    fn accept<O: Objective + ?Sized>(
        &mut self,
        obj: &mut Counted<'_, O>,
        proposal: Proposal,
        eval: Evaluation,
        (actual, gain): (f64, f64),
        curvature: &Mat<f64>,
    ) -> Result<Option<Status>, LmError<O::Error>> {
        let s = self.settings;
        let tolerance = (s.cost_tolerance * self.point.cost.abs()).max(s.decrease_tolerance);
        self.last_trial_non_finite = false;
        self.iterations += 1;
        self.damping *= (1.0 - (2.0 * gain - 1.0).powi(3)).max(1.0 / 3.0);
        self.nu = 2.0;
        let predicted = proposal.predicted;
        let converged = if actual <= tolerance && predicted <= tolerance {
            Some(ConvergenceReason::CostChange)
        } else if proposal.tiny {
            Some(ConvergenceReason::StepSize)
        } else {
            None
        };
        if let (Some(reason), false) = (converged, s.final_derivatives) {
            self.bare = Some((proposal.trial, eval.cost));
            return Ok(Some(Status::Converged { reason }));
        }
        if self.ends_provisionally(curvature, actual, predicted) {
            self.bare = Some((proposal.trial, eval.cost));
            self.provisional = true;
            return Ok(Some(Status::Converged {
                reason: ConvergenceReason::CostChange,
            }));
        }
        match obj.point(proposal.trial, Some(eval))? {
            Ok(next) => {
                self.tracker.accepted(gain, &self.point, &next);
                self.point = next;
                self.fresh_point = true;
            }
            Err(()) => return Ok(Some(Status::NonFiniteDerivatives)),
        }
        self.d = scaling(&self.point.information, s.diagonal_floor);
        Ok(converged.map(|reason| Status::Converged { reason }))
    }

    /// [`Settings::provisional_end`] after an accepted step: what the model of the point it
    /// left leaves beyond the step, plus the model's error on it, is negligible.
    fn ends_provisionally(&self, curvature: &Mat<f64>, actual: f64, predicted: f64) -> bool {
        let s = self.settings;
        if !s.provisional_end
            || s.final_derivatives
            || s.decrease_tolerance <= 0.0
            || self.point.relaxed
        {
            return false;
        }
        let short = (remaining_decrease(&self.point, curvature, self.bounds, &self.log_std)
            - predicted)
            .max(0.0);
        let model_error = (actual - predicted).powi(2) / predicted;
        short + model_error <= NEGLIGIBLE_REMAINDER * s.decrease_tolerance
    }
}
