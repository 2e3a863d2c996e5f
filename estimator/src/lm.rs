//! Bound-constrained Levenberg-Marquardt and Cramér-Rao bounds.
//!
//! The minimiser is written for maximum-likelihood costs of the filter-error method (paper §3.3,
//! Eqs. 10–13): `cost` is the negative log-likelihood, `gradient` its derivative and `information`
//! the Gauss-Newton (Fisher) approximation of its Hessian. Each evaluation may run a Kalman
//! smoother, so the loop is frugal: trial points are evaluated for the cost only, derivatives are
//! requested once per accepted step, and a negligible proposed step ends the run *before* it is
//! evaluated.
//!
//! # Step
//! At θ with gradient `g`, information `H` and damping λ, the step solves the box-constrained
//! quadratic program
//!
//! ```text
//! min_δ ½ δᵀ(H + λD)δ + gᵀδ   s.t.   lb − θ ≤ δ ≤ ub − θ
//! ```
//!
//! with Marquardt scaling `D = diag(max(H_ii, floor · max_j H_jj))` (the identity if `H` has no
//! positive diagonal), which makes λ dimensionless and the iteration invariant to parameter units.
//! If the unconstrained minimiser `−(H + λD)⁻¹g` (Cholesky, faer) is feasible it is the answer;
//! otherwise the QP is solved by clarabel and then *polished*: the active set identified by the
//! interior-point solution is fixed exactly at its bounds and the free block is re-solved by
//! Cholesky, so steps are exact and bound-constrained parameters land exactly on their bound.
//! The log standard deviations among θ ([`Objective::log_std_entries`]) then move in their
//! variance ([`variance_step`]), where the Fisher step of a white noise is exact.
//!
//! # Damping
//! The gain ratio ρ = (actual decrease) / (decrease predicted by the undamped model
//! `gᵀδ + ½δᵀHδ`) drives Nielsen's update: accept if ρ > `min_gain_ratio`, then
//! `λ ← λ·max(1/3, 1 − (2ρ − 1)³)`, `ν ← 2`; otherwise `λ ← λ·ν`, `ν ← 2ν`. A non-finite trial
//! cost or a failed QP counts as a rejection.
//!
//! # Curvature
//! `H` is the objective's information, corrected after each accepted step along that step to
//! the curvature its gradients measured ([`Secant`]); the information itself is what the
//! [`Fit`] returns for the Cramér-Rao bounds.
//!
//! # Relaxation
//! At the start of every accepted iteration (and once at θ₀) [`Objective::relax`] may re-estimate
//! nuisance quantities such as the residual covariances `R_i` (Eq. 11); they stay fixed for that
//! iteration's trial steps, so the acceptance test always compares costs of one function.

mod cramer_rao;
mod qp;
mod run;
mod secant;
#[cfg(test)]
mod tests;

pub use cramer_rao::{CorrelatedPair, CramerRao, CramerRaoError, CramerRaoSettings, cramer_rao};

use faer::Mat;
use run::Run;

/// A cost to be minimised: a negative log-likelihood (up to a constant) for the Cramér-Rao bounds
/// to be meaningful.
pub trait Objective {
    /// Failure that aborts the optimisation. A θ that is merely bad (diverging smoother, outside
    /// the model's domain) should instead yield a non-finite cost, which rejects the step.
    type Error;

    /// Re-estimates the quantities held fixed during one iteration (e.g. `R_i`, Eq. 11) at θ.
    /// Returns whether the cost function changed, i.e. whether θ must be re-evaluated before its
    /// cost can be compared with trial costs.
    fn relax(&mut self, theta: &[f64]) -> Result<bool, Self::Error> {
        let _ = theta;
        Ok(false)
    }

    /// Cost at θ, and if `derivatives` is set also its gradient and information matrix.
    fn evaluate(&mut self, theta: &[f64], derivatives: bool) -> Result<Evaluation, Self::Error>;

    /// The entries of θ that are the logarithm `η = ln σ` of a noise's standard deviation, whose
    /// steps are taken in the variance (see [`variance_step`]). None by default.
    fn log_std_entries(&self) -> Vec<usize> {
        Vec::new()
    }
}

