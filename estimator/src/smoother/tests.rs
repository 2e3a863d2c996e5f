//! Tests of the discretisation, EKF and RTS smoother on hand-written models.

use super::*;
use nalgebra::{DMatrix, DVector};
use std::ops::AddAssign;
use telemark_models::{Constant, FunctionInfo, Parameter, Sampled, StepOutputs, Variable};

// ---------------------------------------------------------------------------------------------
// Hand-written models
// ---------------------------------------------------------------------------------------------

const fn var(name: &'static str, unit: &'static str) -> Variable {
    Variable {
        name,
        unit,
        doc: "",
        observed: telemark_models::Observed::Always,
        sampled: telemark_models::Sampled::Instant,
    }
}

const fn par(name: &'static str) -> Parameter {
    Parameter {
        name,
        unit: "",
        doc: "",
        lower: -10.0,
        upper: 10.0,
        initial: 0.0,
    }
}

const fn cst(name: &'static str, default: f64) -> Constant {
    Constant {
        name,
        unit: "",
        doc: "",
        default,
    }
}

/// The part of [`Model`] a hand-written test model provides; [`W`] adapts it.
trait Hand: Sync {
    fn states(&self) -> &'static [Variable];
    fn inputs(&self) -> &'static [Variable];
    fn parameters(&self) -> &'static [Parameter];
    fn constants(&self) -> &'static [Constant];
    fn outputs(&self) -> &'static [Variable];
    fn f(&self, at: &Point, out: &mut [f64]);
    fn dfdx(&self, at: &Point, out: &mut [f64]);
    fn dfdu(&self, at: &Point, out: &mut [f64]);
    fn dfdp(&self, at: &Point, out: &mut [f64]);
    fn g(&self, at: &Point, out: &mut [f64]);
    fn dgdx(&self, at: &Point, out: &mut [f64]);
}

struct W<T>(T);

impl<T: Hand> Model for W<T> {
    fn name(&self) -> &'static str {
        "hand"
    }
    fn doc(&self) -> &'static str {
        ""
    }
    fn states(&self) -> &'static [Variable] {
        self.0.states()
    }
    fn inputs(&self) -> &'static [Variable] {
        self.0.inputs()
    }
    fn parameters(&self) -> &'static [Parameter] {
        self.0.parameters()
    }
    fn constants(&self) -> &'static [Constant] {
        self.0.constants()
    }
    fn outputs(&self) -> &'static [Variable] {
        self.0.outputs()
    }
    fn functions(&self) -> &'static [FunctionInfo] {
        &[]
    }
    fn f(&self, at: &Point, f: &mut [f64]) {
        self.0.f(at, f)
    }
    fn dfdx(&self, at: &Point, out: &mut [f64]) {
        self.0.dfdx(at, out)
    }
    fn dfdu(&self, at: &Point, out: &mut [f64]) {
        self.0.dfdu(at, out)
    }
    fn dfdp(&self, at: &Point, out: &mut [f64]) {
        self.0.dfdp(at, out)
    }
    fn g(&self, at: &Point, g: &mut [f64]) {
        self.0.g(at, g)
    }
    fn dgdx(&self, at: &Point, out: &mut [f64]) {
        self.0.dgdx(at, out)
    }
    fn dgdp(&self, _at: &Point, out: &mut [f64]) {
        out.fill(0.0)
    }
    fn d2fdxdx(&self, _at: &Point, _out: &mut [f64]) {
        unimplemented!("not used by the smoother")
    }
    fn d2fdxdp(&self, _at: &Point, _out: &mut [f64]) {
        unimplemented!("not used by the smoother")
    }
    fn d2gdxdx(&self, _at: &Point, _out: &mut [f64]) {
        unimplemented!("not used by the smoother")
    }
    fn d2fdudx(&self, _at: &Point, _out: &mut [f64]) {
        unimplemented!("not used by the smoother")
    }
    fn d2fdudp(&self, _at: &Point, _out: &mut [f64]) {
        unimplemented!("not used by the smoother")
    }
    fn d2gdxdp(&self, _at: &Point, _out: &mut [f64]) {
        unimplemented!("not used by the smoother")
    }
    fn step(&self, at: &Point, out: StepOutputs) {
        self.0.f(at, out.f);
        self.0.g(at, out.g);
        self.0.dfdx(at, out.dfdx);
        self.0.dfdu(at, out.dfdu);
        self.0.dfdp(at, out.dfdp);
        self.0.dgdx(at, out.dgdx);
        out.dgdp.fill(0.0);
    }
    fn dfdx_dx_along(&self, _at: &Point, _v: &[f64], _out: &mut [f64]) {
        unimplemented!("not used by the smoother")
    }
}

/// Damped oscillator `x' = A x + B u + e p`, `y = C x`.
struct Linear;

const LA: [f64; 4] = [0.0, 1.0, -0.5, -0.1];
const LB: [f64; 4] = [1.0, 0.2, 0.1, 1.0];
const LE: [f64; 2] = [0.0, 1.0];
const LC: [f64; 6] = [1.0, 0.0, 0.0, 1.0, 0.5, -1.0];

