//! Sensitivities of residuals, innovation covariances and smoothed states with respect to θ.
//!
//! [`Engine`] is the one interface the costs use. It hands the sensitivities to a [`Visit`]
//! sample by sample, so that the costs accumulate their gradient and information without the
//! `nθ × N` arrays ever being stored by the exact engine:
//! - [`Analytic`]: the tangent-linear smoother ([`crate::smoother::tangent`]), exact, one pass
//!   for all parameters;
//! - [`FiniteDifference`]: re-runs the smoother with perturbed θ (one reused [`Smoother`]
//!   workspace for all perturbations) and keeps the differences of every sample in memory.

use telemark_models::Model;

use super::Setup;
use crate::smoother::tangent::{SPLIT_MIN_DIRECTIONS, Tangent, TangentVisitor, run_split};
use crate::smoother::{
    Estimate, Measurements, Noise, Problem, Smoother, SmootherError, wrap_angle,
};

/// Which residual a cost uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum ResidualKind {
    /// `z_k − g(x^s_k)` on the observed outputs (RTS smoothed outputs).
    Smoothed,
    /// The forward filter's innovations `ν_k`.
    Innovation,
}

/// The fixed data of one estimation problem.
pub(crate) struct Context<'a, M: ?Sized> {
    pub model: &'a M,
    pub setup: &'a Setup,
    pub kind: ResidualKind,
    /// Whether the innovation covariances `S_k` (and their sensitivities) are needed.
    pub with_cov: bool,
    /// `N × ny` compact rows (the first `m_k` of sample `k`): residual row is an angle.
    pub angle_rows: Vec<bool>,
}

impl<M: Model + ?Sized> Context<'_, M> {
    pub fn n(&self) -> usize {
        self.setup.time.len()
    }

    pub fn ny(&self) -> usize {
        self.model.ny()
    }

    pub fn n_theta(&self) -> usize {
        self.setup.theta0.len()
    }

    /// The smoother problem at θ, whose noise is `noise` ([`Context::noise_at`] θ).
    pub fn problem<'t>(&'t self, theta: &'t [f64], noise: &'t Noise) -> Problem<'t> {
        let (x0, rest) = theta.split_at(self.setup.nx);
        Problem {
            t: &self.setup.time,
            u: &self.setup.inputs,
            z: &self.setup.measurements,
            x0,
            p: &rest[..self.model.np()],
            c: &self.setup.constants,
            noise,
            noise_directions: self.setup.noise.directions(),
        }
    }

    /// The smoother's noise at θ.
    pub fn noise_at(&self, theta: &[f64]) -> Noise {
        self.setup.noise.noise_at(theta)
    }

    /// Runs the smoother at θ.
    pub fn run<'s>(
        &self,
        smoother: &'s mut Smoother,
        theta: &[f64],
    ) -> Result<&'s Estimate, SmootherError> {
        self.filter(smoother, theta, true)
    }

    /// Runs the filter at θ, or the smoother if `smoothed` ([`Smoother::filter`]).
    pub fn filter<'s>(
        &self,
        smoother: &'s mut Smoother,
        theta: &[f64],
        smoothed: bool,
    ) -> Result<&'s Estimate, SmootherError> {
        let noise = self.noise_at(theta);
        let problem = self.problem(theta, &noise);
        if smoothed {
            smoother.run(self.model, &problem)
        } else {
            smoother.filter(self.model, &problem)
        }
    }

    /// The RTS pass after [`Self::filter`] at the same θ.
    pub fn smooth<'s>(
        &self,
        smoother: &'s mut Smoother,
        theta: &[f64],
    ) -> Result<&'s Estimate, SmootherError> {
        let noise = self.noise_at(theta);
        smoother.smooth(self.model, &self.problem(theta, &noise))
    }

    /// Finite-difference step of θ_i.
    pub fn step(&self, theta: &[f64], i: usize, rel_step: f64) -> f64 {
        let (lo, hi) = (self.setup.bounds.lower[i], self.setup.bounds.upper[i]);
        let half = 0.5 * (hi - lo);
        let typical = if half.is_finite() && half > 0.0 {
            0.01 * half
        } else {
            1.0
        };
        rel_step * theta[i].abs().max(typical)
    }
}

