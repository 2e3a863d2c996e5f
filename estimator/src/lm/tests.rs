use super::qp::{clarabel_box_qp, solve_box_qp};
use super::*;
use nalgebra::{DMatrix, DVector};
use std::convert::Infallible;

/// `½ w ‖r(θ)‖²` from residuals and their row-major Jacobian `∂r/∂θ`.
struct LeastSquares {
    n: usize,
    weight: f64,
    residuals: Box<Residuals>,
    evaluations: usize,
}

/// Residuals and row-major Jacobian at θ.
type Residuals = dyn FnMut(&[f64]) -> (Vec<f64>, Vec<f64>);

impl LeastSquares {
    fn new(n: usize, residuals: impl FnMut(&[f64]) -> (Vec<f64>, Vec<f64>) + 'static) -> Self {
        Self {
            n,
            weight: 1.0,
            residuals: Box::new(residuals),
            evaluations: 0,
        }
    }
}

fn gauss_newton(n: usize, weight: f64, r: &[f64], jac: &[f64]) -> Evaluation {
    let cost = 0.5 * weight * r.iter().map(|v| v * v).sum::<f64>();
    let mut g = vec![0.0; n];
    let mut h = vec![0.0; n * n];
    for (k, rk) in r.iter().enumerate() {
        let row = &jac[k * n..(k + 1) * n];
        for i in 0..n {
            g[i] += weight * row[i] * rk;
            for j in 0..n {
                h[i * n + j] += weight * row[i] * row[j];
            }
        }
    }
    Evaluation::with_derivatives(cost, g, h)
}

impl Objective for LeastSquares {
    type Error = Infallible;
    fn evaluate(&mut self, theta: &[f64], derivatives: bool) -> Result<Evaluation, Infallible> {
        self.evaluations += 1;
        let (r, jac) = (self.residuals)(theta);
        let eval = gauss_newton(self.n, self.weight, &r, &jac);
        Ok(if derivatives {
            eval
        } else {
            Evaluation::cost_only(eval.cost)
        })
    }
}

const EXP_TRUTH: [f64; 3] = [2.0, -1.5, 0.5];

fn exp_times() -> Vec<f64> {
    (0..30).map(|k| 0.1 * k as f64).collect()
}

/// y = a·exp(b·t) + c on exact data; parameters not in `free` are held at `fixed`.
fn exp_fit(free: [bool; 3], fixed: [f64; 3]) -> LeastSquares {
    let t = exp_times();
    let y: Vec<f64> = t
        .iter()
        .map(|&t| EXP_TRUTH[0] * (EXP_TRUTH[1] * t).exp() + EXP_TRUTH[2])
        .collect();
    let idx: Vec<usize> = (0..3).filter(|&i| free[i]).collect();
    let n = idx.len();
    LeastSquares::new(n, move |theta: &[f64]| {
        let mut p = fixed;
        for (k, &i) in idx.iter().enumerate() {
            p[i] = theta[k];
        }
        let mut r = Vec::new();
        let mut jac = Vec::new();
        for (&t, &y) in t.iter().zip(&y) {
            let e = (p[1] * t).exp();
            r.push(p[0] * e + p[2] - y);
            let full = [e, p[0] * t * e, 1.0];
            jac.extend(idx.iter().map(|&i| full[i]));
        }
        (r, jac)
    })
}

fn rosenbrock() -> LeastSquares {
    LeastSquares::new(2, |p: &[f64]| {
        (
            vec![10.0 * (p[1] - p[0] * p[0]), 1.0 - p[0]],
            vec![-20.0 * p[0], 10.0, -1.0, 0.0],
        )
    })
}

fn assert_monotone(fit: &Fit) {
    for rec in fit.log.iter().filter(|r| r.accepted) {
        assert!(
            rec.cost < rec.cost_before,
            "accepted step did not decrease: {rec:?}"
        );
    }
    let before: Vec<f64> = fit.log.iter().map(|r| r.cost_before).collect();
    assert!(
        before.windows(2).all(|w| w[1] <= w[0]),
        "cost went up: {before:?}"
    );
    assert_eq!(
        fit.log.iter().filter(|r| r.accepted).count(),
        fit.iterations
    );
}

#[test]
fn exponential_fit_converges_from_poor_start() {
    let mut obj = exp_fit([true; 3], [0.0; 3]);
    let fit = minimize(
        &mut obj,
        &[0.5, 0.5, -1.0],
        &Bounds::unbounded(3),
        &Settings::default(),
    )
    .unwrap();
    assert!(fit.converged, "{:?}", fit.status);
    for (est, truth) in fit.theta.iter().zip(EXP_TRUTH) {
        assert!((est - truth).abs() < 1e-8, "{:?}", fit.theta);
    }
    assert!(fit.iterations <= 40, "{} iterations", fit.iterations);
    assert_eq!(fit.evaluations, obj.evaluations);
    assert_monotone(&fit);
}

