//! Correlated measurement errors (issue 12): the σ of an estimate whose readings' errors are
//! not white.
//!
//! The smoother takes every reading's error as independent. On a real recording in motion
//! they are not: a body's acceleration, read as noise about gravity, and a field's
//! inhomogeneity along the sensor's path persist for tens to hundreds of samples (on BROAD's
//! trial 21 the accelerometer's and the magnetometer's innovations stay correlated for 50-100
//! samples of 3.5 ms). The likelihood then counts `N` readings where there is the information
//! of about `N / κ`, with `κ = 1 + 2 Σ_l ρ_l` the integrated autocorrelation of the
//! innovations, and its σ are too small by about `√κ`.
//!
//! The correction: κ of every measured output's noise parameter from its normalised
//! innovations (Geyer's initial monotone sequence estimator, which needs no window length),
//! and the error covariance of the fit's smoother when each such reading carries κ times the
//! variance it was given (see [`corrected`]). The estimate itself is the fit's; only its σ
//! change. The filter follows a slow error of its readings into its states, which whitens
//! its innovations: their κ is smaller than the readings' (0.14-1.0 of it, a third in the
//! median, on simulated AR(1) errors with κ = 66). So κ is taken again from the innovations of the smoother with
//! the variances κ times larger, which follows them less, until it settles
//! ([`KAPPA_SETTLED`], at most [`KAPPA_ROUNDS`] rounds; on those simulated errors this
//! brings κ to 0.35-2.8 of the readings', 0.6 in the median). On white innovations κ is 1
//! within its sampling error, and is taken as 1 below 1 (the white model is then not
//! overconfident). A slow wander at rest need not settle: the less the smoother follows it,
//! the more of it its innovations show.
//!
//! One part of a three-axis sensor's error the filter cannot follow at all: the part along
//! its reading, since turning the attitude does not change a reading's norm. Its κ is the
//! readings' own, and each axis' κ is at least that (`along_reading_series`; on the simulated
//! errors above κ becomes 0.75-2.7 of the readings', 0.8 in the median, and the RMS of
//! error/σ 1.15 instead of 1.34). That the error across the reading persists as long as the
//! error along it is an assumption, an isotropic error: on BROAD the field's inhomogeneity,
//! the readings rotated by the optical truth, has nearly the same spread along and across
//! the field (0.76, 0.81, 0.77 µT east, north, up on trial 02), its slow part more along it;
//! the body's acceleration is not isotropic, and there the innovations' own κ is the larger
//! (see README).

use telemark_models::Model;

use super::objective::MlObjective;
use super::{EstimateError, Setup, covariance_or_zero};
use crate::lm::CramerRaoSettings;
use crate::smoother::linalg;

/// At most this many rounds of κ from the innovations of the smoother with the variances κ
/// times larger (see the module docs).
const KAPPA_ROUNDS: usize = 5;
/// κ has settled when no entry changes by more than this fraction in a round.
const KAPPA_SETTLED: f64 = 0.1;

/// The largest relative change of a variance in the difference that gives the readings' share
/// of the smoothed covariance: small enough that the smoother's covariance is linear in the
/// variances over it (second-order terms 1 % of the first), large enough for the difference to
/// stand above rounding.
const VARIANCE_STEP: f64 = 0.1;

/// The correction of an estimate's σ for correlated measurement errors
/// ([`super::Settings::correlated_errors`]).
#[derive(Debug, Clone)]
pub struct ErrorCorrelation {
    /// κ of every noise parameter, in the order of the noise layout's parameters; `None` for
    /// an input's noise and the pseudo attitude's, which have no readings of their own.
    pub kappa: Vec<Option<f64>>,
    /// The parameters' σ with the correction (the fit's Cramér-Rao σ stay in the estimate's
    /// `sigma`), `None` where there is none.
    pub sigma: Vec<Option<f64>>,
}

