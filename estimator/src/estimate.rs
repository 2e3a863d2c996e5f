//! Maximum-likelihood estimation of initial states and sensor errors (paper §3.2–3.4, issue #3).
//!
//! Generic over [`Model`]: names, not indices, tie a [`Recording`] to a model. Every model input
//! must be a channel of the recording (by the input's name); every recording channel named like a
//! model output is a measurement of that output (`NaN` = missing sample); and the pseudo attitude
//! measurements of §3.2 go to the outputs named `roll`, `pitch` and `yaw` (whichever exist).
//!
//! # Parameters θ
//! θ = the initial states (`initial_<state>`), then the model parameters, in declaration order.
//! Bounds: initial states in `"rad"` lie in `[-π, π]`, other initial states are unbounded, model
//! parameters take the bounds of the definition; all overridable by name
//! ([`Settings::bounds`], `lower == upper` fixes a parameter).
//!
//! Initial guess ([`Settings::initial`] overrides it by name): the definition's initial values;
//! the bias of every input (the parameter `b` with `∂f/∂b = −∂f/∂u`, found from the model's
//! Jacobians, so no naming convention is assumed) is the mean of that input over the static
//! windows (§3.4; without a static window it stays at the definition's value and a warning is
//! returned); the states named `roll`, `pitch`, `yaw` start at the pseudo attitude `(0, −γ, 0)`
//! if the recording starts on the straight in-run ramp, else at 0. (Models whose states are not
//! Euler angles, such as `quaternion_attitude`, need [`Settings::initial`] for their states.)
//!
//! # Measurements
//! See [`build_measurements`]: on the straight ramp `[inrun_start, transition_start)` pseudo roll
//! 0, pitch −γ and yaw 0; on the transition curve `[transition_start, table_start)` pseudo roll
//! and yaw 0; on the take-off table `[table_start, takeoff)` roll 0, pitch −α, yaw 0; the measured
//! outputs (magnetometer) at every sample. `inrun_start` is the first time at which the skis are
//! in the in-run track at the ramp's gradient — for the simulator, whose skis already rest in the
//! track at −γ during its first static window, that is the first sample
//! ([`Phases::from_simulated`] sets it to 0 in that case), so the pseudo attitude also covers the
//! resting period and the recording "starts on the in-run". [`Phases::from_times`] makes the
//! phases from the physical [`PhaseTimes`](crate::phases::PhaseTimes) (simulated or detected), with the rule of
//! [`TrackRest`] for `inrun_start`.
//!
//! # Costs
//! [`CostMode`]: `Pem` (the default, see its docs for the comparison), `Paper` (Eqs. 10–11 on the
//! RTS smoothed outputs) and `Fem` (Eqs. 10–11 on the forward filter's innovations). A "phase" of
//! Eq. 10 is the set of samples sharing one observation mask, so the in-run ramp and the take-off
//! table (both observing all six outputs) form one phase.
//!
//! # Sensitivities
//! [`Sensitivities`]: exact ones from the tangent-linear smoother (the default), or finite
//! differences re-running the smoother with perturbed θ, behind one internal interface
//! (`sensitivity::Engine`) that hands them to the costs sample by sample.

pub mod bridge;
mod calibration;
mod consistency;
mod correlation;
mod fit;
mod initial_states;
mod inputs;
mod measure;
mod noise;
mod objective;
mod restart;
pub mod robust;
mod sensitivity;
#[cfg(test)]
mod tests;

use std::f64::consts::PI;

use telemark_models::Model;

use crate::lm::{self, Bounds, CramerRao, CramerRaoError, CramerRaoSettings, IterationRecord};
use crate::smoother::{Measurements, SmootherError, linalg};

pub use bridge::{BridgedRun, Prediction, UnknownKind};
pub use consistency::{
    BAND_PROBABILITY, ClassConsistency, Consistency, chi2_quantile, chi2_survival,
    chi2_upper_quantile,
};
pub use correlation::ErrorCorrelation;
pub use inputs::{Channel, HillGeometry, Phases, Recording, TrackRest, simulated_constants};
pub use measure::{build_measurements, prepare};
pub(crate) use noise::white_noise_std;
pub use noise::{
    MIN_CLASS_SAMPLES, NoiseClass, NoiseLayout, NoiseMode, NoiseParameter, NoiseSettings,
    NoiseTarget, PerClass, classify,
};
pub(crate) use objective::MlObjective;
pub use robust::Disturbance;