#[test]
fn rosenbrock_residuals_converge() {
    let mut obj = rosenbrock();
    let fit = minimize(
        &mut obj,
        &[-1.2, 1.0],
        &Bounds::unbounded(2),
        &Settings::default(),
    )
    .unwrap();
    assert!(fit.converged, "{:?}", fit.status);
    assert!((fit.theta[0] - 1.0).abs() < 1e-8 && (fit.theta[1] - 1.0).abs() < 1e-8);
    assert!(fit.iterations <= 50, "{} iterations", fit.iterations);
    assert!(fit.evaluations <= 2 * fit.log.len() + 1);
    assert_monotone(&fit);
}

/// Without the final derivatives a run that converges on an accepted step is the same, one
/// derivative evaluation shorter.
#[test]
fn skipping_the_final_derivatives_changes_nothing_else() {
    // Converged by the cost's change after an accepted step, not by a tiny proposed step.
    let keep = Settings {
        decrease_tolerance: 1e-6,
        step_tolerance: 0.0,
        ..Settings::default()
    };
    let skip = Settings {
        final_derivatives: false,
        ..keep.clone()
    };
    let mut a = rosenbrock();
    let with = minimize(&mut a, &[-1.2, 1.0], &Bounds::unbounded(2), &keep).unwrap();
    assert_eq!(
        with.status,
        Status::Converged {
            reason: ConvergenceReason::CostChange
        }
    );
    let mut b = rosenbrock();
    let without = minimize(&mut b, &[-1.2, 1.0], &Bounds::unbounded(2), &skip).unwrap();
    assert!(with.converged && without.converged);
    assert_eq!(with.theta, without.theta);
    assert_eq!(with.cost, without.cost);
    assert_eq!(with.iterations, without.iterations);
    assert_eq!(with.status, without.status);
    assert_eq!(
        with.derivative_evaluations,
        without.derivative_evaluations + 1
    );
    assert!(with.information.is_some() && with.gradient.is_some());
    assert!(without.information.is_none() && without.gradient.is_none());
    assert!(
        without
            .cramer_rao(&Bounds::unbounded(2), &CramerRaoSettings::default())
            .is_none()
    );
}

/// `y = a·exp(b·t) + c` on data with white noise of σ 0.01, as a negative log-likelihood.
fn noisy_exp_fit() -> LeastSquares {
    let t = exp_times();
    let y: Vec<f64> = t
        .iter()
        .enumerate()
        .map(|(k, &t)| EXP_TRUTH[0] * (EXP_TRUTH[1] * t).exp() + EXP_TRUTH[2] + 0.01 * noise(k))
        .collect();
    let mut fit = LeastSquares::new(3, move |p: &[f64]| {
        let mut r = Vec::new();
        let mut jac = Vec::new();
        for (&t, &y) in t.iter().zip(&y) {
            let e = (p[1] * t).exp();
            r.push(p[0] * e + p[2] - y);
            jac.extend([e, p[0] * t * e, 1.0]);
        }
        (r, jac)
    });
    fit.weight = 1e4;
    fit
}

/// A provisional end saves derivative evaluations, is marked, and is confirmed by the
/// derivatives at its θ, where the start is not: the exponential fit as a likelihood, with the
/// estimator's decrease tolerance.
#[test]
fn a_provisional_end_is_marked_and_confirmed_at_its_point() {
    let keep = Settings {
        decrease_tolerance: 0.01,
        final_derivatives: false,
        ..Settings::default()
    };
    let provisional = Settings {
        provisional_end: true,
        ..keep.clone()
    };
    let start = [1.5, -1.0, 0.3];
    let bounds = Bounds::unbounded(3);
    let full = minimize(&mut noisy_exp_fit(), &start, &bounds, &keep).unwrap();
    let mut obj = noisy_exp_fit();
    let short = minimize(&mut obj, &start, &bounds, &provisional).unwrap();
    assert!(
        full.converged && short.converged,
        "{:?} {:?}",
        full.status,
        short.status
    );
    assert!(!full.provisional && short.provisional);
    assert!(
        short.derivative_evaluations < full.derivative_evaluations,
        "{} vs {}",
        short.derivative_evaluations,
        full.derivative_evaluations
    );
    let confirmed = |obj: &mut LeastSquares, theta: &[f64]| {
        let e = obj.evaluate(theta, true).unwrap();
        let (g, h) = (e.gradient.unwrap(), e.information.unwrap());
        confirms_end(theta, &g, &h, &bounds, &[], &keep)
    };
    assert!(confirmed(&mut obj, &short.theta));
    assert!(short.cost - full.cost <= keep.decrease_tolerance);
    assert!(!confirmed(&mut obj, &start));
}

#[test]
fn trial_derivatives_save_evaluations() {
    let settings = Settings {
        trial_derivatives: true,
        ..Settings::default()
    };
    let mut with = rosenbrock();
    let a = minimize(&mut with, &[-1.2, 1.0], &Bounds::unbounded(2), &settings).unwrap();
    let mut without = rosenbrock();
    let b = minimize(
        &mut without,
        &[-1.2, 1.0],
        &Bounds::unbounded(2),
        &Settings::default(),
    )
    .unwrap();
    assert_eq!(a.theta, b.theta);
    assert_eq!(a.iterations, b.iterations);
    // Every accepted step costs one evaluation instead of two.
    assert_eq!(b.evaluations - a.evaluations, b.iterations);
    assert_eq!(b.derivative_evaluations, b.iterations + 1);
}