/// Compact per-sample copy of what the costs read from one smoother run.
#[derive(Debug, Clone, Default)]
pub(crate) struct Snapshot {
    /// `N × ny`: the first `m_k` entries of row `k` are the residuals, the rest zero.
    pub res: Vec<f64>,
    /// The `m_k × m_k` blocks `S_k` one after the other, sample `k`'s from `cov_start[k]` (only
    /// with `with_cov`): mostly magnetometer-only samples, so far smaller than `N × ny²`.
    pub cov: Vec<f64>,
    /// `N + 1` offsets into `cov`.
    pub cov_start: Vec<usize>,
    /// `N × nx` smoothed states, from a smoothed run only (else empty).
    pub xs: Vec<f64>,
    /// `Σ_k ½ (ν_kᵀ S_k⁻¹ ν_k + ln|S_k|)`.
    pub nll: f64,
}

impl Snapshot {
    pub fn fill<M: Model + ?Sized>(&mut self, ctx: &Context<M>, est: &Estimate) {
        let (n, ny) = (ctx.n(), ctx.ny());
        let (nx, _, _, _) = est.dims();
        let z: &Measurements = &ctx.setup.measurements;
        self.res.resize(n * ny, 0.0);
        // Only from a smoothed run: empty otherwise, so that reading them fails.
        self.xs
            .resize(if est.is_smoothed() { n * nx } else { 0 }, 0.0);
        self.cov.clear();
        self.cov_start.clear();
        let angles = est.angle_outputs();
        for k in 0..n {
            let mask = est.observed(k);
            let m = mask.count_ones() as usize;
            let row = &mut self.res[k * ny..(k + 1) * ny];
            row.fill(0.0);
            match ctx.kind {
                ResidualKind::Innovation => row[..m].copy_from_slice(est.innovation(k)),
                ResidualKind::Smoothed => {
                    let zk = z.values(k);
                    let ys = est.y_smoothed(k);
                    for (r, i) in observed(mask).enumerate() {
                        let d = zk[i] - ys[i];
                        row[r] = if angles >> i & 1 == 1 {
                            wrap_angle(d)
                        } else {
                            d
                        };
                    }
                }
            }
            if ctx.with_cov {
                self.cov_start.push(self.cov.len());
                self.cov.extend_from_slice(est.innovation_cov(k));
            }
            if est.is_smoothed() {
                self.xs[k * nx..(k + 1) * nx].copy_from_slice(est.x_smoothed(k));
            }
        }
        if ctx.with_cov {
            self.cov_start.push(self.cov.len());
        }
        self.nll = est.nll();
    }

    /// `S_k` (`m_k × m_k`); only with `with_cov`.
    pub fn cov_of(&self, k: usize) -> &[f64] {
        &self.cov[self.cov_start[k]..self.cov_start[k + 1]]
    }
}

/// Output indices set in `mask`, increasing.
pub(crate) fn observed(mask: u64) -> impl Iterator<Item = usize> {
    (0..64).filter(move |i| mask >> i & 1 == 1)
}

/// Receives the sensitivities at one θ, sample by sample (in any order).
pub(crate) trait Visit {
    /// Sample `k` with observations: `∂r_k/∂θ` of the cost's residual (`m_k × nθ`, row-major)
    /// and, with [`Context::with_cov`], `∂S_k/∂θ` (`m_k × m_k × nθ`, direction innermost;
    /// otherwise empty).
    fn residual(&mut self, k: usize, dres: &[f64], dcov: &[f64]);
    /// Every residual has been visited and no state yet (the exact engine's forward pass has
    /// ended).
    fn forward_done(&mut self) {}
    /// `∂x^s_k/∂θ` (`nx × nθ`), for every sample when asked for.
    fn state(&mut self, k: usize, dxs: &[f64]);
}