/// The cost of a prepared [`Setup`] in one [`CostMode`], with its gradient and information from
/// one [`Sensitivities`] scheme: exactly what [`run`]'s optimiser evaluates, for benchmarks,
/// profiling and exploring the cost surface.
pub struct CostFunction<'a, M: ?Sized>(MlObjective<'a, M>);

impl<'a, M: Model + ?Sized> CostFunction<'a, M> {
    pub fn new(
        model: &'a M,
        setup: &'a Setup,
        mode: CostMode,
        sensitivities: Sensitivities,
    ) -> Self {
        Self(MlObjective::new(model, setup, mode, sensitivities))
    }

    /// Re-estimates the per-phase covariances `R_i` at θ (`paper`, `fem`; Eq. 11) and keeps
    /// them fixed until the next call. `false` if the smoother failed or some `R_i` is singular;
    /// `pem` needs no relaxation and returns `false`.
    pub fn relax(&mut self, theta: &[f64]) -> bool {
        use lm::Objective;
        let Ok(relaxed) = self.0.relax(theta);
        relaxed && self.0.is_relaxed()
    }

    /// Cost at θ, with the gradient and information if `derivatives`. Results at the last θ are
    /// reused, as in the optimiser; a failing smoother gives a non-finite cost.
    pub fn evaluate(&mut self, theta: &[f64], derivatives: bool) -> lm::Evaluation {
        use lm::Objective;
        let Ok(e) = self.0.evaluate(theta, derivatives);
        e
    }
}

/// Which cost the estimation minimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CostMode {
    /// Eqs. (10)–(11) as printed: residuals `z_k − ŷ^s_k` of the RTS smoothed outputs, each phase
    /// with its own `R_i` from the residuals at the current θ (relaxation).
    Paper,
    /// The classical filter error method: Eqs. (10)–(11) on the forward filter's innovations
    /// `ν_k`, per-phase `R_i` by relaxation.
    Fem,
    /// The exact Gaussian likelihood by the prediction-error decomposition,
    /// `½ Σ_k (ν_kᵀ S_k⁻¹ ν_k + ln|S_k|)` with the filter's own `S_k`; no relaxation. The default:
    /// on simulated paper-like jumps (test `cost_mode_comparison`, 5 seeds) it converges in ~5
    /// iterations (fem and paper ~10), its Cramér-Rao σ are honest (mean square of the
    /// normalised errors ≈ 1; fem and paper ≈ 11), and it is the most accurate (max
    /// magnetometer-parameter deviation 8 % vs 21 % and 30 %).
    #[default]
    Pem,
}

impl CostMode {
    pub fn name(self) -> &'static str {
        match self {
            CostMode::Paper => "paper",
            CostMode::Fem => "fem",
            CostMode::Pem => "pem",
        }
    }
}

/// How the derivatives of residuals, innovation covariances and smoothed states with respect to
/// θ are obtained. The step of parameter `i` is `rel_step · max(|θ_i|, s_i)` with `s_i` = 1 % of
/// the half-width of its bounds (1 if unbounded).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Sensitivities {
    /// Exact: the tangent-linear smoother propagates all parameters' derivatives together in
    /// one pass (issue #4).
    Analytic,
    /// One extra smoother run per parameter.
    FdForward { rel_step: f64 },
    /// Two extra smoother runs per parameter, second-order accurate.
    FdCentral { rel_step: f64 },
}

impl Default for Sensitivities {
    /// Exact, and the cheapest: on a 45 s jump one Levenberg-Marquardt iteration costs about 4.8
    /// smoother passes with `Analytic`, 13.5 with `FdForward` and 25 with `FdCentral`
    /// (instruction counts; `cargo bench --bench sensitivities` for times).
    fn default() -> Self {
        Sensitivities::Analytic
    }
}