impl Hand for Linear {
    fn states(&self) -> &'static [Variable] {
        const S: [Variable; 2] = [var("pos", "m"), var("vel", "m/s")];
        &S
    }
    fn inputs(&self) -> &'static [Variable] {
        const S: [Variable; 2] = [var("u0", "m/s"), var("u1", "m/s2")];
        &S
    }
    fn parameters(&self) -> &'static [Parameter] {
        const S: [Parameter; 1] = [par("force")];
        &S
    }
    fn constants(&self) -> &'static [Constant] {
        &[]
    }
    fn outputs(&self) -> &'static [Variable] {
        const S: [Variable; 3] = [var("y0", "m"), var("y1", "m/s"), var("y2", "m")];
        &S
    }
    fn f(&self, at: &Point, out: &mut [f64]) {
        for (i, o) in out.iter_mut().enumerate() {
            *o = LA[2 * i] * at.x[0]
                + LA[2 * i + 1] * at.x[1]
                + LB[2 * i] * at.u[0]
                + LB[2 * i + 1] * at.u[1]
                + LE[i] * at.p[0];
        }
    }
    fn dfdx(&self, _at: &Point, out: &mut [f64]) {
        out.copy_from_slice(&LA)
    }
    fn dfdu(&self, _at: &Point, out: &mut [f64]) {
        out.copy_from_slice(&LB)
    }
    fn dfdp(&self, _at: &Point, out: &mut [f64]) {
        out.copy_from_slice(&LE)
    }
    fn g(&self, at: &Point, out: &mut [f64]) {
        for (i, o) in out.iter_mut().enumerate() {
            *o = LC[2 * i] * at.x[0] + LC[2 * i + 1] * at.x[1];
        }
    }
    fn dgdx(&self, _at: &Point, out: &mut [f64]) {
        out.copy_from_slice(&LC)
    }
}

/// Gyro-driven planar heading `ψ` with a second, coupled state `s`, magnetometer-like output.
///
/// `ψ' = (1 + p1)(u0 − p0) + 0.2 sin s`, `s' = −0.5 s + 0.3 cos(ψ) u1`,
/// `y = [ψ, m cos ψ, −m sin ψ + 0.1 s]`.
struct Heading;

impl Hand for Heading {
    fn states(&self) -> &'static [Variable] {
        const S: [Variable; 2] = [var("psi", "rad"), var("s", "1")];
        &S
    }
    fn inputs(&self) -> &'static [Variable] {
        const S: [Variable; 2] = [var("gyro", "rad/s"), var("v", "1/s")];
        &S
    }
    fn parameters(&self) -> &'static [Parameter] {
        const S: [Parameter; 2] = [par("bias"), par("scale")];
        &S
    }
    fn constants(&self) -> &'static [Constant] {
        const S: [Constant; 1] = [cst("field", 50.0)];
        &S
    }
    fn outputs(&self) -> &'static [Variable] {
        const S: [Variable; 3] = [var("psi", "rad"), var("mx", "uT"), var("my", "uT")];
        &S
    }
    fn f(&self, at: &Point, out: &mut [f64]) {
        let (psi, s) = (at.x[0], at.x[1]);
        out[0] = (1.0 + at.p[1]) * (at.u[0] - at.p[0]) + 0.2 * s.sin();
        out[1] = -0.5 * s + 0.3 * psi.cos() * at.u[1];
    }
    fn dfdx(&self, at: &Point, out: &mut [f64]) {
        let (psi, s) = (at.x[0], at.x[1]);
        out.copy_from_slice(&[0.0, 0.2 * s.cos(), -0.3 * psi.sin() * at.u[1], -0.5]);
    }
    fn dfdu(&self, at: &Point, out: &mut [f64]) {
        out.copy_from_slice(&[1.0 + at.p[1], 0.0, 0.0, 0.3 * at.x[0].cos()]);
    }
    fn dfdp(&self, at: &Point, out: &mut [f64]) {
        out.copy_from_slice(&[-(1.0 + at.p[1]), at.u[0] - at.p[0], 0.0, 0.0]);
    }
    fn g(&self, at: &Point, out: &mut [f64]) {
        let (psi, s, m) = (at.x[0], at.x[1], at.c[0]);
        out.copy_from_slice(&[psi, m * psi.cos(), -m * psi.sin() + 0.1 * s]);
    }
    fn dgdx(&self, at: &Point, out: &mut [f64]) {
        let (psi, m) = (at.x[0], at.c[0]);
        out.copy_from_slice(&[1.0, 0.0, -m * psi.sin(), 0.0, -m * psi.cos(), 0.1]);
    }
}

/// Unit vector `[cos ψ, sin ψ]` rotated by the bias-corrected rate: `x' = (u − p0) [−x1, x0]`,
/// its rate sampled as the field says.
struct Rotor(Sampled);

impl Hand for Rotor {
    fn states(&self) -> &'static [Variable] {
        const S: [Variable; 2] = [var("c", "1"), var("s", "1")];
        &S
    }
    fn inputs(&self) -> &'static [Variable] {
        const INSTANT: [Variable; 1] = [var("rate", "rad/s")];
        const MEAN_BEFORE: [Variable; 1] = [Variable {
            sampled: Sampled::MeanBefore,
            ..INSTANT[0]
        }];
        match self.0 {
            Sampled::Instant => &INSTANT,
            Sampled::MeanBefore => &MEAN_BEFORE,
        }
    }
    fn parameters(&self) -> &'static [Parameter] {
        const S: [Parameter; 1] = [par("bias")];
        &S
    }
    fn constants(&self) -> &'static [Constant] {
        &[]
    }
    fn outputs(&self) -> &'static [Variable] {
        const S: [Variable; 1] = [var("psi", "rad")];
        &S
    }
    fn f(&self, at: &Point, out: &mut [f64]) {
        let r = at.u[0] - at.p[0];
        out.copy_from_slice(&[-r * at.x[1], r * at.x[0]]);
    }
    fn dfdx(&self, at: &Point, out: &mut [f64]) {
        let r = at.u[0] - at.p[0];
        out.copy_from_slice(&[0.0, -r, r, 0.0]);
    }
    fn dfdu(&self, at: &Point, out: &mut [f64]) {
        out.copy_from_slice(&[-at.x[1], at.x[0]]);
    }
    fn dfdp(&self, at: &Point, out: &mut [f64]) {
        out.copy_from_slice(&[at.x[1], -at.x[0]]);
    }
    fn g(&self, at: &Point, out: &mut [f64]) {
        out[0] = at.x[1].atan2(at.x[0]);
    }
    fn dgdx(&self, at: &Point, out: &mut [f64]) {
        let r2 = at.x[0] * at.x[0] + at.x[1] * at.x[1];
        out.copy_from_slice(&[-at.x[1] / r2, at.x[0] / r2]);
    }
}

