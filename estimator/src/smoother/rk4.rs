//! The discretisation: one classical RK4 step of the model over an interval, with the exact
//! Jacobians of the discrete map propagated through its stages (see the smoother's module
//! documentation). Apart from the passes, which only read its result.

use telemark_models::{DynamicsOutputs, Model, Point, Sampled};

use super::{all_finite, linalg};

/// One interval of the discrete map: state at its start, inputs at both ends, optional input
/// noise `w` (zero if `None`), parameters, constants and step `h`.
#[derive(Clone, Copy)]
pub(crate) struct Interval<'a> {
    pub x: &'a [f64],
    pub u0: &'a [f64],
    pub u1: &'a [f64],
    pub w: Option<&'a [f64]>,
    pub p: &'a [f64],
    pub c: &'a [f64],
    pub h: f64,
}

/// RK4 discrete map with exact Jacobians and its scratch buffers.
///
/// After [`Rk4::step`], [`Rk4::x_next`] is `x_{k+1}` and [`Rk4::jacobian`] is the `nx × (nx + nu)`
/// row-major matrix `[Φ_k Γ_k]`. The smoother's covariances need no more; the sensitivity pass
/// carries `∂x_{k+1}/∂p` along its own stages. (Computed here too, the `np` columns were two
/// thirds of the Jacobian's work for `imu_9d`: 17 parameters, 4 states, 3 inputs.)
#[derive(Debug, Clone, Default)]
pub(crate) struct Rk4 {
    nx: usize,
    nu: usize,
    xs: Vec<f64>,
    us: Vec<f64>,
    f: Vec<f64>,
    dfdx: Vec<f64>,
    dfdu: Vec<f64>,
    dfdp: Vec<f64>,
    ksum: Vec<f64>,
    kprev: Vec<f64>,
    ds: Vec<f64>,
    dk: Vec<f64>,
    dkprev: Vec<f64>,
    jsum: Vec<f64>,
    x_next: Vec<f64>,
    pub(super) jac: Vec<f64>,
}

const STAGE_ERRORS: [&str; 4] = [
    "model dynamics or Jacobians at RK4 stage 1",
    "model dynamics or Jacobians at RK4 stage 2",
    "model dynamics or Jacobians at RK4 stage 3",
    "model dynamics or Jacobians at RK4 stage 4",
];

/// The input of RK4 stage `stage` (0-3): interpolated linearly between the interval's ends, or
/// the end's sample held over the interval if it is the mean over the interval.
pub(crate) fn stage_input(u0: f64, u1: f64, stage: usize, sampled: Sampled) -> f64 {
    match (sampled, stage) {
        (Sampled::MeanBefore, _) | (Sampled::Instant, 3) => u1,
        (Sampled::Instant, 0) => u0,
        (Sampled::Instant, _) => 0.5 * (u0 + u1),
    }
}

impl Rk4 {
    #[cfg(test)]
    pub(crate) fn new<M: Model + ?Sized>(model: &M) -> Self {
        let mut r = Self::default();
        r.resize(model);
        r
    }

    pub(super) fn resize<M: Model + ?Sized>(&mut self, model: &M) {
        let (nx, nu, np) = (model.nx(), model.nu(), model.np());
        let nz = nx + nu;
        (self.nx, self.nu) = (nx, nu);
        for (v, len) in [
            (&mut self.xs, nx),
            (&mut self.us, nu),
            (&mut self.f, nx),
            (&mut self.dfdx, nx * nx),
            (&mut self.dfdu, nx * nu),
            (&mut self.dfdp, nx * np),
            (&mut self.ksum, nx),
            (&mut self.kprev, nx),
            (&mut self.ds, nx * nz),
            (&mut self.dk, nx * nz),
            (&mut self.dkprev, nx * nz),
            (&mut self.jsum, nx * nz),
            (&mut self.x_next, nx),
            (&mut self.jac, nx * nz),
        ] {
            v.resize(len, 0.0);
        }
    }