/// Estimation settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    pub mode: CostMode,
    pub sensitivities: Sensitivities,
    pub noise: NoiseSettings,
    /// Bound overrides `(θ name, lower, upper)`.
    pub bounds: Vec<(String, f64, f64)>,
    /// Initial-guess overrides `(θ name, value)`.
    pub initial: Vec<(String, f64)>,
    /// Levenberg-Marquardt settings. Default: [`lm::Settings::default`] with at most 50
    /// iterations, a relative cost tolerance of 1e-9 and [`INITIAL_DAMPING`].
    pub lm: lm::Settings,
    pub cramer_rao: CramerRaoSettings,
    /// The longest gap that is bridged, s of missing time (see [`bridge`]). Default
    /// [`DEFAULT_MAX_GAP`].
    pub max_gap: f64,
    /// Correct the trajectory's σ for correlated measurement errors (see [`correlation`]),
    /// with estimated noise only. Off by default: on white noise the correction is 1 within
    /// its sampling error, which would only add that error to σ calibrated in simulation.
    pub correlated_errors: bool,
}

/// The estimates' initial Levenberg-Marquardt damping, relative to the information's diagonal:
/// 1e-5 instead of the optimiser's general 1e-3, since the start is a calibration near the
/// answer and a rejected step costs one smoother run while an accepted one also costs a
/// sensitivity pass (three to four runs). With 1e-3 the damping held the steps short along the
/// magnetometer's nearly degenerate bias-scale directions (correlations beyond 0.999): on the
/// bench's jump the steps with the noise fixed had gain ratios of 0.98-1.0 while the damping
/// fell by a third a step, five of them from the ellipsoid's calibration and four from the
/// dead-reckoned one; with 1e-5, four and two.
pub const INITIAL_DAMPING: f64 = 1e-5;

/// The default of [`Settings::max_gap`], s: the longest gaps of the tests of issue 15, in which
/// the bridged σ was measured honest (README, "Real recordings").
pub const DEFAULT_MAX_GAP: f64 = 0.5;

impl Default for Settings {
    fn default() -> Self {
        Self {
            mode: CostMode::default(),
            sensitivities: Sensitivities::default(),
            noise: NoiseSettings::default(),
            bounds: Vec::new(),
            initial: Vec::new(),
            lm: lm::Settings {
                max_iterations: 50,
                cost_tolerance: 1e-9,
                initial_damping: INITIAL_DAMPING,
                ..lm::Settings::default()
            },
            cramer_rao: CramerRaoSettings::default(),
            max_gap: DEFAULT_MAX_GAP,
            correlated_errors: false,
        }
    }
}

/// Why an estimation could not run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EstimateError {
    #[error("the recording has no channel for model input `{0}`")]
    MissingInput(String),
    #[error("channel `{name}` has {found} samples, the recording {expected}")]
    ChannelLength {
        name: String,
        expected: usize,
        found: usize,
    },
    #[error("input `{name}` is not finite at sample {k}")]
    NonFiniteInput { name: String, k: usize },
    #[error("unknown {what} `{name}`")]
    UnknownName { what: &'static str, name: String },
    #[error("invalid {what}: {why}")]
    Invalid { what: &'static str, why: String },
    #[error(
        "the samples from {from:.3} s to {to:.3} s are {missing:.2} s apart beyond the sampling \
         step, more than the {max:.2} s a gap may last to be bridged"
    )]
    Gap {
        from: f64,
        to: f64,
        /// Time without samples, s.
        missing: f64,
        max: f64,
    },
    #[error(
        "{unknown} of the {samples} samples of input `{input}` are unknown (lost or saturated): \
         more than a tenth, too little of the motion is measured for an estimate"
    )]
    TooManyUnknown {
        input: String,
        unknown: usize,
        samples: usize,
    },
    /// The message includes the smoother's; it is not also a `source`, which would make an
    /// error chain repeat it.
    #[error("smoother failed at the initial guess: {0}")]
    Smoother(SmootherError),
    #[error("optimisation could not start: {0}")]
    Optimiser(String),
}