/// `½ (θ − θ*)ᵀ H (θ − θ*)` with a fixed H.
struct Quadratic {
    h: DMatrix<f64>,
    min: DVector<f64>,
}

impl Objective for Quadratic {
    type Error = Infallible;
    fn evaluate(&mut self, theta: &[f64], _: bool) -> Result<Evaluation, Infallible> {
        let e = DVector::from_column_slice(theta) - &self.min;
        let g = &self.h * &e;
        let n = theta.len();
        Ok(Evaluation::with_derivatives(
            0.5 * e.dot(&g),
            g.as_slice().to_vec(),
            (0..n * n).map(|k| self.h[(k / n, k % n)]).collect(),
        ))
    }
}

fn damped(h: &DMatrix<f64>, lambda: f64) -> DMatrix<f64> {
    let mut m = h.clone();
    for i in 0..h.nrows() {
        m[(i, i)] += lambda * h[(i, i)];
    }
    m
}

fn faer_of(m: &DMatrix<f64>) -> Mat<f64> {
    Mat::from_fn(m.nrows(), m.ncols(), |i, j| m[(i, j)])
}

#[test]
fn first_step_matches_closed_form_damped_gauss_newton() {
    let h = DMatrix::from_row_slice(3, 3, &[4.0, 1.0, 0.5, 1.0, 3.0, -0.7, 0.5, -0.7, 2.0]);
    let mut obj = Quadratic {
        h: h.clone(),
        min: DVector::from_column_slice(&[1.0, -2.0, 3.0]),
    };
    let theta0 = [0.0; 3];
    let g = -(&h * &obj.min); // gradient at 0
    let settings = Settings {
        initial_damping: 0.3,
        ..Settings::default()
    };
    let expected = -damped(&h, 0.3).lu().solve(&g).unwrap();
    let bounds = Bounds {
        lower: vec![-10.0; 3],
        upper: vec![10.0; 3],
    };
    let fit = minimize(&mut obj, &theta0, &bounds, &settings).unwrap();
    let step = &fit.log[0].step;
    for i in 0..3 {
        assert!(
            (step[i] - expected[i]).abs() < 1e-12,
            "{step:?} vs {expected:?}"
        );
    }
    assert!(fit.log[0].active_bounds.is_empty());
    // The clarabel path (finite, inactive bounds) with polishing gives the same step.
    let m = faer_of(&damped(&h, 0.3));
    let qp = clarabel_box_qp(m.as_ref(), g.as_slice(), &[-10.0; 3], &[10.0; 3]).unwrap();
    for i in 0..3 {
        assert!((qp.delta[i] - expected[i]).abs() < 1e-12, "{:?}", qp.delta);
    }
    assert!(qp.active.is_empty());
    // And the quadratic converges in few steps.
    assert!(fit.converged && fit.iterations <= 10, "{fit:?}");
    for i in 0..3 {
        assert!((fit.theta[i] - obj.min[i]).abs() < 1e-8);
    }
}

#[test]
fn diagonal_step_cut_by_bound_equals_projected_closed_form() {
    let hd = [2.0, 5.0, 0.5];
    let h = DMatrix::from_diagonal(&DVector::from_column_slice(&hd));
    let min = DVector::from_column_slice(&[3.0, -4.0, 1.0]);
    let mut obj = Quadratic {
        h: h.clone(),
        min: min.clone(),
    };
    let lambda = Settings::default().initial_damping;
    // Unconstrained first step ≈ (3, −4, 1)/(1 + λ); cut component 0 at 1.5 and 1 at −1.
    let lower = vec![-5.0, -1.0, -5.0];
    let upper = vec![1.5, 5.0, 5.0];
    let bounds = Bounds {
        lower: lower.clone(),
        upper: upper.clone(),
    };
    let fit = minimize(&mut obj, &[0.0; 3], &bounds, &Settings::default()).unwrap();
    let g: Vec<f64> = (0..3).map(|i| -hd[i] * min[i]).collect();
    let expected: Vec<f64> = (0..3)
        .map(|i| (-g[i] / (hd[i] * (1.0 + lambda))).clamp(lower[i], upper[i]))
        .collect();
    let rec = &fit.log[0];
    for i in 0..3 {
        assert!(
            (rec.step[i] - expected[i]).abs() < 1e-12,
            "{:?} vs {expected:?}",
            rec.step
        );
    }
    assert_eq!(rec.active_bounds, vec![0, 1]);
    assert_eq!(fit.theta[0], 1.5);
    assert_eq!(fit.theta[1], -1.0);
    assert!((fit.theta[2] - 1.0).abs() < 1e-8);

    // Directly through clarabel, including a fixed variable (lo == hi).
    let m = faer_of(&damped(&h, lambda));
    let lo = [-5.0, -1.0, 0.0];
    let hi = [1.5, 5.0, 0.0];
    let qp = solve_box_qp(m.as_ref(), &g, &lo, &hi).unwrap();
    assert_eq!(qp.delta, vec![1.5, -1.0, 0.0]);
    assert_eq!(qp.active, vec![(0, true), (1, false), (2, false)]);
}