/// Smallest variance ratio `σ²_new / σ²` of one step in a log standard deviation.
const MIN_VARIANCE_RATIO: f64 = 1e-2;

/// The move of a log standard deviation `η` for the model's step `δ`: the step taken in the
/// variance `v = e^{2η}`, whose first-order change `2v δ` it is, so `Δη = ½ ln(1 + 2δ)`.
///
/// The Fisher information of `η` is the expected curvature, which is too large by the ratio
/// `σ²/σ̂²` while σ is above its optimum and too small below: for white residuals of variance
/// `r σ²` the Gauss-Newton step is `(r − 1)/2`, so from 2× above the optimum it goes half the
/// way (`−0.375` instead of `−0.69`) and from below it overshoots. In the variance the same step
/// is exact, `½ ln r`, because a variance enters the innovations' covariance linearly. The two
/// agree to first order, so the decrease the model predicts is unchanged. A step that would make
/// the variance non-positive is capped at a variance 100× smaller.
fn variance_step(delta: f64) -> f64 {
    0.5 * (1.0 + 2.0 * delta).max(MIN_VARIANCE_RATIO).ln()
}

/// One evaluation of an [`Objective`].
#[derive(Clone, Debug, PartialEq)]
pub struct Evaluation {
    /// Negative log-likelihood; non-finite marks θ as unusable.
    pub cost: f64,
    /// `∂cost/∂θ` (note: the paper's Eq. 12 is its negative).
    pub gradient: Option<Vec<f64>>,
    /// Gauss-Newton information `Σ (∂ŷ/∂θ)ᵀ R⁻¹ (∂ŷ/∂θ)` (Eq. 13): n×n, symmetric PSD, row-major.
    pub information: Option<Vec<f64>>,
}

impl Evaluation {
    /// An evaluation without derivatives.
    pub fn cost_only(cost: f64) -> Self {
        Self {
            cost,
            gradient: None,
            information: None,
        }
    }

    /// An evaluation with gradient and information.
    pub fn with_derivatives(cost: f64, gradient: Vec<f64>, information: Vec<f64>) -> Self {
        Self {
            cost,
            gradient: Some(gradient),
            information: Some(information),
        }
    }
}

/// Box constraints `lower ≤ θ ≤ upper`; use ±∞ for unbounded and `lower == upper` to fix a
/// parameter.
#[derive(Clone, Debug, PartialEq)]
pub struct Bounds {
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
}

impl Bounds {
    /// No constraints on `n` parameters.
    pub fn unbounded(n: usize) -> Self {
        Self {
            lower: vec![f64::NEG_INFINITY; n],
            upper: vec![f64::INFINITY; n],
        }
    }

    /// Which parameters sit on a bound. The optimiser places parameters exactly on their bounds,
    /// so this is an exact comparison.
    pub fn at_bound(&self, theta: &[f64]) -> Vec<bool> {
        theta
            .iter()
            .zip(self.lower.iter().zip(&self.upper))
            .map(|(&t, (&lo, &hi))| t <= lo || t >= hi)
            .collect()
    }
}