impl From<SmootherError> for EstimateError {
    fn from(e: SmootherError) -> Self {
        Self::Smoother(e)
    }
}

/// Everything an estimation needs, prepared from a recording: θ's layout, bounds and initial
/// guess, the inputs, measurements, constants and noise.
#[derive(Debug, Clone)]
pub struct Setup {
    /// θ names: `initial_<state>`, then the model parameters, then the noise parameters
    /// (`ln σ`, see [`NoiseLayout`]).
    pub names: Vec<String>,
    pub units: Vec<&'static str>,
    pub theta0: Vec<f64>,
    pub bounds: Bounds,
    pub time: Vec<f64>,
    /// `N × nu`, row-major.
    pub inputs: Vec<f64>,
    pub measurements: Measurements,
    pub constants: Vec<f64>,
    pub noise: NoiseLayout,
    /// Number of states (θ starts with them).
    pub nx: usize,
    /// Per sample of `time`, whether it was recorded (`false`: inserted to bridge a gap).
    pub recorded: Vec<bool>,
    /// The runs of unknown inputs, bridged (see [`bridge`]).
    pub bridged: Vec<BridgedRun>,
    pub warnings: Vec<String>,
}

impl Setup {
    /// Index of a θ entry by name.
    pub fn index(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }
}

/// Result of an estimation.
#[derive(Debug, Clone)]
pub struct MlEstimate {
    pub mode: CostMode,
    /// θ names, units, estimate, initial guess and bounds (noise parameters as `ln σ`: see
    /// [`MlEstimate::noise`]).
    pub names: Vec<String>,
    pub units: Vec<&'static str>,
    pub theta: Vec<f64>,
    pub theta0: Vec<f64>,
    pub bounds: Bounds,
    /// Cramér-Rao σ (`None` at a bound or if the information is singular).
    pub sigma: Vec<Option<f64>>,
    /// σ / |θ̂|.
    pub relative_sigma: Vec<Option<f64>>,
    pub at_bound: Vec<bool>,
    /// Part of a pair with |ρ| above the threshold.
    pub correlated: Vec<bool>,
    /// The full bounds, or why they could not be computed.
    pub cramer_rao: Result<CramerRao, CramerRaoError>,
    /// The optimiser converged and the fit explains the data ([`MlEstimate::explained`]).
    pub converged: bool,
    pub status: lm::Status,
    /// Per noise class, the normalised innovations against their χ² band.
    pub consistency: Consistency,
    /// Why the fit does not explain the data, if it does not: see [`explained`].
    pub unexplained: Option<String>,
    pub iterations: usize,
    pub evaluations: usize,
    /// Final cost (of the chosen mode, constants omitted).
    pub cost: f64,
    pub log: Vec<IterationRecord>,
    pub time: Vec<f64>,
    /// Smoothed states at θ̂, `N × nx`.
    pub states: Vec<f64>,
    /// Their standard deviation from `P^s_k`, `N × nx`.
    pub state_std: Vec<f64>,
    /// Achievable σ: `sqrt(diag(P^s_k + J_k Cov(θ) J_kᵀ))`, `J_k = ∂x^s_k/∂θ`, `N × nx`.
    pub achievable_std: Vec<f64>,
    /// The achievable covariance itself, each sample's lower triangle (see
    /// [`MlEstimate::achievable_cov`]).
    pub(crate) achievable_cov: Vec<f64>,
    /// The model's outputs at the smoothed states, `N × ny`.
    pub outputs: Vec<f64>,
    /// Their achievable σ, `sqrt(diag(G_k (P^s_k + J_k Cov(θ) J_kᵀ) G_kᵀ))`, `G_k = ∂g/∂x`:
    /// the attitude's σ for a model whose states are not the angles (a quaternion).
    pub output_std: Vec<f64>,
    pub nx: usize,
    pub ny: usize,
    /// The noise classes and parameters the estimate was made with.
    pub noise_layout: NoiseLayout,
    /// Per sample of `time`, whether it was recorded (`false`: inserted to bridge a gap).
    pub recorded: Vec<bool>,
    /// The runs of unknown inputs, bridged (see [`bridge`]).
    pub bridged: Vec<BridgedRun>,
    /// The stretches whose sensor readings were excluded as disturbances (see [`robust`]), for
    /// the outputs to list and show.
    pub disturbances: Vec<Disturbance>,
    /// The correction of the σ for correlated measurement errors, if it was made
    /// ([`Settings::correlated_errors`]): then `state_std`, `achievable_std`, `achievable_cov`
    /// and `output_std` are the corrected ones.
    pub error_correlation: Option<ErrorCorrelation>,
    /// The starts that were fitted, in order (one unless the first did not explain the data).
    pub starts: Vec<Start>,
    pub warnings: Vec<String>,
}

