//! Exact sensitivities of the smoother with respect to θ = (x0, p) (issue #4).
//!
//! The tangent-linear recursion of the forward and backward passes. Every quantity `q` of the
//! filter gets its derivative `Dq` with respect to all `nθ = nx + np` parameters at once, stored
//! with the direction innermost (`Dq[(i, j), a] = ∂q_ij/∂θ_a`), so that each step is a handful
//! of small matrix products over `nθ` contiguous columns instead of `nθ` separate passes. The
//! prior covariance and the noise do not depend on θ, and `∂x_{0|-1}/∂θ = [I 0]`. With `e_a` the
//! unit direction of parameter `a` and `E_p = ∂p/∂θ = [0 I]`:
//!
//! Update at sample `k` (observed rows of `H = ∂g/∂x`, `G_p = ∂g/∂p`; Joseph form):
//! ```text
//! DH_a = ∂²g/∂x∂x · Dx_a + ∂²g/∂x∂p · e_a        Dν = −(H Dx + G_p E_p)
//! DS_a = DH_a P Hᵀ + H P DH_aᵀ + H DP_a Hᵀ
//! DK_a ν = (DP_a Hᵀ + P DH_aᵀ − K DS_a) S⁻¹ ν        (the gain's change is only needed times ν)
//! Dx⁺_a = Dx_a + DK_a ν + K Dν_a
//! DP⁺_a = A DP_a Aᵀ + B_a + B_aᵀ,   A = I − K H,  B_a = −K DH_a P Aᵀ
//! ```
//! The last line is exact because the Joseph form `A P Aᵀ + K R Kᵀ` is stationary in `K` at the
//! optimal gain, so `DK` drops out of `DP⁺`.
//!
//! Prediction: the RK4 map's Jacobian `[Φ Γ]` is differentiated along each direction through the
//! four stages (offsets `c_i`, weights `w_i`, `D_i = ∂x_stage/∂(x, w)`) with the model's second
//! derivatives `T^xx = ∂²f/∂x∂x`, `T^xp`, `T^ux = ∂²f/∂u∂x`, `T^up`:
//! ```text
//! δxs_i = Dx⁺ + c_i δk_{i−1}          δk_i = A_i δxs_i + C_i E_p
//! δA_i = T^xx_i δxs_i + T^xp_i E_p      δB_i = T^ux_i δxs_i + T^up_i E_p
//! δdk_i = δA_i D_i + c_i A_i δdk_{i−1} + [0 δB_i]       [DΦ DΓ] = h/6 Σ w_i δdk_i
//! Dx_{k+1} = Φ Dx⁺ + ∂x_{k+1}/∂p E_p = Dx⁺ + h/6 Σ w_i δk_i
//! DP_{k+1} = B + Bᵀ + Φ DP⁺ Φᵀ,  B = DΦ P⁺ Φᵀ + DΓ Q_u Γᵀ
//! ```
//! The stages carry `δdk_i M` rather than `δdk_i`, with `M = [P⁺ Φᵀ; Q_u Γᵀ]` (and `[P⁺; 0]`
//! for the RTS pass), since `B` and `DK^s` need `[DΦ DΓ]` only through these products. `Dx_{k+1}`
//! is summed from the stages' `δk_i`, so the base run need not store `∂x_{k+1}/∂p` (`N nx np`
//! numbers, 77 MB for a BROAD trial with `imu_9d_nav`). `Q_u` is
//! the interval's whole input variance, `σ_u² + q_k` with the extra variance `q_k` of an input
//! that was not measured ([`Noise::input_extra_var`]); `q_k` does not depend on θ, so the
//! noise parameters' own term `Γ DQ_u Γᵀ` is `Γ diag(2σ_u²) Γᵀ` along their direction, as
//! without it.
//!
//! RTS (only if asked for):
//! ```text
//! DK^s_k = (DP⁺_k Φ_kᵀ + P⁺_k DΦ_kᵀ − K^s_k DP_{k+1}) P_{k+1|k}⁻¹
//! Dx^s_k = Dx⁺_k + DK^s_k (x^s_{k+1} − x_{k+1|k}) + K^s_k (Dx^s_{k+1} − Dx_{k+1|k})
//!        = c_k + K^s_k Dx^s_{k+1}
//! ```
//! Since the base run is already smoothed, `x^s_{k+1} − x_{k+1|k}` is known in the forward
//! pass, which stores only `c_k` (`nx × nθ` per sample).
//!
//! The base quantities (`P`, `K`, `S`, `ν`, `Φ`, `Γ`, `K^s`, …) are read from the [`Estimate`] of
//! the run at the same θ; only the RK4 stages and the output Jacobians are evaluated again.
//! Wrapping angle residuals does not change their derivatives.
//!
//! The recursion is linear in the directions, so [`run_split`] carries half of them on each of
//! two threads and joins their blocks.
//!
//! Memory: the forward pass alone keeps `O(nθ nx²)` numbers; with the backward pass it stores
//! `N nx nθ` numbers (17 MB for 10 min at 100 Hz with the ski model).