/// Optimiser settings. Tolerances are relative; see field docs for the exact tests.
#[derive(Clone, Debug, PartialEq)]
pub struct Settings {
    /// Maximum number of accepted steps. Default 100.
    pub max_iterations: usize,
    /// Budget of objective evaluations (all kinds). A trial is only started if it and the
    /// derivative evaluation that follows an acceptance fit in the budget; the initial evaluation
    /// is always made. Default 500.
    pub max_evaluations: usize,
    /// Converged when after an accepted step both the actual and the predicted decrease are at
    /// most `cost_tolerance · |cost|`. Default 1e-10.
    pub cost_tolerance: f64,
    /// Converged also when after an accepted step both the actual and the predicted decrease
    /// are at most this, absolutely: for a negative log-likelihood a decrease of ½ moves a
    /// parameter by about one σ, so a decrease far below it is statistically nothing, whatever
    /// the size of the cost. And converged at a point just reached when the undamped model
    /// predicts at most a tenth of this from there: its step is not tried. Default 0 (off).
    pub decrease_tolerance: f64,
    /// Converged when a proposed (or accepted) step satisfies
    /// `‖D^½δ‖ ≤ step_tolerance · (‖D^½θ‖ + step_tolerance)`; the D-scaled norm makes the test
    /// unit-invariant. Default 1e-8.
    pub step_tolerance: f64,
    /// λ at the start, relative to the Marquardt scaling D. Default 1e-3.
    pub initial_damping: f64,
    /// Stop as stalled once λ exceeds this without an acceptable step. Default 1e16.
    pub max_damping: f64,
    /// Accept a step if its gain ratio exceeds this (in [0, 1)); > 0 guarantees a strict cost
    /// decrease. Default 1e-4.
    pub min_gain_ratio: f64,
    /// Floor of D's entries relative to the largest diagonal entry of H. Default 1e-9.
    pub diagonal_floor: f64,
    /// Request derivatives already at trial points. Saves one evaluation per accepted step when
    /// derivatives are cheap and [`Objective::relax`] reports no change; wasteful otherwise.
    /// Default false.
    pub trial_derivatives: bool,
    /// Compute the derivatives at the final point when the run converges on an accepted step
    /// ([`Fit::gradient`], [`Fit::information`]). A caller that needs them from a pass of its
    /// own (the estimator's last pass also gives the smoothed states' sensitivities) saves one
    /// derivative evaluation per run without. Only for objectives whose [`Objective::relax`]
    /// changes nothing, since the final point is then not relaxed either. Default true.
    pub final_derivatives: bool,
    /// Without [`Settings::final_derivatives`], also end at an accepted step after which the
    /// remainder that the last point's model leaves is at most a tenth of
    /// [`Settings::decrease_tolerance`]: what its undamped minimum lies beyond the step, plus the
    /// model's error `(actual − predicted)² / predicted`, which for a quadratic model wrong by
    /// a factor `1 + ε` in its curvature, or by a cubic term, is the order of the next
    /// remainder. That saves the derivatives at the new point, which would only confirm the
    /// end; [`Fit::provisional`] says the caller must confirm it instead, from derivatives it
    /// computes at the final point anyway, with [`confirms_end`]. Default false.
    pub provisional_end: bool,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            max_iterations: 100,
            max_evaluations: 500,
            cost_tolerance: 1e-10,
            decrease_tolerance: 0.0,
            step_tolerance: 1e-8,
            initial_damping: 1e-3,
            max_damping: 1e16,
            min_gain_ratio: 1e-4,
            diagonal_floor: 1e-9,
            trial_derivatives: false,
            final_derivatives: true,
            provisional_end: false,
        }
    }
}

/// Why a run counts as converged.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ConvergenceReason {
    /// Actual and predicted cost decrease below `cost_tolerance` (relative) or
    /// `decrease_tolerance` (absolute).
    CostChange,
    /// Relative step below `step_tolerance`.
    StepSize,
}

/// How a run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    Converged {
        reason: ConvergenceReason,
    },
    MaxIterations,
    MaxEvaluations,
    /// λ exceeded `max_damping`: no step decreases the cost (or every trial cost is non-finite).
    Stalled,
    /// Cost (after relaxation) or derivatives at an accepted point were non-finite; the result
    /// is the previous point.
    NonFiniteDerivatives,
}

impl std::fmt::Display for Status {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Status::Converged {
                reason: ConvergenceReason::CostChange,
            } => "the cost no longer decreased",
            Status::Converged {
                reason: ConvergenceReason::StepSize,
            } => "the steps became negligible",
            Status::MaxIterations => "at the iteration limit",
            Status::MaxEvaluations => "at the limit of cost evaluations",
            Status::Stalled => "no step decreased the cost any more",
            Status::NonFiniteDerivatives => "the cost or its derivatives became non-finite",
        })
    }
}