/// One start of the estimation and where its fit ended.
#[derive(Debug, Clone, PartialEq)]
pub struct Start {
    /// Where it started from, in words (`the initial guess`, …).
    pub label: String,
    pub cost: f64,
    pub iterations: usize,
    /// Why its fit does not explain the data, if it does not.
    pub unexplained: Option<String>,
    /// Its fit is the estimate.
    pub kept: bool,
}

/// An estimated noise σ, from its `η = ln σ` in θ.
#[derive(Debug, Clone, PartialEq)]
pub struct NoiseEstimate<'a> {
    pub parameter: &'a NoiseParameter,
    /// θ index.
    pub index: usize,
    pub sigma: f64,
    /// Cramér-Rao σ of σ (`σ · σ_η`), `None` at a bound or without bounds.
    pub std: Option<f64>,
    /// `σ_η`: the relative σ of σ.
    pub rel_std: Option<f64>,
    pub at_bound: bool,
}

impl MlEstimate {
    /// Writes sample `k`'s achievable covariance (`nx × nx`, row-major) into `out`: the σ of a
    /// quantity derived from several states, such as a quaternion's rotation angle. Stored as
    /// its triangle, which for ten states and 53 000 samples is 24 MB instead of 43 MB.
    pub fn achievable_cov(&self, k: usize, out: &mut [f64]) {
        let size = linalg::triangle_len(self.nx);
        linalg::unpack_symmetric(&self.achievable_cov[k * size..(k + 1) * size], self.nx, out);
    }

    /// The estimate of θ entry `name`.
    pub fn get(&self, name: &str) -> Option<f64> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|i| self.theta[i])
    }

    /// Smoothed state at sample `k`.
    pub fn state(&self, k: usize) -> &[f64] {
        &self.states[k * self.nx..(k + 1) * self.nx]
    }

    /// The outputs at the smoothed state of sample `k`.
    pub fn output(&self, k: usize) -> &[f64] {
        &self.outputs[k * self.ny..(k + 1) * self.ny]
    }

    /// `Σ ν_kᵀ S_k⁻¹ ν_k / Σ m_k` over the whole recording: about 1 when the model, the noise
    /// and θ̂ explain the data.
    pub fn innovation_consistency(&self) -> f64 {
        self.consistency.overall()
    }

    /// The estimated noise parameters as σ (empty unless the noise was estimated).
    pub fn noise(&self) -> Vec<NoiseEstimate<'_>> {
        let first = self.noise_layout.first;
        self.noise_layout
            .parameters
            .iter()
            .enumerate()
            .map(|(a, parameter)| {
                let i = first + a;
                let sigma = self.theta[i].exp();
                NoiseEstimate {
                    parameter,
                    index: i,
                    sigma,
                    std: self.sigma[i].map(|s| s * sigma),
                    rel_std: self.sigma[i],
                    at_bound: self.at_bound[i],
                }
            })
            .collect()
    }
}

/// Above this mean normalised innovation squared a fit with fixed noise does not explain the
/// data: a fit that does gives about 1 (0.8-1.25 on simulated jumps); a local minimum far from
/// the truth gives tens to hundreds; 4 means residuals twice their predicted σ on average.
pub const MAX_INNOVATION_CONSISTENCY: f64 = 4.0;

