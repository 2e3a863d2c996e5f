//! Discretised dynamics, EKF forward pass and RTS backward pass.
//!
//! # Problem
//!
//! A recording has `N` samples at strictly increasing times `t_0 < … < t_{N-1}` (not
//! necessarily uniform). At every sample the model inputs `u_k` (gyro rates) are known and an
//! arbitrary subset of the model outputs is measured ([`Measurements`]). The state prior at
//! `t_0` is `x_{0|-1} = x0`, `P_{0|-1} = diag(p0_diag)`.
//!
//! # Discretisation
//!
//! Between two samples (`h = t_{k+1} - t_k`) the model `x' = f(x, u, p, c)` is integrated with one
//! classical Runge–Kutta step. The inputs are interpolated linearly between `u_k` and `u_{k+1}`,
//! so the four stages use `u_k`, `(u_k + u_{k+1}) / 2` (twice) and `u_{k+1}`; the scheme is then
//! fourth-order accurate for inputs that vary smoothly over the interval. Process noise is a
//! white input noise `w ~ N(0, diag(σ_u²))` per sample, held constant over the interval and added
//! to the interpolated inputs at every stage. The exact Jacobians of this discrete map
//! `x_{k+1} = F_k(x_k, w, p)` are propagated through the stages by the chain rule from the
//! model's `dfdx`, `dfdu`, `dfdp`: with `A_i, B_i, C_i` these Jacobians at stage `i`, `a_i` the
//! stage offsets `0, ½, ½, 1` and `D_1 = [I 0 0]`,
//!
//! ```text
//! dk_i = A_i D_i + [0 B_i C_i],   D_{i+1} = [I 0 0] + a_{i+1} h dk_i,
//! [Φ_k Γ_k ∂x_{k+1}/∂p] = [I 0 0] + h/6 (dk_1 + 2 dk_2 + 2 dk_3 + dk_4),
//! ```
//!
//! (the passes keep only `Φ_k` and `Γ_k`; the sensitivity pass carries `∂x_{k+1}/∂p` along its
//! own stages),
//! and `Q_k = Γ_k diag(σ_u² + q_k) Γ_kᵀ`, `q_k` an extra variance where an input was not measured
//! ([`Noise::input_extra_var`]). Every model evaluation is checked for non-finite values,
//! which yield [`SmootherError::NonFinite`] naming the sample, never a silently regularised
//! result. A model that is only nearly singular stays finite: the Euler-angle model at the `f64`
//! nearest to ±90° pitch gives rates of ~1e16, which surface as
//! [`SmootherError::NotPositiveDefinite`] at best, so callers must check the distance to a
//! model's singularity themselves. The one regularisation is below any variance the data
//! determine: a predicted covariance that rounding leaves just short of positive definite (a
//! direction whose variance has decayed to zero, such as a quaternion's norm) gets 1e-12 of its
//! mean variance added to every state's ([`add_rounding_jitter`]); one indefinite beyond that is
//! still an error.
//!
//! # Filter and smoother
//!
//! At each sample the EKF updates with the observed rows of `g` and `∂g/∂x` evaluated at the
//! predicted state `x_{k|k-1}` and the input `u_k`, with `R = diag(σ_y²)` restricted to those
//! rows, using the Joseph form `P = (I − K H) P (I − K H)ᵀ + K R Kᵀ`. Residuals of outputs whose
//! unit is `"rad"` are wrapped to `(-π, π]` ([`wrap_angle`]); states are never wrapped. It then
//! predicts with `F_k` and `Φ_k`. The RTS backward pass (errata to Eqs. 8–9 of the paper) runs
//! `k = N-2, …, 0`:
//!
//! ```text
//! K^s_k = P_{k|k} Φ_kᵀ P_{k+1|k}⁻¹            (Cholesky solve, no explicit inverse)
//! x^s_k = x_{k|k} + K^s_k (x^s_{k+1} − x_{k+1|k})
//! P^s_k = P_{k|k} + K^s_k (P^s_{k+1} − P_{k+1|k}) K^s_kᵀ
//! ```
//!
//! from `x^s_{N-1} = x_{N-1|N-1}`, `P^s_{N-1} = P_{N-1|N-1}`. All covariances are symmetrised after
//! each update.
//!
//! # Performance
//!
//! [`Smoother`] owns the result storage and every scratch buffer; repeated runs with the same
//! dimensions do not allocate at all, and no run allocates inside its per-sample loops.