/// Why a trial step was rejected.
#[derive(Clone, Debug, PartialEq)]
pub enum Rejection {
    /// Gain ratio not above `min_gain_ratio`.
    InsufficientDecrease,
    /// The objective returned a non-finite cost.
    NonFiniteCost,
    /// The step QP could not be solved (no evaluation was made).
    QpFailed { reason: String },
}

/// One step attempt.
#[derive(Clone, Debug, PartialEq)]
pub struct IterationRecord {
    /// Accepted steps before this attempt.
    pub iteration: usize,
    /// Cost at the current θ under the current relaxation.
    pub cost_before: f64,
    /// Trial cost (NaN if the QP failed and nothing was evaluated).
    pub cost: f64,
    /// λ used for this step.
    pub damping: f64,
    /// The model's step δ (empty if the QP failed); the trial θ differs from θ + δ in the
    /// log standard deviations ([`Objective::log_std_entries`]).
    pub step: Vec<f64>,
    /// `‖D^½δ‖`.
    pub step_norm: f64,
    /// Decrease predicted by the undamped quadratic model.
    pub predicted_decrease: f64,
    /// Actual / predicted decrease (NaN if not evaluated).
    pub gain_ratio: f64,
    pub accepted: bool,
    pub rejection: Option<Rejection>,
    /// Parameters on a bound at the trial point.
    pub active_bounds: Vec<usize>,
}

impl IterationRecord {
    /// An attempt whose QP could not be solved: nothing was evaluated.
    fn qp_failed(iteration: usize, cost_before: f64, damping: f64, reason: String) -> Self {
        Self {
            iteration,
            cost_before,
            cost: f64::NAN,
            damping,
            step: Vec::new(),
            step_norm: f64::NAN,
            predicted_decrease: f64::NAN,
            gain_ratio: f64::NAN,
            accepted: false,
            rejection: Some(Rejection::QpFailed { reason }),
            active_bounds: Vec::new(),
        }
    }
}

/// Result of [`minimize`]. Cost, gradient and information all refer to `theta` under the final
/// relaxation, ready for [`cramer_rao`].
#[derive(Clone, Debug, PartialEq)]
pub struct Fit {
    pub theta: Vec<f64>,
    pub cost: f64,
    /// `None` when [`Settings::final_derivatives`] skipped them.
    pub gradient: Option<Vec<f64>>,
    /// Row-major n×n information at `theta` (`None` as [`Fit::gradient`]).
    pub information: Option<Vec<f64>>,
    pub converged: bool,
    pub status: Status,
    /// Accepted steps.
    pub iterations: usize,
    /// All objective evaluations.
    pub evaluations: usize,
    /// Evaluations that requested derivatives (typically the expensive ones).
    pub derivative_evaluations: usize,
    /// Final λ.
    pub damping: f64,
    pub log: Vec<IterationRecord>,
    /// The run ended by [`Settings::provisional_end`]: `theta` is the optimum only if
    /// [`confirms_end`] confirms it there.
    pub provisional: bool,
}

impl Fit {
    /// Cramér-Rao bounds at the optimum, from the information of the run (`None` if it was
    /// not computed, see [`Settings::final_derivatives`]); parameters on a bound are excluded.
    pub fn cramer_rao(
        &self,
        bounds: &Bounds,
        settings: &CramerRaoSettings,
    ) -> Option<Result<CramerRao, CramerRaoError>> {
        let information = self.information.as_ref()?;
        Some(cramer_rao(
            &self.theta,
            information,
            &bounds.at_bound(&self.theta),
            settings,
        ))
    }