#[test]
fn bound_inside_truth_stops_at_bound() {
    // c ≤ 0.3 while the truth is 0.5.
    let bounds = Bounds {
        lower: vec![-10.0, -10.0, -10.0],
        upper: vec![10.0, 10.0, 0.3],
    };
    let mut obj = exp_fit([true; 3], [0.0; 3]);
    let fit = minimize(&mut obj, &[0.5, 0.5, -1.0], &bounds, &Settings::default()).unwrap();
    assert!(fit.converged, "{:?}", fit.status);
    assert!((fit.theta[2] - 0.3).abs() < 1e-9, "{:?}", fit.theta);
    // KKT: the cost still wants c to grow.
    assert!(fit.gradient.as_ref().expect("final derivatives")[2] < 0.0);
    assert_monotone(&fit);

    // Constrained optimum of (a, b) with c held at 0.3.
    let mut reduced = exp_fit([true, true, false], [0.0, 0.0, 0.3]);
    let reference = minimize(
        &mut reduced,
        &[0.5, 0.5],
        &Bounds::unbounded(2),
        &Settings::default(),
    )
    .unwrap();
    assert!(reference.converged);
    for i in 0..2 {
        assert!(
            (fit.theta[i] - reference.theta[i]).abs() < 1e-8,
            "{:?}",
            fit.theta
        );
    }

    // Fixing c through lower == upper gives the same answer.
    let fixed = Bounds {
        lower: vec![-10.0, -10.0, 0.3],
        upper: vec![10.0, 10.0, 0.3],
    };
    let mut obj = exp_fit([true; 3], [0.0; 3]);
    let pinned = minimize(&mut obj, &[0.5, 0.5, 0.3], &fixed, &Settings::default()).unwrap();
    assert_eq!(pinned.theta[2], 0.3);
    for i in 0..2 {
        assert!((pinned.theta[i] - reference.theta[i]).abs() < 1e-8);
    }

    let cr = fit
        .cramer_rao(&bounds, &CramerRaoSettings::default())
        .expect("final derivatives")
        .unwrap();
    assert_eq!(cr.at_bound, vec![false, false, true]);
    assert!(cr.sigma[2].is_none() && cr.sigma[0].is_some() && cr.sigma[1].is_some());
    assert!(cr.covariance[2 * 3 + 2].is_nan());
}

/// Deterministic zero-mean "noise" in [−1, 1].
fn noise(k: usize) -> f64 {
    ((k as f64 * 12.9898).sin() * 43758.5453).fract() * 2.0 - 1.0
}

/// Linear least squares `½ Σ (y − Xβ)² / σ²` (rows of X given).
fn linear(x: DMatrix<f64>, y: DVector<f64>, sigma: f64) -> LeastSquares {
    let n = x.ncols();
    let mut obj = LeastSquares::new(n, move |beta: &[f64]| {
        let r = &x * DVector::from_column_slice(beta) - &y;
        let jac = (0..x.nrows() * n).map(|k| x[(k / n, k % n)]).collect();
        (r.as_slice().to_vec(), jac)
    });
    obj.weight = 1.0 / (sigma * sigma);
    obj
}

fn design(cols: &[&dyn Fn(f64) -> f64]) -> DMatrix<f64> {
    let t: Vec<f64> = (0..25).map(|k| -1.2 + 0.1 * k as f64).collect();
    DMatrix::from_fn(t.len(), cols.len(), |k, j| cols[j](t[k]))
}

#[test]
fn cramer_rao_linear_least_squares_matches_closed_form() {
    let sigma = 0.1;
    let x = design(&[&|_| 1.0, &|t| t, &|t| (3.0 * t).cos()]);
    let beta = DVector::from_column_slice(&[1.0, -2.0, 0.5]);
    let y = &x * &beta + DVector::from_fn(x.nrows(), |k, _| sigma * noise(k));
    let xtx = x.transpose() * &x;
    let xtx_inv = xtx.clone().try_inverse().unwrap();
    let ols = &xtx_inv * x.transpose() * &y;
    let mut obj = linear(x, y, sigma);
    let fit = minimize(
        &mut obj,
        &[0.0; 3],
        &Bounds::unbounded(3),
        &Settings::default(),
    )
    .unwrap();
    assert!(fit.converged);
    for i in 0..3 {
        assert!((fit.theta[i] - ols[i]).abs() < 1e-9);
    }
    let cr = fit
        .cramer_rao(&Bounds::unbounded(3), &CramerRaoSettings::default())
        .expect("final derivatives")
        .unwrap();
    let expected = xtx_inv * (sigma * sigma);
    for i in 0..3 {
        for j in 0..3 {
            let e = expected[(i, j)];
            assert!(
                (cr.covariance[i * 3 + j] - e).abs() < 1e-10 * expected[(i, i)],
                "{i},{j}"
            );
            let rho = e / (expected[(i, i)] * expected[(j, j)]).sqrt();
            assert!((cr.correlation[i * 3 + j] - rho).abs() < 1e-10);
        }
        let s = expected[(i, i)].sqrt();
        assert!((cr.sigma[i].unwrap() - s).abs() < 1e-10 * s);
        let rel = cr.relative_sigma[i].unwrap();
        assert!((rel - s / fit.theta[i].abs()).abs() < 1e-10 * rel);
    }
    assert!(cr.at_bound.iter().all(|b| !b));
    assert!(
        cr.condition >= 1.0 && cr.condition < 10.0,
        "{}",
        cr.condition
    );

    // σ relative to θ = 0 is undefined.
    let cr0 = cramer_rao(
        &[0.0, 1.0, 1.0],
        fit.information.as_ref().expect("final derivatives"),
        &[false; 3],
        &Default::default(),
    )
    .unwrap();
    assert!(cr0.relative_sigma[0].is_none() && cr0.relative_sigma[1].is_some());
}