/// Above this ratio of an estimated noise σ to the white noise of the same channel (its
/// initial guess, from the readings' own sample-to-sample spread) the residuals are not white
/// noise but a misfit: with the noise estimated, a local minimum or an unmodelled disturbance
/// shows as an inflated noise rather than as large normalised innovations — of the
/// magnetometer (1.0 ± 0.05 at a good fit on simulated jumps, 5-40 at a local minimum), or of
/// the gyro, whose process noise lets the attitude follow a disturbance (11× under a 33 µT
/// anomaly that was not excluded, at most 1.2× on clean simulated jumps).
pub const MAX_NOISE_INFLATION: f64 = 3.0;

/// Whether a fit explains the data (`None`) or why not: with fixed noise the mean normalised
/// innovation squared is at most [`MAX_INNOVATION_CONSISTENCY`]; with estimated noise every
/// sensor's σ (gyro per class, magnetometer per axis) is at most [`MAX_NOISE_INFLATION`] times
/// its white noise (a disturbed output's at rest only: in motion its σ is the model's error,
/// not the sensor's noise).
pub fn explained(theta: &[f64], layout: &NoiseLayout, consistency: &Consistency) -> Option<String> {
    let overall = consistency.overall();
    if overall > MAX_INNOVATION_CONSISTENCY {
        return Some(format!(
            "the innovations are {overall:.1} times their predicted variance (about 1 expected)"
        ));
    }
    let worst = layout
        .parameters
        .iter()
        .enumerate()
        .filter(|(_, p)| match &p.target {
            // A disturbed output's model holds exactly at rest only.
            NoiseTarget::OutputInClasses { classes, .. } => classes == &[NoiseClass::Still],
            NoiseTarget::Pseudo { .. } => false,
            _ => true,
        })
        .map(|(a, p)| (p, theta[layout.first + a].exp() / p.guess))
        .max_by(|a, b| a.1.total_cmp(&b.1))?;
    (worst.1 > MAX_NOISE_INFLATION).then(|| {
        format!(
            "the estimated {} is {:.1} times the white noise of its readings: the residuals are \
             a misfit, not noise",
            worst.0.name, worst.1
        )
    })
}

impl Setup {
    /// The same estimation with every noise σ fixed at its initial guess: θ without the noise
    /// parameters.
    pub fn with_noise_fixed(&self) -> Setup {
        self.with_noise_fixed_at(&self.theta0)
    }

    /// The same estimation with every noise σ fixed at its value in `theta`, which also gives
    /// the initial guess of the other parameters: θ without the noise parameters.
    pub fn with_noise_fixed_at(&self, theta: &[f64]) -> Setup {
        let keep = self.noise.first;
        let mut fixed = self.clone();
        fixed.names.truncate(keep);
        fixed.units.truncate(keep);
        fixed.theta0 = theta[..keep].to_vec();
        fixed.bounds.lower.truncate(keep);
        fixed.bounds.upper.truncate(keep);
        fixed.noise.base = self.noise.noise_at(theta);
        fixed.noise.freeze();
        fixed
    }

    /// The same estimation without the readings of `outputs` (a bit set) on the samples
    /// `excluded` flags.
    pub fn without_readings(&self, excluded: &[bool], outputs: u64) -> Setup {
        let mut s = self.clone();
        for k in (0..excluded.len()).filter(|&k| excluded[k]) {
            for i in (0..s.measurements.ny()).filter(|i| outputs >> i & 1 == 1) {
                s.measurements.unset(k, i);
            }
        }
        s
    }
}