/// What the correction of the fit at `theta` on `setup` (whose objective `obj` is) found, the
/// parameters' covariance for the states' spread, and the readings' share to add to each
/// sample's covariance (each sample's lower triangle, empty if none).
///
/// The smoother's error is linear in the noise it was given, with its gains fixed; so with
/// the readings of noise parameter `a` carrying `κ_a` times the variance it assumed, its error
/// covariance is `P^s + Σ_a (κ_a − 1) ∂P^s/∂s_a`, `s_a` a factor on that variance. The smoother
/// is optimal, so the change of its gains does not enter this derivative (as the Joseph form is
/// stationary in the gain), and the smoother with re-optimised gains gives it: one central
/// difference along `κ − 1`. The parameters' covariance is the Cramér-Rao bound with the
/// variances `κ` times larger (the information of `N / κ` readings), carried to the states
/// as `J C Jᵀ`.
#[allow(clippy::type_complexity)]
pub(super) fn corrected<M: Model + ?Sized>(
    obj: &mut MlObjective<'_, M>,
    setup: &Setup,
    theta: &[f64],
    settings: &CramerRaoSettings,
) -> Result<(ErrorCorrelation, Vec<f64>, Vec<f64>), EstimateError> {
    let along_reading: Vec<Option<f64>> = obj
        .along_reading_series(theta)?
        .iter()
        .map(|s| s.as_deref().map(integrated_autocorrelation))
        .collect();
    let mut kappa = vec![1.0; setup.noise.parameters.len()];
    for _ in 0..KAPPA_ROUNDS {
        let series = obj.innovation_series(&scaled(setup, theta, &kappa))?;
        let next: Vec<f64> = series
            .iter()
            .zip(&along_reading)
            .map(|(s, along)| integrated_autocorrelation(s).max(along.unwrap_or(1.0)))
            .collect();
        let settled = next
            .iter()
            .zip(&kappa)
            .all(|(a, b)| (a / b - 1.0).abs() < KAPPA_SETTLED);
        kappa = next;
        if settled {
            break;
        }
    }
    let at_bound = setup.bounds.at_bound(theta);
    let cramer_rao = obj.bounds_at(&scaled(setup, theta, &kappa), &at_bound, settings);
    let cov = covariance_or_zero(cramer_rao.as_ref().ok(), theta.len());
    let excess: Vec<f64> = kappa.iter().map(|k| k - 1.0).collect();
    let largest = excess.iter().cloned().fold(0.0, f64::max);
    let readings_share = if largest > 0.0 {
        let step = VARIANCE_STEP / largest;
        let factors =
            |sign: f64| -> Vec<f64> { excess.iter().map(|v| 1.0 + sign * step * v).collect() };
        // The difference is taken in the first run's buffer: two arrays of `N` triangles, not
        // three.
        let mut share = obj.smoothed_covariances(&scaled(setup, theta, &factors(1.0)))?;
        let minus = obj.smoothed_covariances(&scaled(setup, theta, &factors(-1.0)))?;
        for (p, m) in share.iter_mut().zip(&minus) {
            *p = (*p - m) / (2.0 * step);
        }
        drop(minus);
        let nx = setup.nx;
        let (mut whole, mut scratch) = (vec![0.0; nx * nx], vec![0.0; nx * nx]);
        for block in share.chunks_exact_mut(linalg::triangle_len(nx)) {
            linalg::unpack_symmetric(block, nx, &mut whole);
            // Positive definite (nearly every sample): nothing to clip, no decomposition.
            scratch.copy_from_slice(&whole);
            if linalg::cholesky(&mut scratch, nx).is_none() {
                positive_part(&mut whole, nx);
                linalg::pack_lower(&whole, nx, block);
            }
        }
        share
    } else {
        Vec::new()
    };
    let sigma = match cramer_rao {
        Ok(c) => c.sigma,
        Err(_) => vec![None; theta.len()],
    };
    let kappa = setup
        .noise
        .parameters
        .iter()
        .zip(kappa)
        .map(|(p, k)| p.target.is_measured_output().then_some(k))
        .collect();
    Ok((ErrorCorrelation { kappa, sigma }, cov, readings_share))
}

/// Replaces the symmetric `n × n` matrix `m` by its positive semidefinite part (negative
/// eigenvalues set to 0). A variance's share is positive semidefinite; the difference of two
/// extended smoothers also holds their different linearisation points, which where the
/// covariance is tiny (at rest) can leave a negative part.
fn positive_part(m: &mut [f64], n: usize) {
    let matrix = nalgebra::DMatrix::from_row_slice(n, n, m);
    let eigen = nalgebra::SymmetricEigen::new(0.5 * (&matrix + matrix.transpose()));
    if eigen.eigenvalues.iter().all(|&v| v >= 0.0) {
        return;
    }
    let clipped = nalgebra::DVector::from_iterator(n, eigen.eigenvalues.iter().map(|v| v.max(0.0)));
    let positive = &eigen.eigenvectors
        * nalgebra::DMatrix::from_diagonal(&clipped)
        * eigen.eigenvectors.transpose();
    for i in 0..n {
        for j in 0..n {
            m[i * n + j] = positive[(i, j)];
        }
    }
}