/// Computes the sensitivities at θ.
pub(crate) trait Engine<M: Model + ?Sized> {
    /// Visits the residual sensitivities of every observed sample at θ, and with `states` the
    /// smoothed-state sensitivities of every sample. `base` and `est` are the unperturbed run at
    /// θ.
    fn compute(
        &mut self,
        ctx: &Context<M>,
        theta: &[f64],
        base: &Snapshot,
        est: &Estimate,
        states: bool,
        visit: &mut dyn Visit,
    ) -> Result<(), SmootherError>;
}

/// Exact sensitivities from the tangent-linear smoother. The backward pass runs only when the
/// residual is the smoothed one (`paper`) or the states are asked for.
#[derive(Debug, Clone)]
pub(crate) struct Analytic {
    halves: [Tangent; 2],
    /// Directions from which the pass is split between two threads ([`run_split`]).
    split_from: usize,
}

impl Analytic {
    /// Split from `split_from` directions on (tests compare the split pass with one run).
    #[cfg(test)]
    pub fn splitting_from(split_from: usize) -> Self {
        Self {
            split_from,
            ..Self::default()
        }
    }
}

impl Default for Analytic {
    fn default() -> Self {
        Self {
            halves: Default::default(),
            split_from: SPLIT_MIN_DIRECTIONS,
        }
    }
}

/// Routes the tangent smoother's samples to the cost's residual and the states.
struct Route<'v> {
    kind: ResidualKind,
    with_cov: bool,
    states: bool,
    visit: &'v mut dyn Visit,
}

impl TangentVisitor for Route<'_> {
    fn innovation(&mut self, k: usize, dnu: &[f64], ds: &[f64]) {
        if self.kind == ResidualKind::Innovation {
            self.visit
                .residual(k, dnu, if self.with_cov { ds } else { &[] });
        }
    }

    fn forward_done(&mut self) {
        if self.kind == ResidualKind::Innovation {
            self.visit.forward_done();
        }
    }

    fn smoothed(&mut self, k: usize, dxs: &[f64], dres: &[f64]) {
        if self.kind == ResidualKind::Smoothed && !dres.is_empty() {
            self.visit.residual(k, dres, &[]);
        }
        if self.states {
            self.visit.state(k, dxs);
        }
    }
}

impl<M: Model + ?Sized> Engine<M> for Analytic {
    fn compute(
        &mut self,
        ctx: &Context<M>,
        theta: &[f64],
        _base: &Snapshot,
        est: &Estimate,
        states: bool,
        visit: &mut dyn Visit,
    ) -> Result<(), SmootherError> {
        let backward = states || ctx.kind == ResidualKind::Smoothed;
        let mut route = Route {
            kind: ctx.kind,
            with_cov: ctx.with_cov,
            states,
            visit,
        };
        let noise = ctx.noise_at(theta);
        run_split(
            &mut self.halves,
            self.split_from,
            ctx.model,
            &ctx.problem(theta, &noise),
            est,
            backward,
            &mut route,
        )
    }
}

/// Sensitivities of all samples, parameter-major: block `i` holds `∂/∂θ_i` of a [`Snapshot`]'s
/// arrays.
#[derive(Debug, Clone, Default)]
struct Sens {
    /// `nθ × (N × ny)`, compact rows as [`Snapshot::res`].
    dres: Vec<f64>,
    /// `nθ ×` the compact `S_k` blocks of [`Snapshot::cov`] (only with `with_cov`).
    dcov: Vec<f64>,
    /// `nθ × (N × nx)` (only when the states are asked for).
    dxs: Vec<f64>,
}

/// Forward or central differences, re-running the smoother with perturbed θ.
#[derive(Debug, Clone, Default)]
pub(crate) struct FiniteDifference {
    pub central: bool,
    pub rel_step: f64,
    smoother: Smoother,
    plus: Snapshot,
    minus: Snapshot,
    theta: Vec<f64>,
    sens: Sens,
    block: Vec<f64>,
    cov_block: Vec<f64>,
}

impl FiniteDifference {
    pub fn new(central: bool, rel_step: f64) -> Self {
        Self {
            central,
            rel_step,
            ..Self::default()
        }
    }