mod estimate;
pub(crate) mod linalg;
mod problem;
mod rk4;
pub(crate) mod tangent;
#[cfg(test)]
mod tests;

use std::f64::consts::{PI, TAU};

use telemark_models::{Model, Point};

pub use estimate::Estimate;
pub use problem::{Measurements, Noise, NoiseDirections, Problem};
use problem::{noise_classes, validate};
pub(crate) use rk4::stage_input;
use rk4::{Interval, Rk4};

/// The largest number of model outputs supported (observation masks are `u64` bit sets).
pub const MAX_OUTPUTS: usize = 64;

/// Wraps an angle (difference) to `(-π, π]`. Values already in range are returned unchanged.
pub fn wrap_angle(a: f64) -> f64 {
    if a > -PI && a <= PI {
        return a;
    }
    let r = a.rem_euclid(TAU);
    if r > PI { r - TAU } else { r }
}

/// Bit `i` set iff output `i` of the model is an angle (unit `"rad"`), whose residuals are wrapped.
pub fn angle_outputs<M: Model + ?Sized>(model: &M) -> u64 {
    model
        .outputs()
        .iter()
        .take(MAX_OUTPUTS)
        .enumerate()
        .filter(|(_, v)| v.unit == "rad")
        .fold(0, |mask, (i, _)| mask | (1 << i))
}

/// Why a smoother run failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SmootherError {
    /// Inconsistent dimensions or non-finite / invalid data in the [`Problem`].
    #[error("invalid smoother problem: {0}")]
    Invalid(String),
    /// A model evaluation produced NaN or infinity (for instance at a singularity of the model).
    /// For the discretisation of the interval `k → k+1`, `k` and `t` name its start.
    #[error("non-finite {what} at sample {k} (t = {t} s)")]
    NonFinite {
        what: &'static str,
        k: usize,
        t: f64,
    },
    /// A covariance that must be positive definite was not (numerically).
    #[error("{what} not positive definite at sample {k} (t = {t} s)")]
    NotPositiveDefinite {
        what: &'static str,
        k: usize,
        t: f64,
    },
}

fn all_finite(v: &[f64]) -> bool {
    // `x · 0` is 0 for a finite `x` and NaN otherwise: four branch-free lanes instead of a
    // test and a branch per entry (these checks run over every tangent block of every sample).
    let mut lanes = [0.0f64; 4];
    let mut chunks = v.chunks_exact(4);
    for c in &mut chunks {
        for (l, x) in lanes.iter_mut().zip(c) {
            *l += x * 0.0;
        }
    }
    let tail: f64 = chunks.remainder().iter().map(|x| x * 0.0).sum();
    (lanes.iter().sum::<f64>() + tail) == 0.0
}

/// Per-sample scratch of the filter and smoother.
#[derive(Debug, Clone, Default)]
struct Scratch {
    var_u: Vec<f64>,
    /// The input noise variances of one interval.
    var_k: Vec<f64>,
    var_y: Vec<f64>,
    dgdx: Vec<f64>,
    h: Vec<f64>,
    r: Vec<f64>,
    pht: Vec<f64>,
    hp: Vec<f64>,
    chol_s: Vec<f64>,
    /// Cholesky factor of a predicted covariance.
    chol_p: Vec<f64>,
    white: Vec<f64>,
    a: Vec<f64>,
    t1: Vec<f64>,
    t2: Vec<f64>,
    dx: Vec<f64>,
    smoother_gain: Vec<f64>,
    /// A sample's predicted, filtered and smoothed covariances, whole.
    pp: Vec<f64>,
    pf: Vec<f64>,
    ps: Vec<f64>,
}