mod prediction;
mod split;

use telemark_models::{Model, Point};

#[cfg(doc)]
use super::Noise;
use super::linalg::{self, mul, mul_add};
use super::{Estimate, Problem, SmootherError, all_finite, noise_classes};

pub(crate) use split::{SPLIT_MIN_DIRECTIONS, run_split};

/// Receives the sensitivities of [`Tangent::run`], sample by sample.
pub(crate) trait TangentVisitor {
    /// Forward pass, samples with observations in increasing order: `∂ν_k/∂θ` (`m_k × nθ`) and
    /// `∂S_k/∂θ` (`m_k × m_k × nθ`).
    fn innovation(&mut self, k: usize, dnu: &[f64], ds: &[f64]);
    /// The forward pass has ended: every innovation has been visited.
    fn forward_done(&mut self) {}
    /// Backward pass, every sample in decreasing order: `∂x^s_k/∂θ` (`nx × nθ`) and the
    /// derivative of the smoothed residual `z_k − ŷ^s_k` on the observed rows (`m_k × nθ`).
    fn smoothed(&mut self, k: usize, dxs: &[f64], dres: &[f64]);
}

/// Workspace of the tangent-linear smoother; reused runs with the same sizes do not allocate.
#[derive(Debug, Clone, Default)]
pub(crate) struct Tangent {
    nx: usize,
    nu: usize,
    np: usize,
    ny: usize,
    nt: usize,
    cols: Columns,
    var_u: Vec<f64>,
    /// `Q_u` of one interval (`var_u` of its class plus its extra variance).
    var_k: Vec<f64>,
    var_y: Vec<f64>,
    // Model evaluations.
    f: Vec<f64>,
    fx: Vec<f64>,
    fu: Vec<f64>,
    fp: Vec<f64>,
    txx: Vec<f64>,
    txp: Vec<f64>,
    tux: Vec<f64>,
    tup: Vec<f64>,
    gx: Vec<f64>,
    gp: Vec<f64>,
    tgxx: Vec<f64>,
    tgxp: Vec<f64>,
    // Tangent state: Dx_{k|k-1}, DP_{k|k-1}, Dx⁺, DP⁺.
    dxp: Vec<f64>,
    dpp: Vec<f64>,
    dxf: Vec<f64>,
    dpf: Vec<f64>,
    // Update scratch.
    rows: Vec<usize>,
    h: Vec<f64>,
    hp: Vec<f64>,
    chol: Vec<f64>,
    dnu: Vec<f64>,
    dh: Vec<f64>,
    v: Vec<f64>,
    w: Vec<f64>,
    ds: Vec<f64>,
    white: Vec<f64>,
    /// Cholesky factor of a predicted covariance.
    chol_p: Vec<f64>,
    /// A predicted or filtered covariance, whole (the estimate stores it packed).
    p_whole: Vec<f64>,
    /// The RTS gain `K^s_k` ([`Estimate::smoother_gain_into`]) and its scratch.
    smoother_gain: Vec<f64>,
    gain_work: Vec<f64>,
    dsw: Vec<f64>,
    xks: Vec<f64>,
    a: Vec<f64>,
    ap: Vec<f64>,
    kdh: Vec<f64>,
    b: Vec<f64>,
    z: Vec<f64>,
    tmp: Vec<f64>,
    // RK4 scratch (base stage quantities and their tangents).
    xs: Vec<f64>,
    us: Vec<f64>,
    kprev: Vec<f64>,
    d: Vec<f64>,
    /// The projection `M` of the Jacobian tangents (`nq × nc`) and `(D M)ᵀ`, `M_uᵀ`.
    proj: Vec<f64>,
    dmt: Vec<f64>,
    mut_: Vec<f64>,
    dk_base: Vec<f64>,
    dk_base_prev: Vec<f64>,
    dxs: Vec<f64>,
    dkv: Vec<f64>,
    dkv_prev: Vec<f64>,
    /// `Dx_{k+1} = Dx⁺ + h/6 Σ w_i δk_i`, summed over the stages.
    dx_next: Vec<f64>,
    dfx: Vec<f64>,
    dfu: Vec<f64>,
    ddk: Vec<f64>,
    ddk_prev: Vec<f64>,
    /// `[DΦ DΓ] M`, `nx × nc × nθ`.
    dj: Vec<f64>,
    nc: usize,
    // Backward pass.
    /// `c_k = Dx⁺_k + DK^s_k (x^s_{k+1} − x_{k+1|k}) − K^s_k Dx_{k+1|k}` (`N × nx × nθ`), so
    /// that the backward pass is `Dx^s_k = c_k + K^s_k Dx^s_{k+1}`.
    stored: Vec<f64>,
    dxs_next: Vec<f64>,
    dxs_k: Vec<f64>,
    dres: Vec<f64>,
}

