//! The three costs as an [`Objective`]: cost, exact gradient and Gauss-Newton information given
//! the sensitivities.
//!
//! With `r_k` the residual (smoothed-output residual for `paper`, innovation for `fem` and
//! `pem`) and `J_k = ∂r_k/∂θ`:
//!
//! - `paper`, `fem` (phase `i` = samples sharing one observation mask, `R_i` fixed between
//!   relaxations): `J = Σ_i [½ Σ_{k∈i} r_kᵀ R_i⁻¹ r_k + N_i/2 ln|R_i|]`,
//!   `∇J = Σ_k J_kᵀ R_i⁻¹ r_k`, `H = Σ_k J_kᵀ R_i⁻¹ J_k`.
//! - `pem`: `J = Σ_k ½ (ν_kᵀ S_k⁻¹ ν_k + ln|S_k|)`,
//!   `∂_a J = Σ_k [∂_aν_kᵀ S_k⁻¹ ν_k − ½ ν_kᵀ S_k⁻¹ ∂_aS_k S_k⁻¹ ν_k + ½ tr(S_k⁻¹ ∂_aS_k)]`,
//!   `H_ab = Σ_k [∂_aν_kᵀ S_k⁻¹ ∂_bν_k + ½ tr(S_k⁻¹ ∂_aS_k S_k⁻¹ ∂_bS_k)]` (expected Fisher).
//!
//! The `½ m ln 2π` constants are omitted.

use std::convert::Infallible;

use telemark_models::Model;

use super::sensitivity::{
    Analytic, Context, Engine, FiniteDifference, ResidualKind, Snapshot, Visit, observed,
};
use super::{CostMode, EstimateError, NoiseClass, Sensitivities, Setup};
use crate::lm::{Evaluation, Objective};
use crate::smoother::linalg::cholesky;
use crate::smoother::{Estimate, Smoother, SmootherError};

mod diagnostics;
mod gram;
pub(crate) use diagnostics::FinalPass;

use gram::Gram;

/// `b ← L⁻¹ b` for the columns of the row-major matrix `b` of `cols` columns and its first
/// `b.len() / cols ≤ m` rows (`L` is `m × m`; fewer rows solve for the leading part only, which
/// forward substitution allows). Row operations, so the inner loops run along contiguous rows.
fn solve_lower(l: &[f64], m: usize, b: &mut [f64], cols: usize) {
    let rows = b.len() / cols;
    debug_assert!(rows <= m && b.len() == rows * cols);
    for i in 0..rows {
        let (done, rest) = b.split_at_mut(i * cols);
        let bi = &mut rest[..cols];
        for (j, bj) in done.chunks_exact(cols).enumerate() {
            let lij = l[i * m + j];
            if lij != 0.0 {
                for (x, y) in bi.iter_mut().zip(bj) {
                    *x -= lij * y;
                }
            }
        }
        let inv = 1.0 / l[i * m + i];
        for x in bi.iter_mut() {
            *x *= inv;
        }
    }
}

/// One phase of Eq. (10): samples sharing an observation mask.
#[derive(Debug, Clone)]
struct Group {
    m: usize,
    count: usize,
    /// Cholesky factor of `R_i` (`m × m`) after relaxation.
    chol: Vec<f64>,
    logdet: f64,
}

/// The maximum-likelihood cost of one [`Setup`] in one [`CostMode`].
pub(crate) struct MlObjective<'a, M: ?Sized> {
    ctx: Context<'a, M>,
    mode: CostMode,
    groups: Vec<Group>,
    /// Group of each sample (`usize::MAX` if nothing is observed).
    group_of: Vec<usize>,
    smoother: Smoother,
    /// The θ of the smoother's last successful run.
    smoother_theta: Option<Vec<f64>>,
    /// Every run with the RTS pass: the paper's smoothed residuals need it, and the finite
    /// differences' snapshots carry the smoothed states. The exact engine's passes need it only
    /// for the states' sensitivities.
    smooth_always: bool,
    base: Snapshot,
    base_theta: Option<Vec<f64>>,
    engine: Box<dyn Engine<M> + 'a>,
    /// Gradient and information at a θ, kept for repeated requests at the same θ.
    derivatives: Option<(Vec<f64>, Vec<f64>, Vec<f64>)>,
    /// `R_i` valid (after a successful relaxation).
    relaxed: bool,
    scratch: Scratch,
}