impl Scratch {
    fn resize(&mut self, nx: usize, nu: usize, ny: usize, classes: usize) {
        for (v, len) in [
            (&mut self.var_u, classes * nu),
            (&mut self.var_k, nu),
            (&mut self.var_y, classes * ny),
            (&mut self.dgdx, ny * nx),
            (&mut self.h, ny * nx),
            (&mut self.r, ny),
            (&mut self.pht, nx * ny),
            (&mut self.hp, ny * nx),
            (&mut self.chol_s, ny * ny),
            (&mut self.chol_p, nx * nx),
            (&mut self.white, ny),
            (&mut self.a, nx * nx),
            (&mut self.t1, nx * nx.max(ny)),
            (&mut self.t2, nx * nx.max(ny)),
            (&mut self.smoother_gain, nx * nx),
            (&mut self.pp, nx * nx),
            (&mut self.pf, nx * nx),
            (&mut self.ps, nx * nx),
            (&mut self.dx, nx),
        ] {
            v.resize(len, 0.0);
        }
    }
}

/// Reusable extended RTS smoother: owns the [`Estimate`] storage and all scratch buffers, so
/// repeated runs (for instance inside an optimiser) reallocate nothing once the sizes are known.
#[derive(Debug, Clone, Default)]
pub struct Smoother {
    est: Estimate,
    rk4: Rk4,
    ws: Scratch,
}

impl Smoother {
    pub fn new() -> Self {
        Self::default()
    }

    /// Runs the EKF forward pass and the RTS backward pass. The returned estimate stays valid
    /// until the next run; on error its contents are unspecified.
    pub fn run<M: Model + ?Sized>(
        &mut self,
        model: &M,
        problem: &Problem,
    ) -> Result<&Estimate, SmootherError> {
        self.filter(model, problem)?;
        self.smooth(model, problem)
    }

    /// [`run`](Self::run) without the RTS pass: the innovations and the likelihood, which is
    /// all a cost evaluation or a sensitivity pass without the states needs, for about 86 % of
    /// the run (the RTS pass was 137 M of 999 M instructions on the bench's jump). The smoothed
    /// quantities are then not available until [`smooth`](Self::smooth).
    pub fn filter<M: Model + ?Sized>(
        &mut self,
        model: &M,
        problem: &Problem,
    ) -> Result<&Estimate, SmootherError> {
        self.est.smoothed = false;
        validate(model, problem)?;
        let (nx, nu, np, ny) = (model.nx(), model.nu(), model.np(), model.ny());
        let n = problem.t.len();
        self.est.resize(&problem.z.mask[..n], nx, nu, np, ny);
        self.est.angles = angle_outputs(model);
        self.rk4.resize(model);
        self.ws
            .resize(nx, nu, ny, noise_classes(model, problem.noise));
        for (v, s) in self.ws.var_u.iter_mut().zip(&problem.noise.input_std) {
            *v = s * s;
        }
        for (v, s) in self.ws.var_y.iter_mut().zip(&problem.noise.output_std) {
            *v = s * s;
        }
        forward(model, problem, &mut self.est, &mut self.rk4, &mut self.ws)?;
        Ok(&self.est)
    }

    /// The RTS pass after [`filter`](Self::filter) ran on the same `problem`.
    pub fn smooth<M: Model + ?Sized>(
        &mut self,
        model: &M,
        problem: &Problem,
    ) -> Result<&Estimate, SmootherError> {
        backward(model, problem, &mut self.est, &mut self.ws)?;
        self.est.smoothed = true;
        Ok(&self.est)
    }

    /// The estimate of the last [`run`](Self::run); its contents are unspecified if that run
    /// failed.
    pub fn estimate(&self) -> &Estimate {
        &self.est
    }
}