/// `x' = u + c0 / x`, `y = √x`: singular at `x = 0` (with `c0 ≠ 0`) and for `x < 0`.
struct Singular;

impl Hand for Singular {
    fn states(&self) -> &'static [Variable] {
        const S: [Variable; 1] = [var("x", "m")];
        &S
    }
    fn inputs(&self) -> &'static [Variable] {
        const S: [Variable; 1] = [var("u", "m/s")];
        &S
    }
    fn parameters(&self) -> &'static [Parameter] {
        &[]
    }
    fn constants(&self) -> &'static [Constant] {
        const S: [Constant; 1] = [cst("c0", 0.0)];
        &S
    }
    fn outputs(&self) -> &'static [Variable] {
        const S: [Variable; 1] = [var("root", "m")];
        &S
    }
    fn f(&self, at: &Point, out: &mut [f64]) {
        out[0] = at.u[0] + at.c[0] / at.x[0];
    }
    fn dfdx(&self, at: &Point, out: &mut [f64]) {
        out[0] = -at.c[0] / (at.x[0] * at.x[0]);
    }
    fn dfdu(&self, _at: &Point, out: &mut [f64]) {
        out[0] = 1.0;
    }
    fn dfdp(&self, _at: &Point, _out: &mut [f64]) {}
    fn g(&self, at: &Point, out: &mut [f64]) {
        out[0] = at.x[0].sqrt();
    }
    fn dgdx(&self, at: &Point, out: &mut [f64]) {
        out[0] = 0.5 / at.x[0].sqrt();
    }
}

// ---------------------------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------------------------

/// Data of one test run; [`Data::problem`] borrows it.
struct Data {
    t: Vec<f64>,
    u: Vec<f64>,
    z: Measurements,
    x0: Vec<f64>,
    p: Vec<f64>,
    c: Vec<f64>,
    noise: Noise,
}

impl Data {
    fn problem(&self) -> Problem<'_> {
        Problem {
            t: &self.t,
            u: &self.u,
            z: &self.z,
            x0: &self.x0,
            p: &self.p,
            c: &self.c,
            noise: &self.noise,
            noise_directions: None,
        }
    }
}

const N_LIN: usize = 25;

/// Linear-model data, non-uniform times, several observation patterns incl. empty samples.
fn linear_data() -> Data {
    let n = N_LIN;
    let t = (0..n)
        .map(|k| 0.1 * k as f64 + 0.02 * (k as f64).sin())
        .collect();
    let u = (0..n)
        .flat_map(|k| [(0.3 * k as f64).sin(), (0.2 * k as f64).cos()])
        .collect();
    let mut z = Measurements::new(n, 3);
    for k in 0..n {
        let mask: u64 = match k % 5 {
            _ if k == n - 1 => 0,
            0 => 0b111,
            1 => 0b001,
            2 => 0,
            3 => 0b110,
            _ => 0b100,
        };
        for i in 0..3 {
            if mask >> i & 1 == 1 {
                z.set(
                    k,
                    i,
                    0.5 * (1.7 * k as f64 + i as f64).sin() + 0.1 * i as f64,
                );
            }
        }
    }
    Data {
        t,
        u,
        z,
        x0: vec![0.3, -0.2],
        p: vec![0.4],
        c: vec![],
        noise: Noise {
            p0_diag: vec![0.5, 0.2],
            class: Vec::new(),
            input_std: vec![0.3, 0.2],
            output_std: vec![0.1, 0.2, 0.15],
            input_extra_var: linear_extra_var(n),
        },
    }
}

/// Extra input variance on a few intervals of the linear data (as over a bridged gap): both
/// inputs on intervals 7-10, the second also on 16.
fn linear_extra_var(n: usize) -> Vec<f64> {
    let mut extra = vec![0.0; 2 * n];
    for k in 7..=10 {
        extra[2 * k] = 0.4 + 0.1 * k as f64;
        extra[2 * k + 1] = 0.25;
    }
    extra[2 * 16 + 1] = 0.8;
    extra
}

fn mat(v: &[f64], r: usize, c: usize) -> DMatrix<f64> {
    DMatrix::from_row_slice(r, c, v)
}

/// Independent RK4 step of the affine linear model, with input noise `w` added to the inputs.
fn linear_rk4(x: &DVector<f64>, u0: &[f64], u1: &[f64], w: &[f64], p: f64, h: f64) -> DVector<f64> {
    let a = mat(&LA, 2, 2);
    let b = mat(&LB, 2, 2);
    let e = DVector::from_row_slice(&LE);
    let w = DVector::from_row_slice(w);
    let ua = DVector::from_row_slice(u0) + &w;
    let ub = DVector::from_row_slice(u1) + &w;
    let um = (&ua + &ub) * 0.5;
    let f = |x: &DVector<f64>, u: &DVector<f64>| &a * x + &b * u + &e * p;
    let k1 = f(x, &ua);
    let k2 = f(&(x + &k1 * (h / 2.0)), &um);
    let k3 = f(&(x + &k2 * (h / 2.0)), &um);
    let k4 = f(&(x + &k3 * h), &ub);
    x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0)
}