/// Per-sample scratch of the gradient and information accumulation.
#[derive(Debug, Clone, Default)]
struct Scratch {
    e: Vec<f64>,
    jw: Vec<f64>,
    chol_s: Vec<f64>,
    ds: Vec<f64>,
}

/// The sensitivity engine of a setting.
pub(crate) fn engine<'a, M: Model + ?Sized>(s: Sensitivities) -> Box<dyn Engine<M> + 'a> {
    match s {
        Sensitivities::FdForward { rel_step } => Box::new(FiniteDifference::new(false, rel_step)),
        Sensitivities::FdCentral { rel_step } => Box::new(FiniteDifference::new(true, rel_step)),
        Sensitivities::Analytic => Box::new(Analytic::default()),
    }
}

impl<'a, M: Model + ?Sized> MlObjective<'a, M> {
    /// With the exact engine split between two threads from `split_from` directions on.
    #[cfg(test)]
    pub fn with_split_from(mut self, split_from: usize) -> Self {
        self.engine = Box::new(Analytic::splitting_from(split_from));
        self
    }

    pub fn new(model: &'a M, setup: &'a Setup, mode: CostMode, sens: Sensitivities) -> Self {
        let z = &setup.measurements;
        let n = z.len();
        let ny = model.ny();
        let angles = crate::smoother::angle_outputs(model);
        let mut angle_rows = vec![false; n * ny];
        let mut masks: Vec<u64> = Vec::new();
        let mut group_of = vec![usize::MAX; n];
        for k in 0..n {
            let mask = z.mask(k);
            for (r, i) in observed(mask).enumerate() {
                angle_rows[k * ny + r] = angles >> i & 1 == 1;
            }
            if mask != 0 {
                let g = match masks.iter().position(|&m| m == mask) {
                    Some(g) => g,
                    None => {
                        masks.push(mask);
                        masks.len() - 1
                    }
                };
                group_of[k] = g;
            }
        }
        let mut groups: Vec<Group> = masks
            .iter()
            .map(|mask| {
                let m = mask.count_ones() as usize;
                Group {
                    m,
                    count: 0,
                    chol: vec![0.0; m * m],
                    logdet: f64::NAN,
                }
            })
            .collect();
        for &g in &group_of {
            if g != usize::MAX {
                groups[g].count += 1;
            }
        }
        let nt = setup.theta0.len();
        let ctx = Context {
            model,
            setup,
            kind: match mode {
                CostMode::Paper => ResidualKind::Smoothed,
                CostMode::Fem | CostMode::Pem => ResidualKind::Innovation,
            },
            with_cov: mode == CostMode::Pem,
            angle_rows,
        };
        Self {
            ctx,
            mode,
            groups,
            group_of,
            smoother: Smoother::new(),
            smoother_theta: None,
            smooth_always: mode == CostMode::Paper || sens != Sensitivities::Analytic,
            base: Snapshot::default(),
            base_theta: None,
            engine: engine(sens),
            derivatives: None,
            relaxed: false,
            scratch: Scratch {
                e: vec![0.0; ny],
                jw: vec![0.0; ny * nt],
                chol_s: vec![0.0; ny * ny],
                ds: vec![0.0; ny * ny * nt],
            },
        }
    }

    /// Runs the filter at θ unless its last run was at θ (the smoother where every run must be
    /// smoothed, see [`Self::smooth_always`]).
    fn run_at(&mut self, theta: &[f64]) -> Result<&Estimate, SmootherError> {
        if self.smoother_theta.as_deref() != Some(theta) {
            self.smoother_theta = None;
            self.ctx
                .filter(&mut self.smoother, theta, self.smooth_always)?;
            self.smoother_theta = Some(theta.to_vec());
        }
        Ok(self.smoother.estimate())
    }

    /// [`Self::run_at`] with the RTS pass, run after the filter's if it was not.
    fn smoothed_at(&mut self, theta: &[f64]) -> Result<&Estimate, SmootherError> {
        self.run_at(theta)?;
        if !self.smoother.estimate().is_smoothed()
            && let Err(e) = self.ctx.smooth(&mut self.smoother, theta)
        {
            self.smoother_theta = None;
            return Err(e);
        }
        Ok(self.smoother.estimate())
    }

    /// Runs the base smoother at θ unless its snapshot is already at θ. `false` if it failed.
    fn ensure_base(&mut self, theta: &[f64]) -> bool {
        if self.base_theta.as_deref() == Some(theta) {
            return true;
        }
        self.base_theta = None;
        if self.run_at(theta).is_err() {
            return false;
        }
        self.base.fill(&self.ctx, self.smoother.estimate());
        self.base_theta = Some(theta.to_vec());
        true
    }