/// θ with the variance of every noise parameter's σ times its factor (`η = ln σ`).
fn scaled(setup: &Setup, theta: &[f64], factors: &[f64]) -> Vec<f64> {
    let mut out = theta.to_vec();
    for (a, f) in factors.iter().enumerate() {
        out[setup.noise.first + a] += 0.5 * f.ln();
    }
    out
}

/// The integrated autocorrelation `κ = 1 + 2 Σ_{l≥1} ρ_l` of `series` (in order, mean
/// removed), by Geyer's (1992) initial monotone sequence: the pair sums
/// `Γ_m = ρ_{2m} + ρ_{2m+1}` are summed while positive, each at most the previous one,
/// `κ = 2 Σ_m Γ_m − 1`. At least 1; 1 for fewer than 4 values or a constant series.
pub(super) fn integrated_autocorrelation(series: &[f64]) -> f64 {
    let n = series.len();
    if n < 4 {
        return 1.0;
    }
    let mean = series.iter().sum::<f64>() / n as f64;
    let centred: Vec<f64> = series.iter().map(|v| v - mean).collect();
    let autocovariance =
        |lag: usize| -> f64 { dot(&centred[..n - lag], &centred[lag..]) / n as f64 };
    let variance = autocovariance(0);
    if variance <= 0.0 || !variance.is_finite() {
        return 1.0;
    }
    let mut sum = 0.0;
    let mut previous = f64::INFINITY;
    let mut lag = 0;
    while lag + 1 < n / 2 {
        let rho_even = if lag == 0 {
            1.0
        } else {
            autocovariance(lag) / variance
        };
        let pair = (rho_even + autocovariance(lag + 1) / variance).min(previous);
        if pair <= 0.0 {
            break;
        }
        sum += pair;
        previous = pair;
        lag += 2;
    }
    (2.0 * sum - 1.0).max(1.0)
}

/// `Σ a_i b_i`, four sums at once so that the compiler vectorises it.
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0; 4];
    let (a4, b4) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = a4
        .remainder()
        .iter()
        .zip(b4.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (x, y) in a4.zip(b4) {
        for i in 0..4 {
            acc[i] += x[i] * y[i];
        }
    }
    acc.iter().sum::<f64>() + tail
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A first-order autoregression `x_k = φ x_{k−1} + e_k` (fixed seed): its integrated
    /// autocorrelation is `(1 + φ) / (1 − φ)` in closed form.
    fn ar1(phi: f64, n: usize, seed: u64) -> Vec<f64> {
        let mut state = seed;
        let mut uniform = || {
            // SplitMix64.
            state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut x = 0.0;
        (0..n)
            .map(|_| {
                // Box-Muller.
                let (u, v) = (uniform().max(1e-300), uniform());
                let e = (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos();
                x = phi * x + e;
                x
            })
            .collect()
    }

    #[test]
    fn the_integrated_autocorrelation_of_an_ar1_is_its_closed_form() {
        for (phi, tolerance) in [(0.0, 0.05), (0.5, 0.1), (0.9, 0.15), (0.98, 0.25)] {
            let kappa = integrated_autocorrelation(&ar1(phi, 200_000, 7));
            let exact = (1.0 + phi) / (1.0 - phi);
            assert!(
                (kappa / exact - 1.0).abs() < tolerance,
                "φ = {phi}: κ = {kappa}, closed form {exact}"
            );
        }
    }

    #[test]
    fn white_or_anticorrelated_series_count_as_independent() {
        let white = ar1(0.0, 50_000, 11);
        assert!((integrated_autocorrelation(&white) - 1.0).abs() < 0.05);
        // Anticorrelated (κ = 1/3 in closed form) is not made more informative than white.
        assert_eq!(integrated_autocorrelation(&ar1(-0.5, 50_000, 3)), 1.0);
        assert_eq!(integrated_autocorrelation(&[1.0, 1.0, 1.0, 1.0, 1.0]), 1.0);
        assert_eq!(integrated_autocorrelation(&[1.0, 2.0]), 1.0);
    }
}