/// `block[r, nx + l] += src[r, l]`: adds a derivative with respect to the parameters (`rows × np`,
/// row-major) to the parameter columns of a `rows × nθ` direction block, i.e. `src · E_p`.
fn add_parameter_columns(block: &mut [f64], src: &[f64], cols: &Columns) {
    let nt = cols.width;
    let rows = block.len() / nt;
    if rows == 0 || src.is_empty() {
        return;
    }
    let np = src.len() / rows;
    // The parameter directions nx..nx + np that this block holds.
    let (lo, hi) = (cols.nx.max(cols.first), (cols.nx + np).min(cols.first + nt));
    if lo >= hi {
        return;
    }
    let (b0, s0) = (lo - cols.first, lo - cols.nx);
    for (row, s) in block.chunks_exact_mut(nt).zip(src.chunks_exact(np)) {
        for (b, v) in row[b0..b0 + hi - lo].iter_mut().zip(&s[s0..s0 + hi - lo]) {
            *b += v;
        }
    }
}

/// The directions of θ a [`Tangent`] carries: `width` of them from `first`, so that two
/// workspaces can each carry half (see [`run_split`]).
#[derive(Debug, Clone, Copy, Default)]
struct Columns {
    nx: usize,
    first: usize,
    width: usize,
}

impl Columns {
    /// The local column of direction `a`, if this workspace carries it.
    fn local(&self, a: usize) -> Option<usize> {
        (a >= self.first && a < self.first + self.width).then(|| a - self.first)
    }
}

/// `d[(i, j), a] += w · v_i v_j` for the column `v` = column `col` of the `nx × cols` matrix
/// `mat`: a direction's change of a covariance by a rank-one term such as `K DR Kᵀ`.
#[allow(clippy::too_many_arguments)]
fn add_rank_one(
    d: &mut [f64],
    mat: &[f64],
    cols: usize,
    col: usize,
    w: f64,
    nx: usize,
    nt: usize,
    a: usize,
) {
    for i in 0..nx {
        let wi = w * mat[i * cols + col];
        for j in 0..nx {
            d[(i * nx + j) * nt + a] += wi * mat[j * cols + col];
        }
    }
}

/// `out[(i, j), a] = Σ_lm A_il D[(l, m), a] A_jm`: the congruence `A D_a Aᵀ` of every direction
/// (`z` is `nx × nx × nt` scratch).
fn congruence(a: &[f64], d: &[f64], out: &mut [f64], z: &mut [f64], nx: usize, nt: usize) {
    mul(a, d, z, nx, nx, nx * nt);
    for i in 0..nx {
        let r = i * nx * nt..(i + 1) * nx * nt;
        mul(a, &z[r.clone()], &mut out[r], nx, nx, nt);
    }
}

/// `out[(i, j), a] += b[(i, j), a] + b[(j, i), a]`, then symmetrised in `(i, j)`.
fn add_symmetric_part(out: &mut [f64], b: &[f64], n: usize, nt: usize) {
    for i in 0..n {
        for j in 0..=i {
            for a in 0..nt {
                let ij = (i * n + j) * nt + a;
                let ji = (j * n + i) * nt + a;
                let s = 0.5 * (out[ij] + out[ji]) + b[ij] + b[ji];
                out[ij] = s;
                out[ji] = s;
            }
        }
    }
}