/// Runs the maximum-likelihood estimation of a prepared [`Setup`].
///
/// Each start is fitted in two stages ([`fit::two_stage`]: the noise fixed at its guess first),
/// and the readings of magnetic disturbances are excluded by iterated gating
/// ([`robust`]). A fit that does not explain the data ([`explained`]) is most often a local
/// minimum from a poor magnetometer guess, so further starts are tried ([`restart`]) until one
/// explains it; the kept fit is the one that explains the data, or if none does the one with
/// the lowest cost on the readings all of them kept, reported as not converged. The warnings
/// say what was tried.
pub fn run<M: Model + ?Sized>(
    model: &M,
    setup: &Setup,
    settings: &Settings,
) -> Result<MlEstimate, EstimateError> {
    let settings = &fit::fit_settings(setup, settings);
    let none = vec![false; setup.time.len()];
    let first = fit::robust_fit(
        model,
        setup,
        (&setup.theta0, &none),
        settings,
        "the initial guess".to_owned(),
    )?;
    let mut tried = vec![first];
    let mut notes = Vec::new();
    if tried[0].unexplained.is_some() {
        let mut starts: Vec<(String, Vec<f64>, Vec<bool>)> =
            restart::starts(model, setup, &mut notes)
                .into_iter()
                .map(|(label, start)| (label, start, none.clone()))
                .collect();
        starts.extend(restart::without_each_rest(setup, &tried[0].fit.theta));
        for (label, start, excluded) in starts {
            match fit::robust_fit(model, setup, (&start, &excluded), settings, label.clone()) {
                Ok(c) => {
                    let done = c.unexplained.is_none();
                    tried.push(c);
                    if done {
                        break;
                    }
                }
                Err(e) => notes.push(format!("the start from {label} failed: {e}")),
            }
        }
    }
    let kept = restart::choose(model, setup, &tried, settings)?;
    if tried.len() > 1 {
        notes.push(restart::note(&tried, kept));
    }
    let starts = tried
        .iter()
        .enumerate()
        .map(|(i, c)| c.summary(i == kept))
        .collect();
    let kept = tried.swap_remove(kept);
    fit::finish(model, setup, kept, starts, notes, settings)
}

/// What the data of a setup allow at a given θ (typically the truth of a simulation): the
/// Cramér-Rao bounds of θ (`pem` information; entries on a bound held fixed) and the
/// achievable σ of every state, `sqrt(diag(P^s_k + J_k Cov(θ) J_kᵀ))`, `N × nx`.
#[derive(Debug, Clone)]
pub struct Limit {
    pub cramer_rao: CramerRao,
    pub achievable_std: Vec<f64>,
    /// The achievable σ of every output, `N × ny`.
    pub output_std: Vec<f64>,
}

/// The achievable limit of `setup` at θ (see [`Limit`]).
pub fn limit_at<M: Model + ?Sized>(
    model: &M,
    setup: &Setup,
    theta: &[f64],
    settings: &CramerRaoSettings,
) -> Result<Limit, EstimateError> {
    let mut obj = MlObjective::new(model, setup, CostMode::Pem, Sensitivities::Analytic);
    let cramer_rao = obj
        .bounds_at(theta, &setup.bounds.at_bound(theta), settings)
        .map_err(|e| {
            EstimateError::Optimiser(match e {
                CramerRaoError::NonFinite => "no information at θ".into(),
                e => format!("no Cramér-Rao bounds at θ: {e}"),
            })
        })?;
    let cov = covariance_or_zero(Some(&cramer_rao), theta.len());
    let trajectory = obj.trajectory(theta, &cov)?;
    Ok(Limit {
        cramer_rao,
        achievable_std: trajectory.achievable_std,
        output_std: trajectory.output_std,
    })
}

/// The parameters' covariance that the achievable σ carry: the Cramér-Rao covariance with its
/// non-finite entries (parameters at a bound) as zero, and all zero without bounds.
pub(crate) fn covariance_or_zero(cr: Option<&CramerRao>, n: usize) -> Vec<f64> {
    match cr {
        Some(c) => c
            .covariance
            .iter()
            .map(|v| if v.is_finite() { *v } else { 0.0 })
            .collect(),
        None => vec![0.0; n * n],
    }
}

/// [`prepare`] and [`run`] in one call.
pub fn estimate<M: Model + ?Sized>(
    model: &M,
    recording: &Recording,
    phases: &Phases,
    hill: &HillGeometry,
    constants: &[(&str, f64)],
    settings: &Settings,
) -> Result<MlEstimate, EstimateError> {
    let setup = prepare(model, recording, phases, hill, constants, settings)?;
    run(model, &setup, settings)
}

/// Default bounds of initial state `unit`.
fn state_bounds(unit: &str) -> (f64, f64) {
    if unit == "rad" {
        (-PI, PI)
    } else {
        (f64::NEG_INFINITY, f64::INFINITY)
    }
}