#[test]
fn cramer_rao_flags_nearly_collinear_columns() {
    let x = design(&[&|t| t, &|t| t + 0.01 * (7.0 * t).sin(), &|_| 1.0]);
    let y = &x * DVector::from_column_slice(&[1.0, 1.0, 1.0]);
    let mut obj = linear(x, y, 1.0);
    let fit = minimize(
        &mut obj,
        &[0.0; 3],
        &Bounds::unbounded(3),
        &Settings::default(),
    )
    .unwrap();
    let cr = fit
        .cramer_rao(&Bounds::unbounded(3), &CramerRaoSettings::default())
        .expect("final derivatives")
        .unwrap();
    assert_eq!(cr.correlated_pairs.len(), 1, "{:?}", cr.correlated_pairs);
    let pair = cr.correlated_pairs[0];
    assert_eq!((pair.i, pair.j), (0, 1));
    assert!(pair.rho < -0.9);
    assert!(cr.correlation[2].abs() < 0.1 && cr.correlation[5].abs() < 0.1);
}

#[test]
fn cramer_rao_reports_singular_information() {
    // Second column exactly twice the first.
    let x = design(&[&|t| t, &|t| 2.0 * t, &|t| (3.0 * t).cos()]);
    let info = x.transpose() * &x;
    let info: Vec<f64> = (0..9).map(|k| info[(k / 3, k % 3)]).collect();
    let err = cramer_rao(&[1.0; 3], &info, &[false; 3], &Default::default()).unwrap_err();
    let CramerRaoError::Singular {
        condition,
        weakest_direction,
    } = err
    else {
        panic!("expected singular, got {err:?}");
    };
    assert!(condition > 1e12);
    assert!(weakest_direction[0].abs() > 0.5 && weakest_direction[1].abs() > 0.5);
    assert!(weakest_direction[2].abs() < 1e-6);
    // Excluding one of the collinear parameters (at a bound) removes the singularity.
    assert!(cramer_rao(&[1.0; 3], &info, &[false, true, false], &Default::default()).is_ok());

    // A parameter without any information.
    let none = [1.0, 0.0, 0.0, 0.0];
    let err = cramer_rao(&[1.0, 1.0], &none, &[false; 2], &Default::default()).unwrap_err();
    assert!(
        matches!(err, CramerRaoError::Singular { ref weakest_direction, .. }
        if weakest_direction == &vec![0.0, 1.0])
    );
    // Asymmetric input is not silently symmetrised.
    let asym = [2.0, 1.0, 0.0, 2.0];
    assert!(matches!(
        cramer_rao(&[1.0, 1.0], &asym, &[false; 2], &Default::default()),
        Err(CramerRaoError::Asymmetric { .. })
    ));
}

#[test]
fn cramer_rao_excludes_at_bound_parameters_from_inversion() {
    let i = DMatrix::from_row_slice(3, 3, &[4.0, 1.0, 0.5, 1.0, 3.0, -0.7, 0.5, -0.7, 2.0]);
    let info: Vec<f64> = (0..9).map(|k| i[(k / 3, k % 3)]).collect();
    let cr = cramer_rao(
        &[1.0, 2.0, 3.0],
        &info,
        &[false, true, false],
        &Default::default(),
    )
    .unwrap();
    let free = DMatrix::from_row_slice(2, 2, &[4.0, 0.5, 0.5, 2.0])
        .try_inverse()
        .unwrap();
    for (a, i) in [0, 2].into_iter().enumerate() {
        for (b, j) in [0, 2].into_iter().enumerate() {
            assert!((cr.covariance[i * 3 + j] - free[(a, b)]).abs() < 1e-14);
        }
        assert!(cr.covariance[i * 3 + 1].is_nan() && cr.correlation[3 + i].is_nan());
    }
    assert_eq!(cr.sigma[1], None);
    assert_eq!(cr.relative_sigma[1], None);
}

/// Two phases of y = a + b·t with different noise; `relax` re-estimates each phase's variance
/// from its residuals (paper Eq. 11) and the cost is Eq. 10.
struct Phases {
    t: Vec<f64>,
    y: Vec<f64>,
    phase: Vec<usize>,
    variance: [f64; 2],
}

impl Phases {
    fn new() -> Self {
        let t: Vec<f64> = (0..60).map(|k| 0.05 * k as f64).collect();
        let phase: Vec<usize> = (0..60).map(|k| usize::from(k >= 30)).collect();
        let y = t
            .iter()
            .enumerate()
            .map(|(k, &t)| 1.0 + 0.5 * t + [0.01, 0.5][phase[k]] * noise(k + 7))
            .collect();
        Self {
            t,
            y,
            phase,
            variance: [1.0, 1.0],
        }
    }

