//! The prediction step of the tangent recursion, from sample `k` to `k + 1`: the RK4 map's
//! Jacobian `[Φ Γ]` differentiated through the four stages, and from it `Dx_{k+1}`, `DP_{k+1}`
//! and the smoother gain's tangent. Apart from the update, with which it shares only the
//! workspace and the column kernels.

use telemark_models::{DynamicsOutputs, Model, Point, SecondOutputs};

use super::{Tangent, add_parameter_columns, add_rank_one, add_symmetric_part, congruence};
use crate::smoother::linalg::{self, mul, mul_add};
use crate::smoother::rk4::stage_input;
use crate::smoother::{Estimate, Noise, NoiseDirections, Problem, all_finite};

const OFFSET: [f64; 4] = [0.0, 0.5, 0.5, 1.0];
const WEIGHT: [f64; 4] = [1.0, 2.0, 2.0, 1.0];

impl Tangent {
    /// The products of `[DΦ DΓ]` the covariance recursion needs, so that the stage tangents
    /// carry `nc` columns instead of `nx + nu`: `M = [P⁺ Φᵀ; Q_u Γᵀ]` (then
    /// `[DΦ DΓ] M = DΦ P⁺ Φᵀ + DΓ Q_u Γᵀ`), with the backward pass also `[P⁺; 0]` (for `DΦ P⁺`).
    pub(super) fn project(&mut self, est: &Estimate, k: usize, noise: &Noise, backward: bool) {
        let (nx, nu) = (self.nx, self.nu);
        let nc = if backward { 2 * nx } else { nx };
        self.nc = nc;
        let phi = est.phi(k);
        let gamma = est.gamma(k);
        est.p_filtered(k, &mut self.p_whole);
        let pf = &self.p_whole;
        // P⁺ Φᵀ = (Φ P⁺)ᵀ
        mul(phi, pf, &mut self.ap, nx, nx, nx);
        let m = &mut self.proj[..(nx + nu) * nc];
        m.fill(0.0);
        for l in 0..nx {
            for j in 0..nx {
                m[l * nc + j] = self.ap[j * nx + l];
            }
            if backward {
                m[l * nc + nx..(l + 1) * nc].copy_from_slice(&pf[l * nx..(l + 1) * nx]);
            }
        }
        // Q_u of the interval, with its extra variance (constant in θ, so only here).
        noise.interval_input_var(&self.var_u, k, &mut self.var_k);
        for l in 0..nu {
            for j in 0..nx {
                m[(nx + l) * nc + j] = self.var_k[l] * gamma[j * nu + l];
            }
        }
        // M_uᵀ
        linalg::transpose(&m[nx * nc..], &mut self.mut_[..nc * nu], nu, nc);
    }