/// `(Φ_k, d_k, Q_k)` of the linear data: `x_{k+1} = Φ_k x_k + d_k + noise with cov Q_k`.
fn linear_transitions(d: &Data) -> Vec<(DMatrix<f64>, DVector<f64>, DMatrix<f64>)> {
    let zero = DVector::zeros(2);
    (0..d.t.len() - 1)
        .map(|k| {
            let (u0, u1) = (&d.u[2 * k..2 * k + 2], &d.u[2 * k + 2..2 * k + 4]);
            let h = d.t[k + 1] - d.t[k];
            let f0 = linear_rk4(&zero, u0, u1, &[0.0, 0.0], d.p[0], h);
            let mut phi = DMatrix::zeros(2, 2);
            let mut gamma = DMatrix::zeros(2, 2);
            for j in 0..2 {
                let mut ej = DVector::zeros(2);
                ej[j] = 1.0;
                phi.set_column(j, &(linear_rk4(&ej, u0, u1, &[0.0, 0.0], d.p[0], h) - &f0));
                let w = [
                    if j == 0 { 1.0 } else { 0.0 },
                    if j == 1 { 1.0 } else { 0.0 },
                ];
                gamma.set_column(j, &(linear_rk4(&zero, u0, u1, &w, d.p[0], h) - &f0));
            }
            let su = DMatrix::from_diagonal(&DVector::from_iterator(
                2,
                (0..2).map(|j| d.noise.input_std[j].powi(2) + d.noise.input_extra_var[2 * k + j]),
            ));
            let q = &gamma * su * gamma.transpose();
            (phi, f0, q)
        })
        .collect()
}

fn max_abs(m: &DMatrix<f64>) -> f64 {
    m.iter().fold(0.0, |a, v| a.max(v.abs()))
}

// ---------------------------------------------------------------------------------------------
// Tests
// ---------------------------------------------------------------------------------------------

/// 1. RTS equals the batch weighted least-squares solution on a linear model.
#[test]
fn smoother_rts_equals_batch_least_squares_on_linear_model() {
    let d = linear_data();
    let n = d.t.len();
    let nx = 2;
    let model = W(Linear);
    let mut sm = Smoother::new();
    let est = sm.run(&model, &d.problem()).unwrap();

    // Information matrix Λ and vector b of the whole trajectory.
    let dim = n * nx;
    let mut lam = DMatrix::<f64>::zeros(dim, dim);
    let mut b = DVector::<f64>::zeros(dim);
    let p0i = DMatrix::from_diagonal(&DVector::from_iterator(
        nx,
        d.noise.p0_diag.iter().map(|v| 1.0 / v),
    ));
    let x0 = DVector::from_row_slice(&d.x0);
    lam.view_mut((0, 0), (nx, nx)).add_assign(&p0i);
    b.rows_mut(0, nx).add_assign(&(&p0i * &x0));
    for (k, (phi, dk, q)) in linear_transitions(&d).iter().enumerate() {
        // residual x_{k+1} − Φ x_k − d_k; J = [−Φ  I] on blocks k, k+1.
        let qi = q.clone().cholesky().unwrap().inverse();
        let mut j = DMatrix::zeros(nx, 2 * nx);
        j.view_mut((0, 0), (nx, nx)).copy_from(&(-phi));
        j.view_mut((0, nx), (nx, nx)).fill_with_identity();
        let jt_qi = j.transpose() * &qi;
        lam.view_mut((k * nx, k * nx), (2 * nx, 2 * nx))
            .add_assign(&(&jt_qi * &j));
        b.rows_mut(k * nx, 2 * nx).add_assign(&(&jt_qi * dk));
    }
    let c = mat(&LC, 3, 2);
    let mut n_meas = 0;
    for k in 0..n {
        for i in 0..3 {
            if let Some(z) = d.z.get(k, i) {
                n_meas += 1;
                let ci = c.row(i).transpose();
                let w = 1.0 / (d.noise.output_std[i] * d.noise.output_std[i]);
                lam.view_mut((k * nx, k * nx), (nx, nx))
                    .add_assign(&(&ci * ci.transpose() * w));
                b.rows_mut(k * nx, nx).add_assign(&(&ci * (z * w)));
            }
        }
    }
    assert!(
        n_meas > 10 && n_meas < 3 * n,
        "measurements must be partial"
    );
    let cov = lam.cholesky().unwrap().inverse();
    let xs = &cov * &b;

    let mut worst_x: f64 = 0.0;
    let mut worst_p: f64 = 0.0;
    for k in 0..n {
        for i in 0..nx {
            worst_x = worst_x.max((est.x_smoothed(k)[i] - xs[k * nx + i]).abs());
            for j in 0..nx {
                let batch = cov[(k * nx + i, k * nx + j)];
                let rel = (whole(est, k, Estimate::p_smoothed)[i * nx + j] - batch).abs()
                    / batch.abs().max(1e-3);
                worst_p = worst_p.max(rel);
            }
        }
    }
    assert!(
        worst_x < 1e-9,
        "smoothed state differs from batch WLS by {worst_x}"
    );
    assert!(
        worst_p < 1e-9,
        "smoothed covariance differs from batch by {worst_p} (rel)"
    );
    // The check is not vacuous: the filtered states at early samples differ from the smoothed.
    let diff: f64 = (0..nx)
        .map(|i| (est.x_filtered(3)[i] - est.x_smoothed(3)[i]).abs())
        .sum();
    assert!(diff > 1e-4);
}

