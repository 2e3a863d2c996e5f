//! The white noise of a channel seen in its own readings: the residuals of degree-5 polynomial
//! fits over disjoint 12-sample windows, where the motion is smooth at the window's scale (see
//! the module docs of `estimate::noise`).

use super::WhiteNoiseTerms;

/// Samples per window of the white-noise fit, and the degree of the polynomial that takes the
/// motion out of each window (see the module docs).
const WINDOW: usize = 12;
const DEGREE: usize = 5;
/// Degrees of freedom of a window's residual.
const WINDOW_DOF: usize = WINDOW - DEGREE - 1;
/// The median of χ² with [`WINDOW_DOF`] degrees of freedom.
const WINDOW_CHI2_MEDIAN: f64 = 5.348_120_627_447_12;
/// A window whose residual exceeds this many times σ² of the guess (the χ²₆ quantile at
/// 1 − 1e-7) holds motion the polynomial cannot follow (an impact), not noise.
const WINDOW_GATE: f64 = 46.9;

/// An orthonormal basis of the polynomials of degree ≤ [`DEGREE`] on [`WINDOW`] evenly spaced
/// points (`WINDOW × (DEGREE + 1)`, column-major): a window's residual sum of squares is
/// `‖z‖² − ‖Qᵀz‖²`.
fn polynomial_basis() -> nalgebra::DMatrix<f64> {
    let centre = (WINDOW as f64 - 1.0) / 2.0;
    let vandermonde = nalgebra::DMatrix::from_fn(WINDOW, DEGREE + 1, |i, j| {
        ((i as f64 - centre) / centre).powi(j as i32)
    });
    vandermonde.qr().q()
}

/// The residual sum of squares of a polynomial fit over each disjoint window of [`WINDOW`]
/// evenly spaced (within 1 %), finite samples that `take` selects, `value(k)` the channel.
fn window_residuals(
    time: &[f64],
    value: impl Fn(usize) -> f64,
    take: impl Fn(usize) -> bool,
) -> Vec<f64> {
    let q = polynomial_basis();
    let mut out = Vec::new();
    let mut z = [0.0; WINDOW];
    let mut k = 0;
    while k + WINDOW <= time.len() {
        let h = time[k + 1] - time[k];
        let usable = (k..k + WINDOW).all(|j| {
            take(j)
                && value(j).is_finite()
                && (j == k || (time[j] - time[j - 1] - h).abs() <= 0.01 * h)
        });
        if !usable {
            k += 1;
            continue;
        }
        for (i, zi) in z.iter_mut().enumerate() {
            *zi = value(k + i);
        }
        let total: f64 = z.iter().map(|v| v * v).sum();
        let fitted: f64 = (0..=DEGREE)
            .map(|c| {
                let dot: f64 = (0..WINDOW).map(|i| q[(i, c)] * z[i]).sum();
                dot * dot
            })
            .sum();
        out.push((total - fitted).max(0.0));
        k += WINDOW;
    }
    out
}

/// Robust white-noise σ of a channel from the residuals of polynomial fits over short windows
/// of the samples `take` selects (see the module docs), or `None` with fewer than 5 windows.
/// Values are read as `value(k)`.
pub(crate) fn white_noise_std(
    time: &[f64],
    value: impl Fn(usize) -> f64,
    take: impl Fn(usize) -> bool,
) -> Option<f64> {
    let mut rss = window_residuals(time, &value, &take);
    if rss.len() < 5 {
        return None;
    }
    let mid = rss.len() / 2;
    let (_, median, _) = rss.select_nth_unstable_by(mid, f64::total_cmp);
    let sigma = (*median / WINDOW_CHI2_MEDIAN).sqrt();
    // A quantised, quiet channel can have a zero median: its noise is at least the
    // quantisation's, step/√12.
    let smallest_step = (1..time.len())
        .filter(|&k| take(k) && take(k - 1))
        .map(|k| (value(k) - value(k - 1)).abs())
        .filter(|s| *s > 0.0)
        .fold(f64::INFINITY, f64::min);
    let floor = if smallest_step.is_finite() {
        smallest_step / 12f64.sqrt()
    } else {
        0.0
    };
    let sigma = sigma.max(floor);
    (sigma > 0.0).then_some(sigma)
}

/// The white-noise terms of some channels over the samples `take` selects (see
/// [`WhiteNoiseTerms`]): the windows' residuals, disjoint and so independent, each χ² with
/// [`WINDOW_DOF`] degrees of freedom times σ². Windows beyond [`WINDOW_GATE`] times the guess's
/// σ² are left out. `value(c, k)` is channel `c` (of `channels`) at sample `k`.
pub(super) fn white_noise_terms(
    time: &[f64],
    channels: usize,
    value: impl Fn(usize, usize) -> f64,
    take: impl Fn(usize) -> bool,
    sigma_guess: f64,
) -> WhiteNoiseTerms {
    let gate = WINDOW_GATE * sigma_guess * sigma_guess;
    let mut terms = WhiteNoiseTerms {
        sum_sq: 0.0,
        count: 0,
    };
    for c in 0..channels {
        for rss in window_residuals(time, |k| value(c, k), &take) {
            if rss <= gate {
                terms.sum_sq += rss;
                terms.count += WINDOW_DOF;
            }
        }
    }
    terms
}