    /// `[DΦ DΓ] M` of the interval from `x` (the filtered state) along `(Dx⁺, E_p)`, into `dj`
    /// (see [`Self::project`]), through the stages: `δdk_i M = δA_i (D_i M) + c_i A_i (δdk_{i−1}
    /// M) + δB_i M_u`; and `Dx_{k+1} = Dx⁺ + h/6 Σ w_i δk_i` into `dx_next`, which
    /// [`Self::predict`] takes over.
    pub(super) fn stage_tangents<M: Model + ?Sized>(
        &mut self,
        model: &M,
        x: &[f64],
        u0: &[f64],
        u1: &[f64],
        pr: &Problem,
        h: f64,
    ) -> Result<(), &'static str> {
        let (nx, nu, nt) = (self.nx, self.nu, self.nt);
        let cols = self.cols;
        let nq = nx + nu;
        self.dj.fill(0.0);
        self.dx_next.fill(0.0);
        let inputs = model.inputs();
        for stage in 0..4 {
            let c = OFFSET[stage] * h;
            // Base stage point and D = ∂xs/∂(x, w) = [I 0] + c dk_{i−1}.
            self.d.fill(0.0);
            if stage == 0 {
                self.xs.copy_from_slice(x);
            } else {
                for ((xs, x), kp) in self.xs.iter_mut().zip(x).zip(&self.kprev) {
                    *xs = x + c * kp;
                }
                for (d, k) in self.d.iter_mut().zip(&self.dk_base_prev) {
                    *d = c * k;
                }
            }
            for i in 0..nx {
                self.d[i * nq + i] += 1.0;
            }
            for j in 0..nu {
                self.us[j] = stage_input(u0[j], u1[j], stage, inputs[j].sampled);
            }
            let at = Point {
                x: &self.xs,
                u: &self.us,
                p: pr.p,
                c: pr.c,
            };
            model.dynamics_second(
                &at,
                DynamicsOutputs {
                    f: &mut self.f,
                    dfdx: &mut self.fx,
                    dfdu: &mut self.fu,
                    dfdp: &mut self.fp,
                },
                SecondOutputs {
                    d2fdxdx: &mut self.txx,
                    d2fdxdp: &mut self.txp,
                    d2fdudx: &mut self.tux,
                    d2fdudp: &mut self.tup,
                },
            );
            // δxs = Dx⁺ + c δk_{i−1}
            self.dxs.copy_from_slice(&self.dxf);
            if stage > 0 {
                for (d, k) in self.dxs.iter_mut().zip(&self.dkv_prev) {
                    *d += c * k;
                }
            }
            // δk = A δxs + C E_p
            mul(&self.fx, &self.dxs, &mut self.dkv, nx, nx, nt);
            add_parameter_columns(&mut self.dkv, &self.fp, &cols);
            let wgt = WEIGHT[stage];
            for (s, d) in self.dx_next.iter_mut().zip(&self.dkv) {
                *s += wgt * d;
            }
            // δA = T^xx δxs + T^xp E_p, δB = T^ux δxs + T^up E_p
            mul(&self.txx, &self.dxs, &mut self.dfx, nx * nx, nx, nt);
            mul(&self.tux, &self.dxs, &mut self.dfu, nx * nu, nx, nt);
            add_parameter_columns(&mut self.dfx, &self.txp, &cols);
            add_parameter_columns(&mut self.dfu, &self.tup, &cols);
            // δdk M [i] = (D M)ᵀ δA[i] + M_uᵀ δB[i] (+ c A (δdk_{i−1} M))
            let nc = self.nc;
            let proj = &self.proj[..nq * nc];
            mul(&self.d, proj, &mut self.tmp[..nx * nc], nx, nq, nc);
            linalg::transpose(&self.tmp[..nx * nc], &mut self.dmt[..nc * nx], nx, nc);
            for i in 0..nx {
                let out = &mut self.ddk[i * nc * nt..(i + 1) * nc * nt];
                mul(
                    &self.dmt[..nc * nx],
                    &self.dfx[i * nx * nt..(i + 1) * nx * nt],
                    out,
                    nc,
                    nx,
                    nt,
                );
                mul_add(
                    &self.mut_[..nc * nu],
                    &self.dfu[i * nu * nt..(i + 1) * nu * nt],
                    out,
                    nc,
                    nu,
                    nt,
                    1.0,
                );
            }
            if stage > 0 {
                mul_add(
                    &self.fx,
                    &self.ddk_prev[..nx * nc * nt],
                    &mut self.ddk[..nx * nc * nt],
                    nx,
                    nx,
                    nc * nt,
                    c,
                );
            }
            for (s, d) in self.dj.iter_mut().zip(&self.ddk).take(nx * self.nc * nt) {
                *s += wgt * d;
            }
            // Base stage derivative dk = A D + [0 B] for the next stage.
            mul(&self.fx, &self.d, &mut self.dk_base, nx, nx, nq);
            for i in 0..nx {
                for j in 0..nu {
                    self.dk_base[i * nq + nx + j] += self.fu[i * nu + j];
                }
            }
            std::mem::swap(&mut self.kprev, &mut self.f);
            std::mem::swap(&mut self.dk_base_prev, &mut self.dk_base);
            std::mem::swap(&mut self.dkv_prev, &mut self.dkv);
            std::mem::swap(&mut self.ddk_prev, &mut self.ddk);
        }
        let h6 = h / 6.0;
        let dj = &mut self.dj[..nx * self.nc * nt];
        for v in dj.iter_mut() {
            *v *= h6;
        }
        for (s, x) in self.dx_next.iter_mut().zip(&self.dxf) {
            *s = x + h6 * *s;
        }
        // A non-finite model value or second derivative anywhere in the stages ends up here.
        if all_finite(dj) && all_finite(&self.dx_next) {
            Ok(())
        } else {
            Err("model second derivatives at an RK4 stage, or their sensitivities")
        }
    }

    /// Prediction from `k` to `k + 1` after [`Self::stage_tangents`] of the same interval:
    /// `Dx_{k+1}` (its stages' sum), `DP_{k+1}` (and `DK^s_k` when stored).
    pub(super) fn predict(
        &mut self,
        est: &Estimate,
        k: usize,
        class: usize,
        noise: Option<&NoiseDirections>,
        backward: bool,
    ) {
        let (nx, nu, np, nt) = (self.nx, self.nu, self.np, self.nt);
        let cols = self.cols;
        let phi = est.phi(k);
        // Dx_{k+1} = Φ Dx⁺ + ∂x_{k+1}/∂p E_p, summed in the stages.
        std::mem::swap(&mut self.dxp, &mut self.dx_next);
        // B = DΦ P⁺ Φᵀ + DΓ Q_u Γᵀ: the first nx columns of [DΦ DΓ] M.
        let nc = self.nc;
        for i in 0..nx {
            for j in 0..nx {
                let src = &self.dj[(i * nc + j) * nt..(i * nc + j + 1) * nt];
                self.b[(i * nx + j) * nt..(i * nx + j + 1) * nt].copy_from_slice(src);
            }
        }
        congruence(phi, &self.dpf, &mut self.dpp, &mut self.z, nx, nt);
        add_symmetric_part(&mut self.dpp, &self.b, nx, nt);
        // + Γ DQ_u Γᵀ, the process noise's own change: ∂σ_u²/∂η = 2σ_u².
        if let Some(dirs) = noise {
            let gamma = est.gamma(k);
            for j in 0..nu {
                if let Some(c) = dirs.input[class * nu + j].and_then(|a| cols.local(nx + np + a)) {
                    let dq = 2.0 * self.var_u[class * nu + j];
                    add_rank_one(&mut self.dpp, gamma, nu, j, dq, nx, nt, c);
                }
            }
        }
        if backward {
            self.smoother_gain_tangent(est, k);
        }
    }

    /// `DK^s_k = (DP⁺ Φᵀ + P⁺ DΦᵀ − K^s DP_{k+1}) P_{k+1|k}⁻¹`, stored for the backward pass.
    fn smoother_gain_tangent(&mut self, est: &Estimate, k: usize) {
        let (nx, nt) = (self.nx, self.nt);
        let phi = est.phi(k);
        est.p_predicted_cholesky(k + 1, &mut self.chol_p);
        est.smoother_gain_into(
            k,
            &self.chol_p,
            &mut self.gain_work,
            &mut self.smoother_gain,
        );
        let ks = &self.smoother_gain;
        let x = &mut self.xks;
        for i in 0..nx {
            let r = i * nx * nt..(i + 1) * nx * nt;
            mul(phi, &self.dpf[r.clone()], &mut x[r], nx, nx, nt);
        }
        // P⁺ DΦᵀ: entry (i, j) is (DΦ P⁺)_(j, i), the last nx columns of [DΦ DΓ] M.
        let nc = self.nc;
        for i in 0..nx {
            for j in 0..nx {
                let src = &self.dj[(j * nc + nx + i) * nt..(j * nc + nx + i + 1) * nt];
                for (x, v) in x[(i * nx + j) * nt..(i * nx + j + 1) * nt]
                    .iter_mut()
                    .zip(src)
                {
                    *x += v;
                }
            }
        }
        mul_add(ks, &self.dpp, x, nx, nx, nx * nt, -1.0);
        // DK^s_k = X P⁻¹ only multiplies e = x^s_{k+1} − x_{k+1|k} (known: the base run is
        // smoothed already), so c_k += X (P⁻¹ e) − K^s_k Dx_{k+1|k}; one solve gives P⁻¹ e.
        let pe = &mut self.white[..nx];
        for ((e, s), p) in pe
            .iter_mut()
            .zip(est.x_smoothed(k + 1))
            .zip(est.x_predicted(k + 1))
        {
            *e = s - p;
        }
        linalg::chol_solve(&self.chol_p, nx, pe, 1);
        let c = &mut self.stored[k * nx * nt..(k + 1) * nx * nt];
        for i in 0..nx {
            for (j, pj) in pe.iter().enumerate() {
                let xr = &x[(i * nx + j) * nt..(i * nx + j + 1) * nt];
                for (cv, xv) in c[i * nt..(i + 1) * nt].iter_mut().zip(xr) {
                    *cv += pj * xv;
                }
            }
        }
        mul_add(ks, &self.dxp, c, nx, nx, nt, -1.0);
    }
}