/// 2. Exact RK4 Jacobians equal central finite differences of the discrete map.
#[test]
fn smoother_rk4_jacobians_match_finite_differences() {
    let model = W(Heading);
    let (nx, nu) = (2, 2);
    let nz = nx + nu;
    let x = [0.7, -0.4];
    let u0 = [1.2, 0.5];
    let u1 = [0.4, -0.8];
    let p = [0.05, 0.1];
    let c = [50.0];
    let h = 0.2;
    let zero_w = [0.0; 2];
    let mut rk = Rk4::new(&model);
    let mut map = |x: &[f64], w: &[f64]| -> Vec<f64> {
        let iv = Interval {
            x,
            u0: &u0,
            u1: &u1,
            w: Some(w),
            p: &p,
            c: &c,
            h,
        };
        rk.step(&model, &iv).unwrap();
        rk.x_next().to_vec()
    };
    let eps = 1e-5;
    let mut fd = vec![0.0; nx * nz];
    for j in 0..nz {
        let (mut xp, mut xm) = (x.to_vec(), x.to_vec());
        let (mut wp, mut wm) = (zero_w.to_vec(), zero_w.to_vec());
        if j < nx {
            xp[j] += eps;
            xm[j] -= eps;
        } else {
            wp[j - nx] += eps;
            wm[j - nx] -= eps;
        }
        let fp = map(&xp, &wp);
        let fm = map(&xm, &wm);
        for i in 0..nx {
            fd[i * nz + j] = (fp[i] - fm[i]) / (2.0 * eps);
        }
    }
    let iv = Interval {
        x: &x,
        u0: &u0,
        u1: &u1,
        w: None,
        p: &p,
        c: &c,
        h,
    };
    rk.step(&model, &iv).unwrap();
    let jac = rk.jacobian();
    for (name, cols) in [("Φ", 0..nx), ("Γ", nx..nz)] {
        let scale = (0..nx)
            .flat_map(|i| cols.clone().map(move |j| i * nz + j))
            .fold(0.0f64, |a, ij| a.max(jac[ij].abs()));
        for i in 0..nx {
            for j in cols.clone() {
                let err = (jac[i * nz + j] - fd[i * nz + j]).abs();
                assert!(
                    err <= 1e-7 * scale,
                    "{name}[{i},{}]: exact {} vs fd {}",
                    j - cols.start,
                    jac[i * nz + j],
                    fd[i * nz + j]
                );
            }
        }
        // The block is not trivially the identity/zero.
        assert!(
            scale > 0.05,
            "{name} block too small to be a meaningful check"
        );
    }
    // Γ differs from the first-order h·B: the stage chain matters at this step.
    let b = [1.0 + p[1], 0.0, 0.0, 0.3 * x[0].cos()];
    let first_order = (0..2).any(|i| (jac[i * nz + nx + i] - h * b[i * 2 + i]).abs() > 1e-4);
    assert!(first_order);
}

/// The rotor turned for 2 s by a ramp of rate `a + b t` (bias 0.2), its samples `sample(t, h)` at
/// steps of `h`, read as `sampled`: the distance of its end from the exact unit vector.
fn ramp_rotor_error(sampled: Sampled, steps: usize, sample: impl Fn(f64, f64) -> f64) -> f64 {
    let model = W(Rotor(sampled));
    let (a, b, bias, psi0) = (1.0, 3.0, 0.2, 0.3);
    let t_end = 2.0;
    let psi = |t: f64| psi0 + (a - bias) * t + 0.5 * b * t * t;
    let h = t_end / steps as f64;
    let mut rk = Rk4::new(&model);
    let mut x = vec![psi0.cos(), psi0.sin()];
    for k in 0..steps {
        let (t0, t1) = (k as f64 * h, (k + 1) as f64 * h);
        let iv = Interval {
            x: &x,
            u0: &[sample(t0, h)],
            u1: &[sample(t1, h)],
            w: None,
            p: &[bias],
            c: &[],
            h,
        };
        rk.step(&model, &iv).unwrap();
        x.copy_from_slice(rk.x_next());
    }
    let exact = [psi(t_end).cos(), psi(t_end).sin()];
    ((x[0] - exact[0]).powi(2) + (x[1] - exact[1]).powi(2)).sqrt()
}

/// 3. RK4 with linearly interpolated inputs is fourth-order accurate.
#[test]
fn smoother_rk4_interpolated_inputs_fourth_order() {
    let error = |steps| ramp_rotor_error(Sampled::Instant, steps, |t, _| 1.0 + 3.0 * t);
    let (e1, e2, e3) = (error(40), error(80), error(160));
    assert!(e1 > 1e-9, "error {e1} too small to measure the order");
    for (coarse, fine) in [(e1, e2), (e2, e3)] {
        let ratio = coarse / fine;
        assert!(
            (14.0..18.5).contains(&ratio),
            "halving the step reduced the error by {ratio}, expected ~16"
        );
    }
}

/// 3b. A rate sampled as the mean over the interval before each sample, held over it, turns the
/// rotor by exactly that mean: on a ramp of rate the integral is exact to RK4's error, where the
/// same samples read as instants put the rotor half a sample late (an error that only halves
/// when the step does).
#[test]
fn smoother_rk4_holds_an_input_sampled_as_the_mean_before() {
    let mean_before = |t: f64, h: f64| 1.0 + 3.0 * (t - 0.5 * h);
    let error = |sampled, steps| ramp_rotor_error(sampled, steps, mean_before);
    let (held, held_fine) = (
        error(Sampled::MeanBefore, 40),
        error(Sampled::MeanBefore, 80),
    );
    let (instant, instant_fine) = (error(Sampled::Instant, 40), error(Sampled::Instant, 80));
    let ratio = held / held_fine;
    assert!(
        (14.0..18.5).contains(&ratio),
        "held: halving the step gave {ratio}, expected ~16"
    );
    let ratio = instant / instant_fine;
    assert!(
        (1.8..2.2).contains(&ratio),
        "as instants: halving the step gave {ratio}, expected ~2"
    );
    assert!(
        instant > 100.0 * held,
        "as instants {instant} against held {held}"
    );
}