impl Tangent {
    fn resize<M: Model + ?Sized>(
        &mut self,
        model: &M,
        n: usize,
        classes: usize,
        columns: std::ops::Range<usize>,
        backward: bool,
    ) {
        let (nx, nu, np, ny) = (model.nx(), model.nu(), model.np(), model.ny());
        let nt = columns.len();
        self.cols = Columns {
            nx,
            first: columns.start,
            width: nt,
        };
        let nq = nx + nu;
        (self.nx, self.nu, self.np, self.ny, self.nt) = (nx, nu, np, ny, nt);
        self.rows.resize(ny, 0);
        for (v, len) in [
            (&mut self.var_u, classes * nu),
            (&mut self.var_k, nu),
            (&mut self.var_y, classes * ny),
            (&mut self.f, nx),
            (&mut self.fx, nx * nx),
            (&mut self.fu, nx * nu),
            (&mut self.fp, nx * np),
            (&mut self.txx, nx * nx * nx),
            (&mut self.txp, nx * nx * np),
            (&mut self.tux, nx * nu * nx),
            (&mut self.tup, nx * nu * np),
            (&mut self.gx, ny * nx),
            (&mut self.gp, ny * np),
            (&mut self.tgxx, ny * nx * nx),
            (&mut self.tgxp, ny * nx * np),
            (&mut self.dxp, nx * nt),
            (&mut self.dpp, nx * nx * nt),
            (&mut self.dxf, nx * nt),
            (&mut self.dpf, nx * nx * nt),
            (&mut self.h, ny * nx),
            (&mut self.hp, ny * nx),
            (&mut self.chol, ny * ny),
            (&mut self.dnu, ny * nt),
            (&mut self.dh, ny * nx * nt),
            (&mut self.v, nx * ny * nt),
            (&mut self.w, ny * ny * nt),
            (&mut self.ds, ny * ny * nt),
            (&mut self.white, ny.max(nx)),
            (&mut self.chol_p, nx * nx),
            (&mut self.p_whole, nx * nx),
            (&mut self.smoother_gain, nx * nx),
            (&mut self.gain_work, nx * nx),
            (&mut self.dsw, ny * nt),
            (&mut self.xks, nx * nx * nt),
            (&mut self.a, nx * nx),
            (&mut self.ap, nx * nx),
            (&mut self.kdh, nx * nx * nt),
            (&mut self.b, nx * nx * nt),
            (&mut self.z, nx * nx * nt),
            (&mut self.tmp, nx * nt),
            (&mut self.xs, nx),
            (&mut self.us, nu),
            (&mut self.kprev, nx),
            (&mut self.d, nx * nq),
            (&mut self.proj, nq * 2 * nx),
            (&mut self.dmt, 2 * nx * nx),
            (&mut self.mut_, 2 * nx * nu),
            (&mut self.dk_base, nx * nq),
            (&mut self.dk_base_prev, nx * nq),
            (&mut self.dxs, nx * nt),
            (&mut self.dkv, nx * nt),
            (&mut self.dkv_prev, nx * nt),
            (&mut self.dx_next, nx * nt),
            (&mut self.dfx, nx * nx * nt),
            (&mut self.dfu, nx * nu * nt),
            (&mut self.ddk, nx * 2 * nx * nt),
            (&mut self.ddk_prev, nx * 2 * nx * nt),
            (&mut self.dj, nx * 2 * nx * nt),
            (&mut self.dxs_next, nx * nt),
            (&mut self.dxs_k, nx * nt),
            (&mut self.dres, ny * nt),
        ] {
            v.resize(len, 0.0);
        }
        let stored = if backward { n * nx * nt } else { 0 };
        self.stored.resize(stored, 0.0);
        self.stored.shrink_to(stored);
    }

    /// Runs the tangent-linear forward pass (and, with `backward`, the RTS pass) at the θ of
    /// `est`, which must be the [`super::Smoother`] result of `pr`.
    pub(crate) fn run<M: Model + ?Sized>(
        &mut self,
        model: &M,
        pr: &Problem,
        est: &Estimate,
        backward: bool,
        visit: &mut dyn TangentVisitor,
    ) -> Result<(), SmootherError> {
        self.run_columns(model, pr, est, backward, 0..directions(model, pr), visit)
    }