    /// The fit ending at `point`, or at `bare` (θ and its cost) when its derivatives were
    /// skipped.
    fn at<O: ?Sized>(
        point: Point,
        bare: Option<(Vec<f64>, f64)>,
        status: Status,
        iterations: usize,
        counted: &Counted<'_, O>,
        damping: f64,
        log: Vec<IterationRecord>,
    ) -> Self {
        let n = point.theta.len();
        let (theta, cost, gradient, information) = match bare {
            Some((theta, cost)) => (theta, cost, None, None),
            None => {
                let information = (0..n * n)
                    .map(|k| point.information[(k / n, k % n)])
                    .collect();
                (
                    point.theta,
                    point.cost,
                    Some(point.gradient),
                    Some(information),
                )
            }
        };
        Fit {
            information,
            theta,
            cost,
            gradient,
            converged: matches!(status, Status::Converged { .. }),
            status,
            iterations,
            evaluations: counted.evaluations,
            derivative_evaluations: counted.derivative_evaluations,
            damping,
            log,
            provisional: false,
        }
    }
}

/// Whether the undamped model at θ (its cost's `gradient` and row-major `information`)
/// predicts a decrease of at most [`Settings::decrease_tolerance`], which confirms a
/// [`Fit::provisional`] end: that is the decrease an accepted step may have for a run to end
/// on it, where a run ends at a point it reached only at a tenth of it. The model's error
/// estimate misses the remainder by up to 10⁶×, so the tenth would send half the provisional
/// ends back to the optimiser (140 of the 258 of the README's camp, whose remainders were all
/// below 0.0075). `log_std` as [`Objective::log_std_entries`].
pub fn confirms_end(
    theta: &[f64],
    gradient: &[f64],
    information: &[f64],
    bounds: &Bounds,
    log_std: &[usize],
    settings: &Settings,
) -> bool {
    let n = theta.len();
    let point = Point {
        theta: theta.to_vec(),
        cost: 0.0,
        gradient: gradient.to_vec(),
        information: Mat::from_fn(n, n, |i, j| information[i * n + j]),
        relaxed: false,
    };
    remaining_decrease(&point, &point.information, bounds, log_std) <= settings.decrease_tolerance
}

/// Errors that prevent an optimisation from starting or continuing.
#[derive(Debug, thiserror::Error)]
pub enum LmError<E> {
    #[error("{what} has length {found}, expected {expected}")]
    Dimension {
        what: &'static str,
        expected: usize,
        found: usize,
    },
    #[error("invalid settings: {0}")]
    InvalidSettings(&'static str),
    #[error("bounds of parameter {index} are NaN or lower > upper")]
    InvalidBounds { index: usize },
    #[error("initial parameter {index} is non-finite or outside its bounds")]
    InvalidStart { index: usize },
    #[error("cost or derivatives at the initial point are non-finite")]
    NonFiniteStart,
    #[error("derivatives were requested but not returned")]
    MissingDerivatives,
    #[error("information matrix is not symmetric at ({row}, {col})")]
    AsymmetricInformation { row: usize, col: usize },
    #[error("objective failed")]
    Objective(#[source] E),
}

/// Current point with everything the step needs.
struct Point {
    theta: Vec<f64>,
    cost: f64,
    gradient: Vec<f64>,
    information: Mat<f64>,
    /// [`Objective::relax`] changed the cost function at this point.
    relaxed: bool,
}

/// Counts evaluations and validates what the objective returns.
struct Counted<'a, O: ?Sized> {
    objective: &'a mut O,
    n: usize,
    evaluations: usize,
    derivative_evaluations: usize,
}

/// Derivatives from an evaluation, or `None` if they are not finite.
type Derivatives = Option<(Vec<f64>, Mat<f64>)>;

impl<O: Objective + ?Sized> Counted<'_, O> {
    fn relax(&mut self, theta: &[f64]) -> Result<bool, LmError<O::Error>> {
        self.objective.relax(theta).map_err(LmError::Objective)
    }

    fn cost(&mut self, theta: &[f64], derivatives: bool) -> Result<Evaluation, LmError<O::Error>> {
        self.evaluations += 1;
        if derivatives {
            self.derivative_evaluations += 1;
        }
        self.objective
            .evaluate(theta, derivatives)
            .map_err(LmError::Objective)
    }