    fn residual(&self, theta: &[f64], k: usize) -> f64 {
        self.y[k] - theta[0] - theta[1] * self.t[k]
    }
}

impl Objective for Phases {
    type Error = Infallible;
    fn relax(&mut self, theta: &[f64]) -> Result<bool, Infallible> {
        let mut sum = [0.0; 2];
        let mut count = [0.0; 2];
        for k in 0..self.t.len() {
            sum[self.phase[k]] += self.residual(theta, k).powi(2);
            count[self.phase[k]] += 1.0;
        }
        self.variance = [sum[0] / count[0], sum[1] / count[1]];
        Ok(true)
    }

    fn evaluate(&mut self, theta: &[f64], derivatives: bool) -> Result<Evaluation, Infallible> {
        let mut cost = 0.0;
        let mut g = vec![0.0; 2];
        let mut h = vec![0.0; 4];
        for k in 0..self.t.len() {
            let v = self.variance[self.phase[k]];
            let r = self.residual(theta, k);
            cost += 0.5 * r * r / v + 0.5 * v.ln();
            let dy = [1.0, self.t[k]]; // ∂ŷ/∂θ, r = y − ŷ
            for i in 0..2 {
                g[i] -= dy[i] * r / v;
                for j in 0..2 {
                    h[i * 2 + j] += dy[i] * dy[j] / v;
                }
            }
        }
        Ok(if derivatives {
            Evaluation::with_derivatives(cost, g, h)
        } else {
            Evaluation::cost_only(cost)
        })
    }
}

#[test]
fn relaxation_objective_converges_to_fixed_point() {
    let mut obj = Phases::new();
    // Reference: alternate closed-form weighted least squares and variance re-estimation.
    let (mut theta, mut reference) = (vec![0.0, 0.0], Phases::new());
    for _ in 0..200 {
        reference.relax(&theta).unwrap();
        let x = DMatrix::from_fn(60, 2, |k, j| if j == 0 { 1.0 } else { reference.t[k] });
        let w = DMatrix::from_diagonal(&DVector::from_fn(60, |k, _| {
            1.0 / reference.variance[reference.phase[k]]
        }));
        let y = DVector::from_column_slice(&reference.y);
        let xtw = x.transpose() * w;
        theta = (&xtw * &x)
            .lu()
            .solve(&(xtw * y))
            .unwrap()
            .as_slice()
            .to_vec();
    }
    reference.relax(&theta).unwrap();

    // The alternation converges linearly, so the remaining error is about one step: tighten the
    // step tolerance to check the fixed point closely.
    let settings = Settings {
        step_tolerance: 1e-10,
        ..Settings::default()
    };
    let fit = minimize(&mut obj, &[0.0, 0.0], &Bounds::unbounded(2), &settings).unwrap();
    assert!(fit.converged, "{:?}", fit.status);
    for i in 0..2 {
        assert!(
            (fit.theta[i] - theta[i]).abs() < 1e-10,
            "{:?} vs {theta:?}",
            fit.theta
        );
    }
    for p in 0..2 {
        let v = reference.variance[p];
        assert!((obj.variance[p] - v).abs() < 1e-8 * v, "{:?}", obj.variance);
    }
    assert!(fit.iterations < 20, "{}", fit.iterations);
    // The phase-weighted estimate differs from ordinary least squares here.
    assert!(reference.variance[1] > 100.0 * reference.variance[0]);
    // At fixed relaxation accepted steps decrease the cost, and the relaxation only lowers it
    // further (R_i minimises the cost for fixed θ).
    assert_monotone(&fit);
    for w in fit.log.windows(2).filter(|w| w[0].accepted) {
        assert!(w[1].cost_before <= w[0].cost);
    }
}

/// `½ (ln θ − ln 2)²`, undefined (infinite) for θ ≤ 0.
struct LogFit;

impl Objective for LogFit {
    type Error = Infallible;
    fn evaluate(&mut self, theta: &[f64], _: bool) -> Result<Evaluation, Infallible> {
        let t = theta[0];
        if t <= 0.0 {
            return Ok(Evaluation::cost_only(f64::INFINITY));
        }
        let r = t.ln() - 2f64.ln();
        Ok(Evaluation::with_derivatives(
            0.5 * r * r,
            vec![r / t],
            vec![1.0 / (t * t)],
        ))
    }
}

#[test]
fn non_finite_trial_cost_is_rejected() {
    let fit = minimize(
        &mut LogFit,
        &[10.0],
        &Bounds::unbounded(1),
        &Settings::default(),
    )
    .unwrap();
    assert!(
        fit.log
            .iter()
            .any(|r| r.rejection == Some(Rejection::NonFiniteCost)),
        "{:?}",
        fit.log
    );
    assert!(fit.converged, "{:?}", fit.status);
    assert!((fit.theta[0] - 2.0).abs() < 1e-8);
    assert_monotone(&fit);
}

/// Finite only at its start.
struct Hopeless {
    information: f64,
}