    /// Both the smoother's run (`smoothed`: with the RTS pass) and the base snapshot at θ, as
    /// the engines need them (the snapshot may be cached from an earlier run at θ while the
    /// smoother has moved on).
    fn run_and_base_at(&mut self, theta: &[f64], smoothed: bool) -> Result<(), SmootherError> {
        if smoothed {
            self.smoothed_at(theta)?;
        } else {
            self.run_at(theta)?;
        }
        if self.base_theta.as_deref() != Some(theta) {
            self.base.fill(&self.ctx, self.smoother.estimate());
            self.base_theta = Some(theta.to_vec());
        }
        Ok(())
    }

    /// Visits the sensitivities at θ.
    fn visit_sensitivities(
        &mut self,
        theta: &[f64],
        states: bool,
        visit: &mut dyn Visit,
    ) -> Result<(), SmootherError> {
        self.run_and_base_at(theta, states)?;
        self.engine.compute(
            &self.ctx,
            theta,
            &self.base,
            self.smoother.estimate(),
            states,
            visit,
        )
    }

    /// Gradient and information at θ, the inputs' white-noise terms included (computed unless
    /// already at θ); `None` if a run failed.
    fn derivatives_at(&mut self, theta: &[f64]) -> Option<(Vec<f64>, Vec<f64>)> {
        if let Some((at, g, h)) = &self.derivatives
            && at == theta
        {
            return Some((g.clone(), h.clone()));
        }
        self.derivatives = None;
        let (grad, info) = self.derivatives_pass(theta, None)?;
        self.derivatives = Some((theta.to_vec(), grad.clone(), info.clone()));
        Some((grad, info))
    }

    /// One sensitivity pass at θ for the gradient and information, which `then` (if any)
    /// receives as soon as they are complete, and then the smoothed states' sensitivities of the
    /// same pass. `None` if a run failed.
    pub(super) fn derivatives_pass(
        &mut self,
        theta: &[f64],
        then: Option<&mut dyn AfterDerivatives>,
    ) -> Option<(Vec<f64>, Vec<f64>)> {
        self.run_and_base_at(theta, then.is_some()).ok()?;
        let nt = self.ctx.n_theta();
        let mut white = (vec![0.0; nt], vec![0.0; nt * nt]);
        self.white_noise(theta, Some((&mut white.0, &mut white.1)));
        let mut scratch = std::mem::take(&mut self.scratch);
        let base = std::mem::take(&mut self.base);
        let states = then.is_some();
        let mut pass = DerivativesPass {
            cost: CostDerivatives {
                pem: self.mode == CostMode::Pem,
                groups: &self.groups,
                group_of: &self.group_of,
                base: &base,
                ny: self.ctx.ny(),
                nt,
                grad: vec![0.0; nt],
                info: vec![0.0; nt * nt],
                failed: false,
                scratch: &mut scratch,
                gram: Gram::new(nt),
            },
            white,
            then,
            done: false,
        };
        let ran = self
            .engine
            .compute(
                &self.ctx,
                theta,
                &base,
                self.smoother.estimate(),
                states,
                &mut pass,
            )
            .is_ok();
        pass.complete();
        let ok = ran && !pass.cost.failed;
        let (grad, info) = (pass.cost.grad, pass.cost.info);
        self.scratch = scratch;
        self.base = base;
        ok.then_some((grad, info))
    }

    /// The inputs' own white-noise terms at θ ([`super::noise::WhiteNoiseTerms`]; `pem` only):
    /// their cost, with their gradient and information added to `derivatives`.
    fn white_noise(&self, theta: &[f64], mut derivatives: Option<(&mut [f64], &mut [f64])>) -> f64 {
        if self.mode != CostMode::Pem {
            return 0.0;
        }
        let layout = &self.ctx.setup.noise;
        let nt = theta.len();
        let mut cost = 0.0;
        for (a, p) in layout.parameters.iter().enumerate() {
            let Some(w) = p.white else { continue };
            let i = layout.first + a;
            let (c, g, h) = w.cost(theta[i]);
            cost += c;
            if let Some((grad, info)) = derivatives.as_mut() {
                grad[i] += g;
                info[i * nt + i] += h;
            }
        }
        cost
    }