    /// Validated derivatives of `eval`.
    fn derivatives(&self, eval: Evaluation) -> Result<Derivatives, LmError<O::Error>> {
        let n = self.n;
        let (Some(g), Some(h)) = (eval.gradient, eval.information) else {
            return Err(LmError::MissingDerivatives);
        };
        check_len("gradient", n, g.len())?;
        check_len("information", n * n, h.len())?;
        if !g.iter().chain(&h).all(|v| v.is_finite()) {
            return Ok(None);
        }
        for row in 0..n {
            for col in 0..row {
                let (a, b) = (h[row * n + col], h[col * n + row]);
                let scale = (h[row * n + row] * h[col * n + col]).abs().sqrt();
                if (a - b).abs() > 1e-8 * scale.max(a.abs()).max(b.abs()) {
                    return Err(LmError::AsymmetricInformation { row, col });
                }
            }
        }
        // Average away rounding asymmetry.
        let info = Mat::from_fn(n, n, |i, j| 0.5 * (h[i * n + j] + h[j * n + i]));
        Ok(Some((g, info)))
    }

    /// Relaxes at θ and evaluates cost and derivatives there, reusing `trial` (an evaluation at θ
    /// under the previous relaxation) when the relaxation did not change the cost function.
    /// The inner `Err` marks a non-finite cost or derivatives.
    fn point(
        &mut self,
        theta: Vec<f64>,
        trial: Option<Evaluation>,
    ) -> Result<Result<Point, ()>, LmError<O::Error>> {
        let changed = self.relax(&theta)?;
        let eval = match trial {
            Some(e) if !changed && e.gradient.is_some() && e.information.is_some() => e,
            _ => self.cost(&theta, true)?,
        };
        let cost = eval.cost;
        Ok(match self.derivatives(eval)? {
            Some((gradient, information)) if cost.is_finite() => Ok(Point {
                theta,
                cost,
                gradient,
                information,
                relaxed: changed,
            }),
            _ => Err(()),
        })
    }
}

fn check_len<E>(what: &'static str, expected: usize, found: usize) -> Result<(), LmError<E>> {
    if expected == found {
        Ok(())
    } else {
        Err(LmError::Dimension {
            what,
            expected,
            found,
        })
    }
}

fn validate<E>(theta0: &[f64], bounds: &Bounds, s: &Settings) -> Result<(), LmError<E>> {
    let n = theta0.len();
    check_len("lower bounds", n, bounds.lower.len())?;
    check_len("upper bounds", n, bounds.upper.len())?;
    if !(s.cost_tolerance >= 0.0 && s.step_tolerance >= 0.0 && s.decrease_tolerance >= 0.0) {
        return Err(LmError::InvalidSettings("tolerances must be non-negative"));
    }
    if !(s.initial_damping > 0.0 && s.initial_damping.is_finite() && s.max_damping > 0.0) {
        return Err(LmError::InvalidSettings(
            "damping must be positive and finite",
        ));
    }
    if !(0.0..1.0).contains(&s.min_gain_ratio) {
        return Err(LmError::InvalidSettings(
            "min_gain_ratio must lie in [0, 1)",
        ));
    }
    if !(s.diagonal_floor > 0.0 && s.diagonal_floor.is_finite()) {
        return Err(LmError::InvalidSettings(
            "diagonal_floor must be positive and finite",
        ));
    }
    for (index, (&lo, &hi)) in bounds.lower.iter().zip(&bounds.upper).enumerate() {
        if lo.is_nan() || hi.is_nan() || lo > hi || lo == f64::INFINITY || hi == f64::NEG_INFINITY {
            return Err(LmError::InvalidBounds { index });
        }
        let t = theta0[index];
        if !t.is_finite() || t < lo || t > hi {
            return Err(LmError::InvalidStart { index });
        }
    }
    Ok(())
}

/// Marquardt scaling: diag(H) floored at `floor · max diag(H)`, or ones if H has no positive
/// diagonal.
fn scaling(h: &Mat<f64>, floor: f64) -> Vec<f64> {
    let n = h.nrows();
    let max = (0..n).map(|i| h[(i, i)]).fold(0.0, f64::max);
    if max > 0.0 {
        (0..n).map(|i| h[(i, i)].max(floor * max)).collect()
    } else {
        vec![1.0; n]
    }
}