impl Objective for Hopeless {
    type Error = Infallible;
    fn evaluate(&mut self, theta: &[f64], _: bool) -> Result<Evaluation, Infallible> {
        let cost = if theta[0] == 1.0 { 1.0 } else { f64::NAN };
        Ok(Evaluation::with_derivatives(
            cost,
            vec![1.0],
            vec![self.information],
        ))
    }
}

#[test]
fn hopeless_problems_end_in_a_status_not_a_panic() {
    let fit = minimize(
        &mut Hopeless { information: 1.0 },
        &[1.0],
        &Bounds::unbounded(1),
        &Settings::default(),
    )
    .unwrap();
    assert_eq!(fit.status, Status::Stalled);
    assert!(!fit.converged);
    assert_eq!(fit.theta, vec![1.0]);
    assert!(fit.log.iter().all(|r| !r.accepted));

    // An indefinite "information" makes the damped system fail to factor: the QP failure is
    // logged and answered by more damping.
    let fit = minimize(
        &mut Hopeless { information: -1.0 },
        &[1.0],
        &Bounds::unbounded(1),
        &Settings::default(),
    )
    .unwrap();
    assert!(
        matches!(fit.log[0].rejection, Some(Rejection::QpFailed { .. })),
        "{:?}",
        fit.log
    );
    assert!(
        fit.log
            .iter()
            .any(|r| r.rejection == Some(Rejection::NonFiniteCost))
    );
    assert_eq!(fit.status, Status::Stalled);
}

#[test]
fn limits_are_respected() {
    let settings = Settings {
        max_evaluations: 5,
        ..Settings::default()
    };
    let mut obj = rosenbrock();
    let fit = minimize(&mut obj, &[-1.2, 1.0], &Bounds::unbounded(2), &settings).unwrap();
    assert_eq!(fit.status, Status::MaxEvaluations);
    assert!(fit.evaluations <= 5 && obj.evaluations == fit.evaluations);

    let settings = Settings {
        max_iterations: 2,
        ..Settings::default()
    };
    let fit = minimize(
        &mut rosenbrock(),
        &[-1.2, 1.0],
        &Bounds::unbounded(2),
        &settings,
    )
    .unwrap();
    assert_eq!(fit.status, Status::MaxIterations);
    assert_eq!(fit.iterations, 2);
    assert!(!fit.converged);
}

struct NoDerivatives;

impl Objective for NoDerivatives {
    type Error = Infallible;
    fn evaluate(&mut self, _: &[f64], _: bool) -> Result<Evaluation, Infallible> {
        Ok(Evaluation::cost_only(1.0))
    }
}

#[test]
fn invalid_input_is_an_error() {
    let s = Settings::default();
    let b = Bounds {
        lower: vec![0.0, 1.0],
        upper: vec![1.0, 0.0],
    };
    assert!(matches!(
        minimize(&mut rosenbrock(), &[0.5, 0.5], &b, &s),
        Err(LmError::InvalidBounds { index: 1 })
    ));
    let b = Bounds {
        lower: vec![0.0, 0.0],
        upper: vec![1.0, 1.0],
    };
    assert!(matches!(
        minimize(&mut rosenbrock(), &[0.5, 2.0], &b, &s),
        Err(LmError::InvalidStart { index: 1 })
    ));
    assert!(matches!(
        minimize(&mut rosenbrock(), &[0.5], &Bounds::unbounded(2), &s),
        Err(LmError::Dimension { .. })
    ));
    assert!(matches!(
        minimize(&mut NoDerivatives, &[0.5], &Bounds::unbounded(1), &s),
        Err(LmError::MissingDerivatives)
    ));
    assert!(matches!(
        minimize(
            &mut Hopeless { information: 1.0 },
            &[2.0],
            &Bounds::unbounded(1),
            &s
        ),
        Err(LmError::NonFiniteStart)
    ));
    let bad = Settings {
        min_gain_ratio: 1.0,
        ..Settings::default()
    };
    assert!(matches!(
        minimize(&mut rosenbrock(), &[0.5, 0.5], &Bounds::unbounded(2), &bad),
        Err(LmError::InvalidSettings(_))
    ));
}

/// The negative log-likelihood of white residuals in the log standard deviation `η`,
/// `Σ_k (η + ½ e_k² e^{−2η})`, with its Fisher information `2N`; `log_std` says whether η is
/// declared a log standard deviation.
struct WhiteNoise {
    squares: f64,
    count: f64,
    log_std: bool,
}

impl Objective for WhiteNoise {
    type Error = Infallible;
    fn evaluate(&mut self, theta: &[f64], _: bool) -> Result<Evaluation, Infallible> {
        let ratio = self.squares * (-2.0 * theta[0]).exp();
        Ok(Evaluation::with_derivatives(
            self.count * theta[0] + 0.5 * ratio,
            vec![self.count - ratio],
            vec![2.0 * self.count],
        ))
    }

    fn log_std_entries(&self) -> Vec<usize> {
        if self.log_std { vec![0] } else { Vec::new() }
    }
}