/// 4. The EKF log-likelihood equals the joint Gaussian log-density of all measurements.
#[test]
fn smoother_forward_nll_equals_joint_gaussian_density() {
    let d = linear_data();
    let n = d.t.len();
    let nx = 2;
    let model = W(Linear);
    let mut sm = Smoother::new();
    let est = sm.run(&model, &d.problem()).unwrap();

    // Joint mean and covariance of the state trajectory.
    let tr = linear_transitions(&d);
    let mut mu = vec![DVector::from_row_slice(&d.x0)];
    let mut sig = DMatrix::<f64>::zeros(n * nx, n * nx);
    sig.view_mut((0, 0), (nx, nx))
        .copy_from(&DMatrix::from_diagonal(&DVector::from_row_slice(
            &d.noise.p0_diag,
        )));
    for (k, (phi, dk, q)) in tr.iter().enumerate() {
        mu.push(phi * &mu[k] + dk);
        for j in 0..=k {
            let cross = sig.view((j * nx, k * nx), (nx, nx)) * phi.transpose();
            sig.view_mut((j * nx, (k + 1) * nx), (nx, nx))
                .copy_from(&cross);
            sig.view_mut(((k + 1) * nx, j * nx), (nx, nx))
                .copy_from(&cross.transpose());
        }
        let diag = phi * sig.view((k * nx, k * nx), (nx, nx)) * phi.transpose() + q;
        sig.view_mut(((k + 1) * nx, (k + 1) * nx), (nx, nx))
            .copy_from(&diag);
    }
    // Stacked measurements.
    let c = mat(&LC, 3, 2);
    let zs = &d.z;
    let obs: Vec<(usize, usize, f64)> = (0..n)
        .flat_map(|k| (0..3).filter_map(move |i| zs.get(k, i).map(|z| (k, i, z))))
        .collect();
    let m = obs.len();
    let mut cov = DMatrix::<f64>::zeros(m, m);
    let mut r = DVector::<f64>::zeros(m);
    for (a, &(ka, ia, z)) in obs.iter().enumerate() {
        let ca = c.row(ia);
        r[a] = z - (ca * &mu[ka])[0];
        for (bb, &(kb, ib, _)) in obs.iter().enumerate() {
            let cb = c.row(ib);
            cov[(a, bb)] = (ca * sig.view((ka * nx, kb * nx), (nx, nx)) * cb.transpose())[0];
        }
        cov[(a, a)] += d.noise.output_std[ia].powi(2);
    }
    let chol = cov.cholesky().unwrap();
    let logdet: f64 = 2.0 * chol.l().diagonal().iter().map(|v| v.ln()).sum::<f64>();
    let quad = r.dot(&chol.solve(&r));
    let direct = 0.5 * (quad + logdet);
    let ekf = est.nll();
    assert_eq!(est.n_measurements(), m);
    assert!(
        (ekf - direct).abs() <= 1e-8 * direct.abs(),
        "EKF {ekf} vs direct {direct}"
    );
    assert!(direct.abs() > 1.0);
}

/// 5. Angle residuals are wrapped to (-π, π]; other outputs are not.
#[test]
fn smoother_wraps_angle_residuals_only() {
    assert_eq!(wrap_angle(PI), PI);
    assert_eq!(wrap_angle(-PI), PI);
    assert_eq!(wrap_angle(0.5), 0.5);
    assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
    assert!((wrap_angle(TAU + 0.1) - 0.1).abs() < 1e-12);
    assert!((wrap_angle(-TAU - 0.1) + 0.1).abs() < 1e-12);
    assert!((wrap_angle(PI + 0.1) - (-PI + 0.1)).abs() < 1e-12);

    let model = W(Heading);
    assert_eq!(angle_outputs(&model), 0b001);
    let n = 2;
    let mut z = Measurements::new(n, 3);
    let x0 = vec![-PI + 0.01, 0.0];
    let c = vec![50.0];
    z.set(0, 0, PI - 0.01);
    let mx_pred = 50.0 * x0[0].cos();
    z.set(0, 1, mx_pred + 5.0);
    let d = Data {
        t: vec![0.0, 0.01],
        u: vec![0.0; 4],
        z,
        x0: x0.clone(),
        p: vec![0.0, 0.0],
        c,
        noise: Noise {
            p0_diag: vec![0.1, 0.1],
            class: Vec::new(),
            input_std: vec![0.01, 0.01],
            output_std: vec![0.05, 1.0, 1.0],
            input_extra_var: Vec::new(),
        },
    };
    let mut sm = Smoother::new();
    let est = sm.run(&model, &d.problem()).unwrap();
    let nu = est.innovation(0);
    assert_eq!(nu.len(), 2);
    assert!((nu[0] + 0.02).abs() < 1e-12, "wrapped residual {}", nu[0]);
    assert!((nu[1] - 5.0).abs() < 1e-9, "non-angle residual {}", nu[1]);
    // The update pulls the heading towards −π (across the wrap), not towards +π.
    assert!(est.x_filtered(0)[0] < x0[0]);
    assert!(est.x_filtered(0)[0] > -PI - 0.05);
    assert!(est.innovation(1).is_empty());
}