    /// As [`Self::run`], along the directions `columns` of θ only: the visited blocks have
    /// `columns.len()` columns.
    fn run_columns<M: Model + ?Sized>(
        &mut self,
        model: &M,
        pr: &Problem,
        est: &Estimate,
        backward: bool,
        columns: std::ops::Range<usize>,
        visit: &mut dyn TangentVisitor,
    ) -> Result<(), SmootherError> {
        let n = est.len();
        let classes = noise_classes(model, pr.noise);
        self.resize(model, n, classes, columns, backward);
        let (nx, nu, nt) = (self.nx, self.nu, self.nt);
        let cols = self.cols;
        for (v, s) in self.var_u.iter_mut().zip(&pr.noise.input_std) {
            *v = s * s;
        }
        for (v, s) in self.var_y.iter_mut().zip(&pr.noise.output_std) {
            *v = s * s;
        }
        self.dxp.fill(0.0);
        for i in 0..nx {
            if let Some(c) = cols.local(i) {
                self.dxp[i * nt + c] = 1.0;
            }
        }
        self.dpp.fill(0.0);
        for k in 0..n {
            let t = pr.t[k];
            self.update(model, pr, est, k, visit)?;
            if backward {
                // c_k = Dx⁺_k, completed by the prediction for k < N − 1.
                self.stored[k * nx * nt..(k + 1) * nx * nt].copy_from_slice(&self.dxf);
            }
            if k + 1 == n {
                break;
            }
            let h = pr.t[k + 1] - t;
            let u0 = &pr.u[k * nu..(k + 1) * nu];
            let u1 = &pr.u[(k + 1) * nu..(k + 2) * nu];
            let class = pr.noise.class_of(k);
            self.project(est, k, pr.noise, backward);
            self.stage_tangents(model, est.x_filtered(k), u0, u1, pr, h)
                .map_err(|what| SmootherError::NonFinite { what, k, t })?;
            self.predict(est, k, class, pr.noise_directions, backward);
        }
        visit.forward_done();
        if backward {
            self.backward(model, pr, est, visit)?;
        }
        Ok(())
    }