    /// Whether `R_i` are valid (after a successful relaxation).
    pub fn is_relaxed(&self) -> bool {
        self.relaxed
    }

    /// The smoother's error at θ, if it fails there.
    pub fn check_at(&mut self, theta: &[f64]) -> Result<(), EstimateError> {
        self.run_at(theta)?;
        Ok(())
    }

    /// Re-estimates `R_i` (Eq. 11) at θ. `false` if the smoother failed or some `R_i` is
    /// singular.
    fn relax_at(&mut self, theta: &[f64]) -> bool {
        self.relaxed = false;
        self.derivatives = None;
        if !self.ensure_base(theta) {
            return false;
        }
        let ny = self.ctx.ny();
        for g in &mut self.groups {
            g.chol.fill(0.0);
        }
        for (k, &g) in self.group_of.iter().enumerate() {
            if g == usize::MAX {
                continue;
            }
            let grp = &mut self.groups[g];
            let m = grp.m;
            let r = &self.base.res[k * ny..k * ny + m];
            for a in 0..m {
                for b in 0..=a {
                    grp.chol[a * m + b] += r[a] * r[b];
                }
            }
        }
        for g in &mut self.groups {
            let m = g.m;
            let inv = 1.0 / g.count as f64;
            for a in 0..m {
                for b in 0..=a {
                    let v = g.chol[a * m + b] * inv;
                    g.chol[a * m + b] = v;
                    g.chol[b * m + a] = v;
                }
            }
            // A relative floor keeps R_i positive definite when a residual vanishes.
            let mean_diag = (0..m).map(|a| g.chol[a * m + a]).sum::<f64>() / m as f64;
            for a in 0..m {
                g.chol[a * m + a] += 1e-12 * mean_diag + f64::MIN_POSITIVE;
            }
            match cholesky(&mut g.chol, m) {
                Some(ld) => g.logdet = ld,
                None => return false,
            }
        }
        self.relaxed = true;
        true
    }

    /// Cost at the base snapshot.
    fn cost(&mut self) -> f64 {
        match self.mode {
            CostMode::Pem => self.base.nll,
            CostMode::Paper | CostMode::Fem => {
                if !self.relaxed {
                    return f64::NAN;
                }
                let ny = self.ctx.ny();
                let mut cost = 0.0;
                for g in &self.groups {
                    cost += 0.5 * g.count as f64 * g.logdet;
                }
                for (k, &g) in self.group_of.iter().enumerate() {
                    if g == usize::MAX {
                        continue;
                    }
                    let grp = &self.groups[g];
                    let m = grp.m;
                    let e = &mut self.scratch.e[..m];
                    e.copy_from_slice(&self.base.res[k * ny..k * ny + m]);
                    solve_lower(&grp.chol, m, e, 1);
                    cost += 0.5 * e.iter().map(|v| v * v).sum::<f64>();
                }
                cost
            }
        }
    }

    /// Cost and derivatives at θ without relaxing (for tests: at fixed `R_i`).
    #[cfg(test)]
    pub fn evaluate_fixed(&mut self, theta: &[f64], derivatives: bool) -> Evaluation {
        match self.evaluate(theta, derivatives) {
            Ok(e) => e,
            Err(never) => match never {},
        }
    }

    /// Every sensitivity at θ, for tests: `∂r_k/∂θ` (`N × ny × nθ`, the first `m_k` rows),
    /// `∂S_k/∂θ` (`N × ny² × nθ`, the first `m_k²` entries) and `∂x^s_k/∂θ` (`N × nx × nθ`).
    #[cfg(test)]
    pub fn sensitivities(&mut self, theta: &[f64]) -> Collected {
        let (n, ny, nx, nt) = (
            self.ctx.n(),
            self.ctx.ny(),
            self.ctx.setup.nx,
            self.ctx.n_theta(),
        );
        let mut c = Collected {
            ny,
            nx,
            nt,
            base: Snapshot::default(),
            observed: Vec::new(),
            dres: vec![0.0; n * ny * nt],
            dcov: vec![0.0; n * ny * ny * nt],
            dxs: vec![0.0; n * nx * nt],
        };
        self.visit_sensitivities(theta, true, &mut c)
            .expect("smoother runs at θ");
        c.base = self.base.clone();
        c.observed = (0..n)
            .map(|k| self.ctx.setup.measurements.mask(k).count_ones() as usize)
            .collect();
        c
    }