/// 6. A non-finite model evaluation is an error naming the sample and time, not NaN output.
#[test]
fn smoother_reports_non_finite_model_evaluations() {
    let model = W(Singular);
    let n = 60;
    let data = |c0: f64, x0: f64| Data {
        t: (0..n).map(|k| 0.1 * k as f64).collect(),
        u: vec![-0.3; n],
        z: Measurements::new(n, 1),
        x0: vec![x0],
        p: vec![],
        c: vec![c0],
        noise: Noise {
            p0_diag: vec![1e-4],
            class: Vec::new(),
            input_std: vec![1e-3],
            output_std: vec![0.1],
            input_extra_var: Vec::new(),
        },
    };
    let mut sm = Smoother::new();
    // y = √x at the prediction x_34 ≈ −0.02.
    let d = data(0.0, 1.0);
    let err = sm.run(&model, &d.problem()).unwrap_err();
    match &err {
        SmootherError::NonFinite { k, t, what } => {
            assert_eq!(*k, 34);
            assert_eq!(*t, d.t[34]);
            assert!(what.contains("output"));
        }
        other => panic!("unexpected error {other:?}"),
    }
    assert!(err.to_string().contains("sample 34"));
    // f = u + 1/x at x = 0: the first RK4 stage of the first interval.
    let d = data(1.0, 0.0);
    let err = sm.run(&model, &d.problem()).unwrap_err();
    match &err {
        SmootherError::NonFinite { k: 0, t, what } => {
            assert_eq!(*t, 0.0);
            assert!(what.contains("stage 1"), "{what}");
        }
        other => panic!("unexpected error {other:?}"),
    }
    // Bad data is rejected before any model evaluation.
    let mut d = data(0.0, 1.0);
    d.u[5] = f64::NAN;
    assert!(matches!(
        sm.run(&model, &d.problem()),
        Err(SmootherError::Invalid(_))
    ));
    let mut d = data(0.0, 1.0);
    d.x0 = vec![1.0, 2.0];
    assert!(matches!(
        sm.run(&model, &d.problem()),
        Err(SmootherError::Invalid(_))
    ));
}

/// The stored per-sample quantities are consistent with each other and with the discrete map.
#[test]
fn smoother_stores_consistent_per_sample_quantities() {
    let model = W(Heading);
    let n = 40;
    let mut z = Measurements::new(n, 3);
    for k in 0..n {
        let psi = 0.4 * (0.1 * k as f64).sin();
        if k < 15 {
            z.set(k, 0, 0.0);
        }
        if k % 3 != 2 {
            z.set(k, 1, 50.0 * psi.cos() + 0.3);
            z.set(k, 2, -50.0 * psi.sin() - 0.2);
        }
    }
    let d = Data {
        t: (0..n)
            .map(|k| 0.01 * k as f64 + 1e-3 * (k % 2) as f64)
            .collect(),
        u: (0..n)
            .flat_map(|k| [0.4 * (0.1 * k as f64).cos(), 0.1])
            .collect(),
        z,
        x0: vec![0.1, 0.05],
        p: vec![0.02, 0.01],
        c: vec![50.0],
        noise: Noise {
            p0_diag: vec![0.01, 0.04],
            class: Vec::new(),
            input_std: vec![0.05, 0.2],
            output_std: vec![0.02, 1.0, 1.0],
            input_extra_var: Vec::new(),
        },
    };
    let mut sm = Smoother::new();
    let est = sm.run(&model, &d.problem()).unwrap();
    let (nx, nu, np, ny) = est.dims();
    assert_eq!((nx, nu, np, ny, est.len()), (2, 2, 2, 3, n));
    let mut rk = Rk4::new(&model);
    let nz = nx + nu;
    let mut g = [0.0; 3];
    for k in 0..n {
        let m = est.observed(k).count_ones() as usize;
        assert_eq!(est.innovation(k).len(), m);
        assert_eq!(est.innovation_cov(k).len(), m * m);
        assert_eq!(est.gain(k).len(), nx * m);
        let uk = &d.u[k * nu..(k + 1) * nu];
        let at = |x| Point {
            x,
            u: uk,
            p: &d.p,
            c: &d.c,
        };
        model.g(&at(est.x_predicted(k)), &mut g);
        assert_eq!(est.y_predicted(k), &g);
        model.g(&at(est.x_smoothed(k)), &mut g);
        assert_eq!(est.y_smoothed(k), &g);
        // Smoothing never increases the uncertainty.
        for i in 0..nx {
            assert!(
                whole(est, k, Estimate::p_smoothed)[i * nx + i]
                    <= whole(est, k, Estimate::p_filtered)[i * nx + i] + 1e-15
            );
            assert!(
                whole(est, k, Estimate::p_filtered)[i * nx + i]
                    <= whole(est, k, Estimate::p_predicted)[i * nx + i] + 1e-15
            );
        }
        if k + 1 < n {
            let iv = Interval {
                x: est.x_filtered(k),
                u0: uk,
                u1: &d.u[(k + 1) * nu..(k + 2) * nu],
                w: None,
                p: &d.p,
                c: &d.c,
                h: d.t[k + 1] - d.t[k],
            };
            rk.step(&model, &iv).unwrap();
            assert_eq!(rk.x_next(), est.x_predicted(k + 1));
            let jac = rk.jacobian();
            for i in 0..nx {
                assert_eq!(&jac[i * nz..i * nz + nx], &est.phi(k)[i * nx..(i + 1) * nx]);
                assert_eq!(
                    &jac[i * nz + nx..i * nz + nx + nu],
                    &est.gamma(k)[i * nu..(i + 1) * nu]
                );
            }
            // P_{k+1|k} = Φ P Φᵀ + Γ Σ_u Γᵀ
            let phi = mat(est.phi(k), nx, nx);
            let gamma = mat(est.gamma(k), nx, nu);
            let su = DMatrix::from_diagonal(&DVector::from_iterator(
                nu,
                d.noise.input_std.iter().map(|s| s * s),
            ));
            let pp = &phi * mat(&whole(est, k, Estimate::p_filtered), nx, nx) * phi.transpose()
                + &gamma * su * gamma.transpose();
            let diff = max_abs(&(pp - mat(&whole(est, k + 1, Estimate::p_predicted), nx, nx)));
            assert!(diff < 1e-14, "P_pred mismatch {diff}");
            // K^s P_{k+1|k} = P_{k|k} Φᵀ
            let mut chol = vec![0.0; nx * nx];
            est.p_predicted_cholesky(k + 1, &mut chol);
            let (mut work, mut ks) = (vec![0.0; nx * nx], vec![0.0; nx * nx]);
            est.smoother_gain_into(k, &chol, &mut work, &mut ks);
            let lhs = mat(&ks, nx, nx) * mat(&whole(est, k + 1, Estimate::p_predicted), nx, nx);
            let rhs = mat(&whole(est, k, Estimate::p_filtered), nx, nx) * phi.transpose();
            assert!(max_abs(&(lhs - rhs)) < 1e-14);
        }
        if m > 0 {
            // K S = P Hᵀ  and  nll term = ½(νᵀS⁻¹ν + ln|S|)
            let s = mat(est.innovation_cov(k), m, m);
            let nu_k = DVector::from_row_slice(est.innovation(k));
            let chol = s.clone().cholesky().unwrap();
            let expect =
                0.5 * (nu_k.dot(&chol.solve(&nu_k)) + 2.0 * chol.l().diagonal().map(f64::ln).sum());
            assert!((est.nll_term(k) - expect).abs() < 1e-12 * expect.abs().max(1.0));
        } else {
            assert_eq!(est.nll_term(k), 0.0);
            assert_eq!(est.x_filtered(k), est.x_predicted(k));
        }
    }
}