    /// Update at sample `k`: `Dx⁺`, `DP⁺` from `Dx`, `DP`; visits `Dν`, `DS`.
    fn update<M: Model + ?Sized>(
        &mut self,
        model: &M,
        pr: &Problem,
        est: &Estimate,
        k: usize,
        visit: &mut dyn TangentVisitor,
    ) -> Result<(), SmootherError> {
        let (nx, nu, np, ny, nt) = (self.nx, self.nu, self.np, self.ny, self.nt);
        let cols = self.cols;
        let mask = est.observed(k);
        let m = mask.count_ones() as usize;
        if m == 0 {
            self.dxf.copy_from_slice(&self.dxp);
            self.dpf.copy_from_slice(&self.dpp);
            return Ok(());
        }
        let at = Point {
            x: est.x_predicted(k),
            u: &pr.u[k * nu..(k + 1) * nu],
            p: pr.p,
            c: pr.c,
        };
        model.dgdx(&at, &mut self.gx);
        model.dgdp(&at, &mut self.gp);
        model.d2gdxdx(&at, &mut self.tgxx);
        model.d2gdxdp(&at, &mut self.tgxp);
        for (r, i) in (0..ny).filter(|i| mask >> i & 1 == 1).enumerate() {
            self.rows[r] = i;
            self.h[r * nx..(r + 1) * nx].copy_from_slice(&self.gx[i * nx..(i + 1) * nx]);
        }
        let rows = &self.rows[..m];
        let h = &self.h[..m * nx];
        est.p_predicted(k, &mut self.p_whole);
        let p = &self.p_whole;
        let gain = est.gain(k);
        let nu_k = est.innovation(k);
        // Dν = −(H Dx + G_p E_p)
        let dnu = &mut self.dnu[..m * nt];
        mul(h, &self.dxp, dnu, m, nx, nt);
        for (r, &i) in rows.iter().enumerate() {
            add_parameter_columns(
                &mut dnu[r * nt..(r + 1) * nt],
                &self.gp[i * np..(i + 1) * np],
                &cols,
            );
        }
        for v in dnu.iter_mut() {
            *v = -*v;
        }
        // DH[r] = T^gxx[i_r] Dx + T^gxp[i_r] E_p
        let dh = &mut self.dh[..m * nx * nt];
        for (r, &i) in rows.iter().enumerate() {
            let out = &mut dh[r * nx * nt..(r + 1) * nx * nt];
            mul(
                &self.tgxx[i * nx * nx..(i + 1) * nx * nx],
                &self.dxp,
                out,
                nx,
                nx,
                nt,
            );
            add_parameter_columns(out, &self.tgxp[i * nx * np..(i + 1) * nx * np], &cols);
        }
        // V[i] = H DP[i] (nx × m × nθ), DS = H V + W + Wᵀ with W[r] = H P DH[r].
        let v = &mut self.v[..nx * m * nt];
        for i in 0..nx {
            mul(
                h,
                &self.dpp[i * nx * nt..(i + 1) * nx * nt],
                &mut v[i * m * nt..(i + 1) * m * nt],
                m,
                nx,
                nt,
            );
        }
        let hp = &mut self.hp[..m * nx];
        mul(h, p, hp, m, nx, nx);
        let w = &mut self.w[..m * m * nt];
        for r in 0..m {
            mul(
                hp,
                &dh[r * nx * nt..(r + 1) * nx * nt],
                &mut w[r * m * nt..(r + 1) * m * nt],
                m,
                nx,
                nt,
            );
        }
        let ds = &mut self.ds[..m * m * nt];
        mul(h, v, ds, m, nx, m * nt);
        for r in 0..m {
            for s in 0..m {
                let d = &mut ds[(r * m + s) * nt..(r * m + s + 1) * nt];
                let wrs = &w[(r * m + s) * nt..(r * m + s + 1) * nt];
                let wsr = &w[(s * m + r) * nt..(s * m + r + 1) * nt];
                for ((d, x), y) in d.iter_mut().zip(wrs).zip(wsr) {
                    *d += x + y;
                }
            }
        }
        // DR: the measurement variances σ² = e^{2η} of the observed rows, ∂σ²/∂η = 2σ².
        let class = pr.noise.class_of(k);
        let noise_rows = pr
            .noise_directions
            .map(|d| &d.output[class * ny..(class + 1) * ny]);
        let noise0 = nx + np;
        if let Some(dirs) = noise_rows {
            for (r, &i) in rows.iter().enumerate() {
                if let Some(c) = dirs[i].and_then(|a| cols.local(noise0 + a)) {
                    ds[(r * m + r) * nt + c] += 2.0 * self.var_y[class * ny + i];
                }
            }
        }
        if !(all_finite(dnu) && all_finite(ds)) {
            return Err(SmootherError::NonFinite {
                what: "output second derivatives at the predicted state, or their sensitivities",
                k,
                t: pr.t[k],
            });
        }
        visit.innovation(k, dnu, ds);
        // Dx⁺ = Dx + DK ν + K Dν, where only DK ν is needed:
        // DK ν = (DP Hᵀ + P DHᵀ − K DS) S⁻¹ν = V w + P (DHᵀ w) − K (DS w), w = S⁻¹ ν.
        let chol = &mut self.chol[..m * m];
        chol.copy_from_slice(est.innovation_cov(k));
        linalg::cholesky(chol, m).ok_or(SmootherError::NotPositiveDefinite {
            what: "innovation covariance",
            k,
            t: pr.t[k],
        })?;
        let wv = &mut self.white[..m];
        wv.copy_from_slice(nu_k);
        linalg::chol_solve(chol, m, wv, 1);
        self.dxf.copy_from_slice(&self.dxp);
        let dht_w = &mut self.tmp;
        dht_w.fill(0.0);
        let ds_w = &mut self.dsw[..m * nt];
        ds_w.fill(0.0);
        for (s, ws) in wv.iter().enumerate() {
            for i in 0..nx {
                let vi = &v[(i * m + s) * nt..(i * m + s + 1) * nt];
                for (x, y) in self.dxf[i * nt..(i + 1) * nt].iter_mut().zip(vi) {
                    *x += ws * y;
                }
                let dhs = &dh[(s * nx + i) * nt..(s * nx + i + 1) * nt];
                for (x, y) in dht_w[i * nt..(i + 1) * nt].iter_mut().zip(dhs) {
                    *x += ws * y;
                }
            }
            for r in 0..m {
                let dsr = &ds[(r * m + s) * nt..(r * m + s + 1) * nt];
                for (x, y) in ds_w[r * nt..(r + 1) * nt].iter_mut().zip(dsr) {
                    *x += ws * y;
                }
            }
        }
        mul_add(p, dht_w, &mut self.dxf, nx, nx, nt, 1.0);
        mul_add(gain, ds_w, &mut self.dxf, nx, m, nt, -1.0);
        mul_add(gain, dnu, &mut self.dxf, nx, m, nt, 1.0);
        // The Joseph form is stationary in K at the optimal gain, so DK drops out of DP⁺:
        // DP⁺ = A DP Aᵀ + B + Bᵀ, B = −K DH P Aᵀ, A = I − K H.
        let a_mat = &mut self.a;
        mul(gain, h, a_mat, nx, m, nx);
        for (idx, val) in a_mat.iter_mut().enumerate() {
            *val = if idx % (nx + 1) == 0 {
                1.0 - *val
            } else {
                -*val
            };
        }
        // B[i] = −(A P) (K DH)[i], as P Aᵀ = (A P)ᵀ; `ap` holds −A P.
        mul(gain, dh, &mut self.kdh, nx, m, nx * nt);
        mul(a_mat, p, &mut self.ap, nx, nx, nx);
        for v in &mut self.ap {
            *v = -*v;
        }
        for i in 0..nx {
            let r = i * nx * nt..(i + 1) * nx * nt;
            mul(&self.ap, &self.kdh[r.clone()], &mut self.b[r], nx, nx, nt);
        }
        congruence(&self.a, &self.dpp, &mut self.dpf, &mut self.z, nx, nt);
        add_symmetric_part(&mut self.dpf, &self.b, nx, nt);
        // + K DR Kᵀ, the Joseph form's measurement-noise term.
        if let Some(dirs) = noise_rows {
            for (r, &i) in rows.iter().enumerate() {
                if let Some(c) = dirs[i].and_then(|a| cols.local(noise0 + a)) {
                    let dr = 2.0 * self.var_y[class * ny + i];
                    add_rank_one(&mut self.dpf, gain, m, r, dr, nx, nt, c);
                }
            }
        }
        Ok(())
    }