fn scaled_norm(d: &[f64], v: &[f64]) -> f64 {
    d.iter().zip(v).map(|(d, v)| d * v * v).sum::<f64>().sqrt()
}

/// `gᵀδ + ½ δᵀHδ`.
fn model(h: &Mat<f64>, g: &[f64], delta: &[f64]) -> f64 {
    qp::quadratic(h.as_ref(), g, delta)
}

/// The step of the damped model `damped` from `point` within `bounds`: the QP's `δ`, exactly
/// on the bounds it made active, and the point to evaluate, where the log standard deviations
/// off their bounds move in their variance.
fn propose(
    point: &Point,
    damped: &Mat<f64>,
    bounds: &Bounds,
    log_std: &[usize],
) -> Result<(Vec<f64>, Vec<f64>), qp::QpFailure> {
    let theta = &point.theta;
    let lo: Vec<f64> = bounds.lower.iter().zip(theta).map(|(b, t)| b - t).collect();
    let hi: Vec<f64> = bounds.upper.iter().zip(theta).map(|(b, t)| b - t).collect();
    let step = qp::solve_box_qp(damped.as_ref(), &point.gradient, &lo, &hi)?;
    let mut on_bounds: Vec<f64> = theta
        .iter()
        .enumerate()
        .map(|(i, t)| (t + step.delta[i]).clamp(bounds.lower[i], bounds.upper[i]))
        .collect();
    for &(i, upper) in &step.active {
        on_bounds[i] = if upper {
            bounds.upper[i]
        } else {
            bounds.lower[i]
        };
    }
    let delta: Vec<f64> = on_bounds.iter().zip(theta).map(|(a, b)| a - b).collect();
    let mut trial = on_bounds;
    for &i in log_std {
        if trial[i] > bounds.lower[i] && trial[i] < bounds.upper[i] {
            trial[i] = (theta[i] + variance_step(delta[i])).clamp(bounds.lower[i], bounds.upper[i]);
        }
    }
    Ok((delta, trial))
}

/// The fraction of [`Settings::decrease_tolerance`] below which the undamped model's remaining
/// decrease ends a run at a point it has reached, before its step is tried. Only for that
/// absolute tolerance (a likelihood's statistically negligible decrease), so that a run by the
/// relative one alone takes the same steps as before, and not at a relaxed point, whose next
/// relaxation may move the cost function.
const NEGLIGIBLE_REMAINDER: f64 = 0.1;

/// The decrease the undamped model predicts from `point` to its constrained minimum: a run
/// whose remainder is far below its tolerance has converged, and the cost evaluation of a
/// step that cannot matter is saved (`+∞` if the step cannot be computed).
fn remaining_decrease(
    point: &Point,
    curvature: &Mat<f64>,
    bounds: &Bounds,
    log_std: &[usize],
) -> f64 {
    match propose(point, curvature, bounds, log_std) {
        Ok((delta, _)) => {
            let predicted = -model(curvature, &point.gradient, &delta);
            if predicted.is_nan() {
                f64::INFINITY
            } else {
                predicted
            }
        }
        Err(_) => f64::INFINITY,
    }
}

/// Minimises `objective` from `theta0` within `bounds`.
///
/// Returns `Err` only for invalid input, unusable initial point or an objective `Err`; every
/// numerical difficulty during the run ends in a [`Status`].
pub fn minimize<O: Objective + ?Sized>(
    objective: &mut O,
    theta0: &[f64],
    bounds: &Bounds,
    settings: &Settings,
) -> Result<Fit, LmError<O::Error>> {
    validate(theta0, bounds, settings)?;
    let n = theta0.len();
    let mut obj = Counted {
        objective,
        n,
        evaluations: 0,
        derivative_evaluations: 0,
    };
    let Ok(point) = obj.point(theta0.to_vec(), None)? else {
        return Err(LmError::NonFiniteStart);
    };
    let log_std = obj.objective.log_std_entries();
    Run::new(point, settings, bounds, log_std).iterate(&mut obj)
}