/// A reused workspace gives bit-identical results and keeps its buffers.
#[test]
fn smoother_workspace_reuse_is_identical_and_does_not_reallocate() {
    let d = linear_data();
    let lin = W(Linear);
    let mut fresh = Smoother::new();
    let reference = fresh.run(&lin, &d.problem()).unwrap().clone();

    let mut sm = Smoother::new();
    sm.run(&lin, &d.problem()).unwrap();
    let ptrs = |s: &Smoother| {
        [
            s.est.x_pred.as_ptr(),
            s.est.p_smooth.as_ptr(),
            s.est.gain.as_ptr(),
            s.ws.t1.as_ptr(),
            s.rk4.jac.as_ptr(),
        ]
    };
    let before = ptrs(&sm);
    let again = sm.run(&lin, &d.problem()).unwrap();
    assert_eq!(again.x_smooth, reference.x_smooth);
    assert_eq!(again.p_smooth, reference.p_smooth);
    assert_eq!(again.nll, reference.nll);
    assert_eq!(ptrs(&sm), before);

    // A different model in between does not disturb a later run.
    let mut z = Measurements::new(3, 1);
    z.set(1, 0, 0.5);
    let other = Data {
        t: vec![0.0, 0.1, 0.2],
        u: vec![1.0, 1.1, 1.2],
        z,
        x0: vec![1.0, 0.0],
        p: vec![0.1],
        c: vec![],
        noise: Noise {
            p0_diag: vec![0.1, 0.1],
            class: Vec::new(),
            input_std: vec![0.1],
            output_std: vec![0.1],
            input_extra_var: Vec::new(),
        },
    };
    sm.run(&W(Rotor(Sampled::Instant)), &other.problem())
        .unwrap();
    let last = sm.run(&lin, &d.problem()).unwrap();
    assert_eq!(last.x_smooth, reference.x_smooth);
    assert_eq!(last.innovation_cov, reference.innovation_cov);
}

/// `P = V diag(λ) Vᵀ` for the orthonormal basis of a unit quaternion `q` and three vectors
/// orthogonal to it, `λ` along `q` first.
fn covariance_with_eigenvalues(lambda: [f64; 4]) -> Vec<f64> {
    let q = [0.35, -0.63, -0.32, -0.61];
    let norm = q.iter().map(|v: &f64| v * v).sum::<f64>().sqrt();
    let mut basis = vec![q.map(|v| v / norm)];
    for e in 0..4 {
        let mut v = [0.0; 4];
        v[e] = 1.0;
        for b in basis.clone() {
            let d: f64 = v.iter().zip(&b).map(|(x, y)| x * y).sum();
            v.iter_mut().zip(&b).for_each(|(x, y)| *x -= d * y);
        }
        let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        if n > 1e-6 && basis.len() < 4 {
            basis.push(v.map(|x| x / n));
        }
    }
    let mut p = vec![0.0; 16];
    for (b, l) in basis.iter().zip(lambda) {
        for i in 0..4 {
            for j in 0..4 {
                p[i * 4 + j] += l * b[i] * b[j];
            }
        }
    }
    p
}

#[test]
fn rounding_jitter_restores_a_covariance_rounding_left_indefinite_and_nothing_else() {
    // A quaternion's norm direction at 1e-25 against 2e-9 for the attitude, as the smoother met
    // it on a quiet sensor: rounding decides the sign of the smallest eigenvalue.
    let mut p = covariance_with_eigenvalues([-1e-25, 1.7e-9, 1.7e-9, 2.9e-9]);
    let before = p.clone();
    assert!(
        linalg::cholesky(&mut p.clone(), 4).is_none(),
        "the case must fail unjittered"
    );
    add_rounding_jitter(&mut p, 4);
    assert!(linalg::cholesky(&mut p.clone(), 4).is_some());
    let mean = (0..4).map(|i| before[i * 5]).sum::<f64>() / 4.0;
    for (i, (a, b)) in p.iter().zip(&before).enumerate() {
        let added = if i % 5 == 0 {
            ROUNDING_JITTER * mean
        } else {
            0.0
        };
        assert!((a - b - added).abs() <= 1e-15 * mean, "entry {i}");
    }
    // A covariance that is indefinite beyond rounding stays so.
    let mut wrong = covariance_with_eigenvalues([-1e-15, 1.7e-9, 1.7e-9, 2.9e-9]);
    add_rounding_jitter(&mut wrong, 4);
    assert!(linalg::cholesky(&mut wrong, 4).is_none());
}

/// `P_{k|k-1}`, `P_{k|k}` or `P^s_k` of `est` (`read`: [`Estimate::p_predicted`] and the
/// like), whole.
fn whole(est: &Estimate, k: usize, read: fn(&Estimate, usize, &mut [f64])) -> Vec<f64> {
    let mut p = vec![0.0; est.dims().0.pow(2)];
    read(est, k, &mut p);
    p
}