    /// RTS tangent pass from the stored `Dx⁺`, `DK^s`.
    fn backward<M: Model + ?Sized>(
        &mut self,
        model: &M,
        pr: &Problem,
        est: &Estimate,
        visit: &mut dyn TangentVisitor,
    ) -> Result<(), SmootherError> {
        let (nx, nu, np, ny, nt) = (self.nx, self.nu, self.np, self.ny, self.nt);
        let cols = self.cols;
        let n = est.len();
        let blk = nx * nt;
        for k in (0..n).rev() {
            self.dxs_k
                .copy_from_slice(&self.stored[k * blk..(k + 1) * blk]);
            if k + 1 < n {
                est.p_predicted_cholesky(k + 1, &mut self.chol_p);
                est.smoother_gain_into(
                    k,
                    &self.chol_p,
                    &mut self.gain_work,
                    &mut self.smoother_gain,
                );
                mul_add(
                    &self.smoother_gain,
                    &self.dxs_next,
                    &mut self.dxs_k,
                    nx,
                    nx,
                    nt,
                    1.0,
                );
            }
            let mask = est.observed(k);
            let m = mask.count_ones() as usize;
            if m > 0 {
                let at = Point {
                    x: est.x_smoothed(k),
                    u: &pr.u[k * nu..(k + 1) * nu],
                    p: pr.p,
                    c: pr.c,
                };
                model.dgdx(&at, &mut self.gx);
                model.dgdp(&at, &mut self.gp);
                if !(all_finite(&self.gx) && all_finite(&self.gp)) {
                    return Err(SmootherError::NonFinite {
                        what: "output Jacobian at the smoothed state",
                        k,
                        t: pr.t[k],
                    });
                }
                for (r, i) in (0..ny).filter(|i| mask >> i & 1 == 1).enumerate() {
                    let out = &mut self.dres[r * nt..(r + 1) * nt];
                    mul(&self.gx[i * nx..(i + 1) * nx], &self.dxs_k, out, 1, nx, nt);
                    add_parameter_columns(out, &self.gp[i * np..(i + 1) * np], &cols);
                    for v in out.iter_mut() {
                        *v = -*v;
                    }
                }
            }
            visit.smoothed(k, &self.dxs_k, &self.dres[..m * nt]);
            std::mem::swap(&mut self.dxs_next, &mut self.dxs_k);
        }
        Ok(())
    }
}

/// The number of directions of θ: initial states, parameters, noise parameters.
fn directions<M: Model + ?Sized>(model: &M, pr: &Problem) -> usize {
    model.nx() + model.np() + pr.noise_directions.map_or(0, |d| d.count)
}