/// EKF forward pass over all samples.
fn forward<M: Model + ?Sized>(
    model: &M,
    pr: &Problem,
    est: &mut Estimate,
    rk4: &mut Rk4,
    ws: &mut Scratch,
) -> Result<(), SmootherError> {
    let (nx, nu, ny) = (est.nx, est.nu, est.ny);
    let nxx = nx * nx;
    let n = est.n;
    est.x_pred[..nx].copy_from_slice(pr.x0);
    // The covariances of the sample at hand are kept whole in `ws`, the estimate stores them
    // packed.
    ws.pp.fill(0.0);
    for i in 0..nx {
        ws.pp[i * nx + i] = pr.noise.p0_diag[i];
    }
    est.store_p_predicted(0, &ws.pp);
    for k in 0..n {
        let t = pr.t[k];
        let (rows, squares, gain_rows) = (
            est.innovation_range(k),
            est.innovation_cov_range(k),
            est.gain_range(k),
        );
        let uk = &pr.u[k * nu..(k + 1) * nu];
        let xp = &est.x_pred[k * nx..(k + 1) * nx];
        let pp = &ws.pp;
        let at = Point {
            x: xp,
            u: uk,
            p: pr.p,
            c: pr.c,
        };
        let yp = &mut est.y_pred[k * ny..(k + 1) * ny];
        model.g(&at, yp);
        if !all_finite(yp) {
            return Err(SmootherError::NonFinite {
                what: "model output at the predicted state",
                k,
                t,
            });
        }
        let mask = est.mask[k];
        let m = mask.count_ones() as usize;
        let class = pr.noise.class_of(k);
        let xf = &mut est.x_filt[k * nx..(k + 1) * nx];
        let pf = &mut ws.pf;
        if m == 0 {
            xf.copy_from_slice(xp);
            pf.copy_from_slice(pp);
            est.nll[k] = 0.0;
        } else {
            model.dgdx(&at, &mut ws.dgdx);
            // Observed rows: H (m × nx), wrapped residual ν, R.
            let zk = pr.z.values(k);
            let nu_k = &mut est.innovation[rows];
            for (r, i) in (0..ny).filter(|i| mask >> i & 1 == 1).enumerate() {
                let row = &ws.dgdx[i * nx..(i + 1) * nx];
                if !all_finite(row) {
                    return Err(SmootherError::NonFinite {
                        what: "output Jacobian at the predicted state",
                        k,
                        t,
                    });
                }
                ws.h[r * nx..(r + 1) * nx].copy_from_slice(row);
                let res = zk[i] - yp[i];
                nu_k[r] = if est.angles >> i & 1 == 1 {
                    wrap_angle(res)
                } else {
                    res
                };
                ws.r[r] = ws.var_y[class * ny + i];
            }
            let h = &ws.h[..m * nx];
            // P Hᵀ (nx × m), S = H P Hᵀ + R (m × m).
            let pht = &mut ws.pht[..nx * m];
            linalg::mul_bt(pp, h, pht, nx, nx, m);
            let s = &mut est.innovation_cov[squares];
            linalg::mul(h, pht, s, m, nx, m);
            linalg::symmetrize(s, m);
            for i in 0..m {
                s[i * m + i] += ws.r[i];
            }
            let ls = &mut ws.chol_s[..m * m];
            ls.copy_from_slice(s);
            let logdet = linalg::cholesky(ls, m).ok_or(SmootherError::NotPositiveDefinite {
                what: "innovation covariance",
                k,
                t,
            })?;
            // Kᵀ = S⁻¹ H P, K = P Hᵀ S⁻¹ (nx × m).
            let hp = &mut ws.hp[..m * nx];
            linalg::transpose(pht, hp, nx, m);
            linalg::chol_solve(ls, m, hp, nx);
            let gain = &mut est.gain[gain_rows];
            linalg::transpose(hp, gain, m, nx);
            // x_{k|k} = x_{k|k-1} + K ν
            for i in 0..nx {
                let g = &gain[i * m..(i + 1) * m];
                xf[i] = xp[i] + g.iter().zip(nu_k.iter()).map(|(a, b)| a * b).sum::<f64>();
            }
            // Joseph form: P = (I − K H) P (I − K H)ᵀ + K R Kᵀ
            linalg::mul(gain, h, &mut ws.a, nx, m, nx);
            for (i, v) in ws.a.iter_mut().enumerate() {
                *v = if i % (nx + 1) == 0 { 1.0 - *v } else { -*v };
            }
            linalg::mul(&ws.a, pp, &mut ws.t1[..nxx], nx, nx, nx);
            linalg::mul_bt(&ws.t1[..nxx], &ws.a, pf, nx, nx, nx);
            linalg::mul_adat(gain, &ws.r[..m], &mut ws.t2[..nxx], nx, m);
            for (p, q) in pf.iter_mut().zip(&ws.t2[..nxx]) {
                *p += q;
            }
            linalg::symmetrize(pf, nx);
            // ½ (νᵀ S⁻¹ ν + ln |S|)
            let white = &mut ws.white[..m];
            white.copy_from_slice(nu_k);
            linalg::solve_lower(ls, m, white);
            est.nll[k] = 0.5 * (white.iter().map(|v| v * v).sum::<f64>() + logdet);
        }
        est.store_p_filtered(k, &ws.pf);
        if k + 1 == n {
            break;
        }
        // Predict to k + 1.
        let iv = Interval {
            x: &est.x_filt[k * nx..(k + 1) * nx],
            u0: uk,
            u1: &pr.u[(k + 1) * nu..(k + 2) * nu],
            w: None,
            p: pr.p,
            c: pr.c,
            h: pr.t[k + 1] - t,
        };
        rk4.step(model, &iv)
            .map_err(|what| SmootherError::NonFinite { what, k, t })?;
        est.x_pred[(k + 1) * nx..(k + 2) * nx].copy_from_slice(rk4.x_next());
        let jac = rk4.jacobian();
        let phi = &mut est.phi[k * nxx..(k + 1) * nxx];
        let gamma = &mut est.gamma[k * nx * nu..(k + 1) * nx * nu];
        for i in 0..nx {
            let row = &jac[i * (nx + nu)..(i + 1) * (nx + nu)];
            phi[i * nx..(i + 1) * nx].copy_from_slice(&row[..nx]);
            gamma[i * nu..(i + 1) * nu].copy_from_slice(&row[nx..]);
        }
        // P_{k+1|k} = Φ P Φᵀ + Γ diag(σ_u²) Γᵀ
        let pn = &mut ws.pp;
        linalg::mul(phi, &ws.pf, &mut ws.t1[..nxx], nx, nx, nx);
        linalg::mul_bt(&ws.t1[..nxx], phi, pn, nx, nx, nx);
        pr.noise.interval_input_var(&ws.var_u, k, &mut ws.var_k);
        linalg::mul_adat(gamma, &ws.var_k, &mut ws.t2[..nxx], nx, nu);
        for (p, q) in pn.iter_mut().zip(&ws.t2[..nxx]) {
            *p += q;
        }
        linalg::symmetrize(pn, nx);
        // Factor it now for the backward pass, so that a loss of positive definiteness (e.g. after
        // passing a model singularity) is reported at the first sample where it occurs.
        let lp = &mut ws.chol_p[..nxx];
        lp.copy_from_slice(pn);
        if linalg::cholesky(lp, nx).is_none() {
            add_rounding_jitter(pn, nx);
            lp.copy_from_slice(pn);
            linalg::cholesky(lp, nx).ok_or(SmootherError::NotPositiveDefinite {
                what: "predicted covariance",
                k: k + 1,
                t: pr.t[k + 1],
            })?;
        }
        est.store_p_predicted(k + 1, &ws.pp);
    }
    Ok(())
}