    /// The state at the end of the last interval.
    pub(crate) fn x_next(&self) -> &[f64] {
        &self.x_next
    }

    /// `[Φ Γ]`, `nx × (nx + nu)` row-major.
    pub(crate) fn jacobian(&self) -> &[f64] {
        &self.jac
    }

    /// Sets the stage state `xs = x + a · kprev` and its derivative `ds = [I 0] + a · dkprev`
    /// (the first stage, `first`, ignores `kprev` and `dkprev`).
    fn stage_point(&mut self, x: &[f64], a: f64, first: bool) {
        let nz = self.nx + self.nu;
        self.ds.fill(0.0);
        if first {
            self.xs.copy_from_slice(x);
        } else {
            for ((xs, x), k) in self.xs.iter_mut().zip(x).zip(&self.kprev) {
                *xs = x + a * k;
            }
            for (d, k) in self.ds.iter_mut().zip(&self.dkprev) {
                *d = a * k;
            }
        }
        for i in 0..self.nx {
            self.ds[i * nz + i] += 1.0;
        }
    }

    /// Integrates one interval. On a non-finite model evaluation returns a description of the
    /// failing stage.
    pub(crate) fn step<M: Model + ?Sized>(
        &mut self,
        model: &M,
        iv: &Interval,
    ) -> Result<(), &'static str> {
        let (nx, nu) = (self.nx, self.nu);
        let nz = nx + nu;
        let h = iv.h;
        const OFFSET: [f64; 4] = [0.0, 0.5, 0.5, 1.0];
        const WEIGHT: [f64; 4] = [1.0, 2.0, 2.0, 1.0];
        self.ksum.fill(0.0);
        self.jsum.fill(0.0);
        let inputs = model.inputs();
        for stage in 0..4 {
            self.stage_point(iv.x, OFFSET[stage] * h, stage == 0);
            for j in 0..nu {
                let u = stage_input(iv.u0[j], iv.u1[j], stage, inputs[j].sampled);
                self.us[j] = u + iv.w.map_or(0.0, |w| w[j]);
            }
            let at = Point {
                x: &self.xs,
                u: &self.us,
                p: iv.p,
                c: iv.c,
            };
            model.dynamics(
                &at,
                DynamicsOutputs {
                    f: &mut self.f,
                    dfdx: &mut self.dfdx,
                    dfdu: &mut self.dfdu,
                    dfdp: &mut self.dfdp,
                },
            );
            if !(all_finite(&self.f) && all_finite(&self.dfdx) && all_finite(&self.dfdu)) {
                return Err(STAGE_ERRORS[stage]);
            }
            // dk = A · ds + [0 B]
            linalg::mul(&self.dfdx, &self.ds, &mut self.dk, nx, nx, nz);
            for i in 0..nx {
                let row = &mut self.dk[i * nz..(i + 1) * nz];
                for j in 0..nu {
                    row[nx + j] += self.dfdu[i * nu + j];
                }
            }
            let wgt = WEIGHT[stage];
            for i in 0..nx {
                self.ksum[i] += wgt * self.f[i];
            }
            for (s, d) in self.jsum.iter_mut().zip(&self.dk) {
                *s += wgt * d;
            }
            std::mem::swap(&mut self.kprev, &mut self.f);
            std::mem::swap(&mut self.dkprev, &mut self.dk);
        }
        let h6 = h / 6.0;
        for i in 0..nx {
            self.x_next[i] = iv.x[i] + h6 * self.ksum[i];
        }
        for i in 0..nx {
            for j in 0..nz {
                let e = if i == j { 1.0 } else { 0.0 };
                self.jac[i * nz + j] = e + h6 * self.jsum[i * nz + j];
            }
        }
        if !(all_finite(&self.x_next) && all_finite(&self.jac)) {
            return Err("discrete state or Jacobian (overflow)");
        }
        Ok(())
    }
}