    /// Relaxes `R_i` at θ (paper, fem); for tests.
    #[cfg(test)]
    pub fn relax_now(&mut self, theta: &[f64]) -> bool {
        self.relax_at(theta)
    }
}

/// Accumulates the gradient and the information of the cost (see the module docs) sample by
/// sample, so that no sensitivity array over all samples is needed.
struct CostDerivatives<'g> {
    pem: bool,
    groups: &'g [Group],
    group_of: &'g [usize],
    base: &'g Snapshot,
    ny: usize,
    nt: usize,
    grad: Vec<f64>,
    /// Both triangles, once `gram` is flushed into it.
    info: Vec<f64>,
    /// Some `S_k` was not positive definite.
    failed: bool,
    scratch: &'g mut Scratch,
    gram: Gram,
}

impl Visit for CostDerivatives<'_> {
    fn residual(&mut self, k: usize, dres: &[f64], dcov: &[f64]) {
        let g = self.group_of[k];
        if g == usize::MAX || self.failed {
            return;
        }
        let (ny, nt) = (self.ny, self.nt);
        let m = self.groups[g].m;
        let Scratch { e, jw, chol_s, ds } = &mut *self.scratch;
        // The weight's Cholesky factor: R_i or S_k.
        let l: &[f64] = if self.pem {
            let ls = &mut chol_s[..m * m];
            ls.copy_from_slice(self.base.cov_of(k));
            if cholesky(ls, m).is_none() {
                self.failed = true;
                return;
            }
            ls
        } else {
            &self.groups[g].chol
        };
        let e = &mut e[..m];
        e.copy_from_slice(&self.base.res[k * ny..k * ny + m]);
        solve_lower(l, m, e, 1);
        let rows = if self.pem { m + m * (m + 1) / 2 } else { m };
        self.gram.reserve(rows, &mut self.info);
        // Whitened sensitivities jw = L⁻¹ J (m × nt): ∇ += jwᵀ e, H += jwᵀ jw.
        let jw = &mut jw[..m * nt];
        jw.copy_from_slice(dres);
        solve_lower(l, m, jw, nt);
        for r in 0..m {
            let row = &jw[r * nt..(r + 1) * nt];
            self.gram.push(row, 1.0);
            for (g, v) in self.grad.iter_mut().zip(row) {
                *g += v * e[r];
            }
        }
        if self.pem {
            // Whitened Ŝ_i = L⁻¹ ∂S_i L⁻ᵀ of all directions at once (dcov is m × m × nt):
            // ∂_i J += ½ tr Ŝ_i − ½ eᵀ Ŝ_i e and H_ij += ½ tr(Ŝ_i Ŝ_j) = ½ Σ_rs Ŝ_i,rs Ŝ_j,rs.
            let w = &mut ds[..m * m * nt];
            w.copy_from_slice(dcov);
            solve_lower(l, m, w, m * nt);
            // Only Ŝ_rc with c ≤ r is used below, so each row is solved for its leading part.
            for r in 0..m {
                solve_lower(l, m, &mut w[r * m * nt..(r * m + r + 1) * nt], nt);
            }
            for r in 0..m {
                for c in 0..=r {
                    let row = &w[(r * m + c) * nt..(r * m + c + 1) * nt];
                    // Ŝ is symmetric: the (c, r) entry adds the same product.
                    let (weight, scale) = if c == r {
                        (0.5, std::f64::consts::FRAC_1_SQRT_2)
                    } else {
                        (1.0, 1.0)
                    };
                    self.gram.push(row, scale);
                    let q = e[r] * e[c] * 2.0 * weight;
                    let t = if c == r { 1.0 } else { 0.0 };
                    for (g, v) in self.grad.iter_mut().zip(row) {
                        *g += 0.5 * (t - q) * v;
                    }
                }
            }
        }
    }

    fn state(&mut self, _k: usize, _dxs: &[f64]) {}
}

/// What follows the cost's derivatives in a [`MlObjective::derivatives_pass`]: the Cramér-Rao
/// bounds and the achievable σ of the states, which need the information first.
pub(super) trait AfterDerivatives {
    /// The gradient and the information (both triangles), or `None` if they failed; called once,
    /// before any [`AfterDerivatives::state`].
    fn derivatives(&mut self, derivatives: Option<(&[f64], &[f64])>);
    /// `∂x^s_k/∂θ` (`nx × nθ`) of every sample.
    fn state(&mut self, k: usize, dxs: &[f64]);
}