/// Relative size of the variance [`add_rounding_jitter`] adds: far above the rounding of a
/// covariance's products (1e-16 of its largest entry) and far below any variance the data
/// determine.
const ROUNDING_JITTER: f64 = 1e-12;

/// Adds `ROUNDING_JITTER` times the mean variance to every state's variance of a covariance
/// that rounding has left just short of positive definite.
///
/// A state direction that neither the inputs' noise reaches nor the dynamics spread can see its
/// variance decay to zero: a quaternion's norm, contracted by its dynamics and pinned by the
/// outputs, falls to 1e-25 against 1e-9 for the attitude within seconds, so rounding decides its
/// sign. The jitter is treated as a constant, so the exact sensitivities stay those of the
/// filter that adds it.
fn add_rounding_jitter(p: &mut [f64], n: usize) {
    let mean = (0..n).map(|i| p[i * n + i]).sum::<f64>() / n as f64;
    for i in 0..n {
        p[i * n + i] += ROUNDING_JITTER * mean;
    }
}

/// RTS backward pass and smoothed outputs.
fn backward<M: Model + ?Sized>(
    model: &M,
    pr: &Problem,
    est: &mut Estimate,
    ws: &mut Scratch,
) -> Result<(), SmootherError> {
    let (nx, nu, ny) = (est.nx, est.nu, est.ny);
    let nxx = nx * nx;
    let n = est.n;
    let last = n - 1;
    est.x_smooth[last * nx..].copy_from_slice(&est.x_filt[last * nx..]);
    // `ws.ps` holds P^s_{k+1} whole, the estimate stores it packed.
    est.p_filtered(last, &mut ws.ps);
    est.store_p_smoothed(last, &ws.ps);
    for k in (0..n).rev() {
        let t = pr.t[k];
        if k < last {
            // Cholesky factor of P_{k+1|k}, which the forward pass found positive definite.
            let lp = &mut ws.chol_p[..nxx];
            est.p_predicted_cholesky(k + 1, lp);
            let ks = &mut ws.smoother_gain[..nxx];
            est.smoother_gain_into(k, lp, &mut ws.t1[..nxx], ks);
            let pf = &mut ws.pf;
            est.p_filtered(k, pf);
            let (xs_head, xs_tail) = est.x_smooth.split_at_mut((k + 1) * nx);
            let xp_next = &est.x_pred[(k + 1) * nx..(k + 2) * nx];
            for ((d, a), b) in ws.dx.iter_mut().zip(&xs_tail[..nx]).zip(xp_next) {
                *d = a - b;
            }
            let xs = &mut xs_head[k * nx..];
            for i in 0..nx {
                let row = &ks[i * nx..(i + 1) * nx];
                xs[i] = est.x_filt[k * nx + i]
                    + row.iter().zip(&ws.dx).map(|(a, b)| a * b).sum::<f64>();
            }
            // P^s_k = P_{k|k} + K^s (P^s_{k+1} − P_{k+1|k}) K^sᵀ
            let pp = &mut ws.pp;
            est.p_predicted(k + 1, pp);
            let dp = &mut ws.t2[..nxx];
            for ((d, a), b) in dp.iter_mut().zip(&ws.ps).zip(pp.iter()) {
                *d = a - b;
            }
            let tmp = &mut ws.a;
            linalg::mul(ks, dp, tmp, nx, nx, nx);
            let ps = &mut ws.ps;
            linalg::mul_bt(tmp, ks, ps, nx, nx, nx);
            for (p, f) in ps.iter_mut().zip(pf.iter()) {
                *p += f;
            }
            linalg::symmetrize(ps, nx);
            est.store_p_smoothed(k, ps);
        }
        let at = Point {
            x: &est.x_smooth[k * nx..(k + 1) * nx],
            u: &pr.u[k * nu..(k + 1) * nu],
            p: pr.p,
            c: pr.c,
        };
        let ys = &mut est.y_smooth[k * ny..(k + 1) * ny];
        model.g(&at, ys);
        if !all_finite(ys) {
            return Err(SmootherError::NonFinite {
                what: "model output at the smoothed state",
                k,
                t,
            });
        }
    }
    Ok(())
}