#[test]
fn a_white_noise_variance_is_found_in_one_step_in_the_variance() {
    // 1000 residuals of mean square 0.25: the optimum is σ = 0.5, η = ln 0.5.
    let optimum = 0.5f64.ln();
    let settings = Settings {
        cost_tolerance: 1e-14,
        ..Settings::default()
    };
    for start in [3.0f64, 1.1, 0.2] {
        let fit = |log_std| {
            let mut objective = WhiteNoise {
                squares: 250.0,
                count: 1000.0,
                log_std,
            };
            minimize(
                &mut objective,
                &[start.ln()],
                &Bounds::unbounded(1),
                &settings,
            )
            .unwrap()
        };
        let (in_variance, in_log) = (fit(true), fit(false));
        for f in [&in_variance, &in_log] {
            assert!(f.converged, "{:?}", f.status);
            assert!((f.theta[0] - optimum).abs() < 1e-6, "{}", f.theta[0]);
            assert_monotone(f);
        }
        // The first step lands on the optimum up to the damping: λ = 1e-3 shortens δ by 1e-3,
        // which from 6× above leaves the variance 3.5 % high (1 + 2δ = 0.028 + 0.001).
        let first = &in_variance.log[0];
        let landed = (first.step.len() == 1).then(|| start.ln() + variance_step(first.step[0]));
        assert!(
            (landed.unwrap() - optimum).abs() < 0.02,
            "start σ {start}: first step to {landed:?}"
        );
        // In ln σ the Fisher steps fall short from above (or overshoot from below).
        assert!(
            in_variance.iterations + 2 <= in_log.iterations,
            "start σ {start}: {} iterations in the variance, {} in ln σ",
            in_variance.iterations,
            in_log.iterations
        );
    }
}

/// `10 + ½ ((θ₀ − 3)² + 4 (θ₁ + 2)²)` with an information 1.6× too large along θ₀, as a
/// Fisher information can
/// be for data the model does not describe: Gauss-Newton steps close only 1 − 1/1.6 of the
/// distance along θ₀, with the gain ratio at 2 − 1/1.6 = 1.375.
struct OverCurved;

impl Objective for OverCurved {
    type Error = Infallible;
    fn evaluate(&mut self, theta: &[f64], _: bool) -> Result<Evaluation, Infallible> {
        let (a, b) = (theta[0] - 3.0, theta[1] + 2.0);
        Ok(Evaluation::with_derivatives(
            10.0 + 0.5 * (a * a + 4.0 * b * b),
            vec![a, 4.0 * b],
            vec![1.6, 0.0, 0.0, 4.0],
        ))
    }
}

#[test]
fn a_secant_corrects_an_information_too_curved_along_the_steps() {
    let fit = minimize(
        &mut OverCurved,
        &[1.0, 1.0],
        &Bounds::unbounded(2),
        &Settings::default(),
    )
    .unwrap();
    assert!(fit.converged, "{:?}", fit.status);
    assert!(
        (fit.theta[0] - 3.0).abs() < 1e-4 && (fit.theta[1] + 2.0).abs() < 1e-4,
        "{:?}",
        fit.theta
    );
    // Plain Gauss-Newton contracts θ₀'s error by 0.375 a step: 12 steps to a decrease below
    // the cost tolerance (1e-9 here). Two steps show the pattern, the next is corrected.
    assert!(fit.iterations <= 5, "{} iterations", fit.iterations);
    let gains: Vec<f64> = fit.log.iter().map(|r| r.gain_ratio).collect();
    assert!((gains[1] - 1.375).abs() < 0.01, "{gains:?}");
    assert!((gains[gains.len() - 1] - 1.0).abs() < 0.01, "{gains:?}");
    // The information returned for the Cramér-Rao bounds is the objective's, uncorrected.
    assert_eq!(fit.information.as_deref(), Some(&[1.6, 0.0, 0.0, 4.0][..]));
    assert_monotone(&fit);
}

#[test]
fn a_negligible_remaining_decrease_ends_the_run_before_its_step_is_tried() {
    let h = DMatrix::from_diagonal(&DVector::from_column_slice(&[2.0, 5.0]));
    let min = DVector::from_column_slice(&[3.0, -4.0]);
    let run = |decrease_tolerance| {
        let mut obj = Quadratic {
            h: h.clone(),
            min: min.clone(),
        };
        let settings = Settings {
            decrease_tolerance,
            ..Settings::default()
        };
        minimize(&mut obj, &[0.0; 2], &Bounds::unbounded(2), &settings).unwrap()
    };
    // The first step, damped by λ = 1e-3, leaves 49 · 1e-6 of the decrease of 49: below a
    // tenth of 0.01, so the run ends there, without the trial of a second step.
    let early = run(0.01);
    assert!(early.converged, "{:?}", early.status);
    assert_eq!((early.iterations, early.log.len()), (1, 1));
    // The start and the trial (this objective's evaluations carry their derivatives).
    assert_eq!(early.evaluations, 2);
    assert!(early.gradient.is_some());
    // With the relative tolerance alone the run tries a second step, as before.
    let relative = run(0.0);
    assert!(relative.converged && relative.iterations >= 2);
    assert!(relative.evaluations > early.evaluations);
    for (a, b) in early.theta.iter().zip(min.iter()) {
        assert!((a - b).abs() < 0.01, "{:?}", early.theta);
    }
}