/// The cost's derivatives of one pass, completed when the forward pass ends (the exact engine
/// visits every residual before the first state) or, for an engine that interleaves them, at
/// the end.
struct DerivativesPass<'g, 't> {
    cost: CostDerivatives<'g>,
    /// The inputs' white-noise terms: gradient and information.
    white: (Vec<f64>, Vec<f64>),
    then: Option<&'t mut dyn AfterDerivatives>,
    done: bool,
}

impl DerivativesPass<'_, '_> {
    /// Adds the buffered information and the white-noise terms, makes the information exactly
    /// symmetric from its lower triangle, and hands both on.
    fn complete(&mut self) {
        if self.done {
            return;
        }
        self.done = true;
        let c = &mut self.cost;
        let nt = c.nt;
        c.gram.flush(&mut c.info);
        for i in 0..nt {
            for j in 0..i {
                c.info[j * nt + i] = c.info[i * nt + j];
            }
        }
        for (v, w) in c.grad.iter_mut().zip(&self.white.0) {
            *v += w;
        }
        for (v, w) in c.info.iter_mut().zip(&self.white.1) {
            *v += w;
        }
        if let Some(then) = self.then.as_mut() {
            then.derivatives((!c.failed).then_some((&c.grad, &c.info)));
        }
    }
}

impl Visit for DerivativesPass<'_, '_> {
    fn residual(&mut self, k: usize, dres: &[f64], dcov: &[f64]) {
        debug_assert!(
            !self.done,
            "a residual visited after the derivatives were completed"
        );
        self.cost.residual(k, dres, dcov);
    }

    fn forward_done(&mut self) {
        self.complete();
    }

    fn state(&mut self, k: usize, dxs: &[f64]) {
        self.complete();
        if let Some(then) = self.then.as_mut() {
            then.state(k, dxs);
        }
    }
}

/// Every sensitivity of one θ, sample-major with the direction innermost (tests).
#[cfg(test)]
pub(crate) struct Collected {
    pub ny: usize,
    pub nx: usize,
    pub nt: usize,
    /// The quantities themselves: entry `i` of an array above is `∂/∂θ_(i % nt)` of entry
    /// `i / nt` of the matching array here.
    pub base: Snapshot,
    /// `m_k` of every sample.
    pub observed: Vec<usize>,
    pub dres: Vec<f64>,
    pub dcov: Vec<f64>,
    pub dxs: Vec<f64>,
}

#[cfg(test)]
impl Visit for Collected {
    fn residual(&mut self, k: usize, dres: &[f64], dcov: &[f64]) {
        let (ny, nt) = (self.ny, self.nt);
        self.dres[k * ny * nt..k * ny * nt + dres.len()].copy_from_slice(dres);
        self.dcov[k * ny * ny * nt..k * ny * ny * nt + dcov.len()].copy_from_slice(dcov);
    }

    fn state(&mut self, k: usize, dxs: &[f64]) {
        let b = self.nx * self.nt;
        self.dxs[k * b..(k + 1) * b].copy_from_slice(dxs);
    }
}

impl<M: Model + ?Sized> Objective for MlObjective<'_, M> {
    type Error = Infallible;

    fn relax(&mut self, theta: &[f64]) -> Result<bool, Infallible> {
        if self.mode == CostMode::Pem {
            return Ok(false);
        }
        self.relax_at(theta);
        Ok(true)
    }

    fn evaluate(&mut self, theta: &[f64], derivatives: bool) -> Result<Evaluation, Infallible> {
        let nt = theta.len();
        if !self.ensure_base(theta) {
            return Ok(if derivatives {
                Evaluation::with_derivatives(f64::NAN, vec![f64::NAN; nt], vec![f64::NAN; nt * nt])
            } else {
                Evaluation::cost_only(f64::NAN)
            });
        }
        let cost = self.cost() + self.white_noise(theta, None);
        if !derivatives {
            return Ok(Evaluation::cost_only(cost));
        }
        Ok(match self.derivatives_at(theta) {
            Some((g, h)) => Evaluation::with_derivatives(cost, g, h),
            None => Evaluation::with_derivatives(cost, vec![f64::NAN; nt], vec![f64::NAN; nt * nt]),
        })
    }

    /// Every noise parameter is `η = ln σ` of a variance in `Q` or `R`.
    fn log_std_entries(&self) -> Vec<usize> {
        let noise = &self.ctx.setup.noise;
        (noise.first..noise.first + noise.parameters.len()).collect()
    }
}