    /// Fills [`Sens`] of every sample.
    fn differences<M: Model + ?Sized>(
        &mut self,
        ctx: &Context<M>,
        theta: &[f64],
        base: &Snapshot,
        states: bool,
    ) -> Result<(), SmootherError> {
        let nt = ctx.n_theta();
        let n = ctx.n();
        let ny = ctx.ny();
        let nx = ctx.setup.nx;
        let ncov = base.cov.len();
        let out = &mut self.sens;
        out.dres.resize(nt * n * ny, 0.0);
        out.dxs.resize(if states { nt * n * nx } else { 0 }, 0.0);
        out.dcov.resize(nt * ncov, 0.0);
        self.theta.clear();
        self.theta.extend_from_slice(theta);
        for i in 0..nt {
            let h = ctx.step(theta, i, self.rel_step);
            self.theta[i] = theta[i] + h;
            let est = ctx.run(&mut self.smoother, &self.theta)?;
            self.plus.fill(ctx, est);
            let (other, denom) = if self.central {
                self.theta[i] = theta[i] - h;
                let est = ctx.run(&mut self.smoother, &self.theta)?;
                self.minus.fill(ctx, est);
                (&self.minus, 2.0 * h)
            } else {
                (base, h)
            };
            self.theta[i] = theta[i];
            let sl = |size: usize| i * size..(i + 1) * size;
            let r = sl(n * ny);
            difference(
                &mut out.dres[r],
                &self.plus.res,
                &other.res,
                denom,
                Some(&ctx.angle_rows),
            );
            if states {
                let r = sl(n * nx);
                difference(&mut out.dxs[r], &self.plus.xs, &other.xs, denom, None);
            }
            if ctx.with_cov {
                let r = sl(ncov);
                difference(&mut out.dcov[r], &self.plus.cov, &other.cov, denom, None);
            }
        }
        Ok(())
    }
}

/// `out = (a − b) / h`, wrapping angle rows.
fn difference(out: &mut [f64], a: &[f64], b: &[f64], h: f64, angle: Option<&[bool]>) {
    for (j, (o, (x, y))) in out.iter_mut().zip(a.iter().zip(b)).enumerate() {
        let d = x - y;
        let d = match angle {
            Some(ang) if ang[j] => wrap_angle(d),
            _ => d,
        };
        *o = d / h;
    }
}

impl<M: Model + ?Sized> Engine<M> for FiniteDifference {
    fn compute(
        &mut self,
        ctx: &Context<M>,
        theta: &[f64],
        base: &Snapshot,
        est: &Estimate,
        states: bool,
        visit: &mut dyn Visit,
    ) -> Result<(), SmootherError> {
        self.differences(ctx, theta, base, states)?;
        let (nt, n, ny, nx) = (ctx.n_theta(), ctx.n(), ctx.ny(), ctx.setup.nx);
        self.block.resize(ny.max(nx) * nt, 0.0);
        self.cov_block
            .resize(if ctx.with_cov { ny * ny * nt } else { 0 }, 0.0);
        for k in 0..n {
            let m = est.observed(k).count_ones() as usize;
            if m > 0 {
                for r in 0..m {
                    for a in 0..nt {
                        self.block[r * nt + a] = self.sens.dres[a * n * ny + k * ny + r];
                    }
                }
                if ctx.with_cov {
                    let (start, ncov) = (base.cov_start[k], base.cov.len());
                    for rs in 0..m * m {
                        for a in 0..nt {
                            self.cov_block[rs * nt + a] = self.sens.dcov[a * ncov + start + rs];
                        }
                    }
                }
                let dcov = if ctx.with_cov {
                    &self.cov_block[..m * m * nt]
                } else {
                    &[]
                };
                visit.residual(k, &self.block[..m * nt], dcov);
            }
            if states {
                for s in 0..nx {
                    for a in 0..nt {
                        self.block[s * nt + a] = self.sens.dxs[a * n * nx + k * nx + s];
                    }
                }
                visit.state(k, &self.block[..nx * nt]);
            }
        }
        Ok(())
    }
}
