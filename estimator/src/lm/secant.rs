//! The secant correction of the model's curvature along the accepted steps (see [`Secant`]).

use faer::Mat;

use super::Point;

/// Bounds of the curvature ratio `κ` a [`Secant`] corrects by: only a model too curved along
/// the step (its steps too short), by at most 2.5×.
const SECANT_RATIO: std::ops::RangeInclusive<f64> = 0.4..=0.95;
/// Accepted steps in a row whose gain ratio was in this range before a [`Secant`] is made: the
/// decrease under-predicted as a model too curved predicts it (`ρ = 2 − κ` for a quadratic),
/// not the first steps from a far start, where it says nothing about the curvature near the
/// optimum.
const SECANT_GAINS: std::ops::RangeInclusive<f64> = 1.05..=1.6;
const SECANT_AFTER: usize = 2;

/// A rank-one correction of the information along an accepted step `s`, so that the model's
/// curvature there is the one the gradients measured: `H = F + (κ − 1) F s sᵀ F / sᵀ F s` with
/// `κ = sᵀ (g₊ − g) / sᵀ F s`.
///
/// The Fisher information is the expected curvature. Where the data are not what the model
/// says (accelerations taken for gravity, a field that is not uniform), it can differ from the
/// cost's own curvature in some direction, and Gauss-Newton then converges along it only
/// linearly: on BROAD's trial 21 the gain ratio stayed at 1.32-1.37 for seven steps, each closing
/// a third of the distance. The correction touches only the direction of the step (in the
/// F-metric the others keep their curvature) and keeps `H ≥ κ F` positive definite. It is made
/// once the gain ratios have shown the pattern ([`SECANT_GAINS`]), measured again along every
/// later step, and kept while a step measures nothing in [`SECANT_RATIO`] (a step across the
/// direction, which then needs no correction). The Cramér-Rao bounds still use `F`.
struct Secant {
    s: Vec<f64>,
    kappa: f64,
}

impl Secant {
    /// The correction along the step from `previous` to `next`, if it is worth making.
    fn along(previous: &Point, next: &Point) -> Option<Secant> {
        let n = next.theta.len();
        let s: Vec<f64> = (0..n).map(|i| next.theta[i] - previous.theta[i]).collect();
        let sfs = dot(&s, &times(&next.information, &s));
        let sy: f64 = (0..n)
            .map(|i| s[i] * (next.gradient[i] - previous.gradient[i]))
            .sum();
        let kappa = sy / sfs;
        (sfs > 0.0 && SECANT_RATIO.contains(&kappa)).then_some(Secant { s, kappa })
    }

    /// `h` corrected along the step, with `information` its F.
    fn add_to(&self, h: &mut Mat<f64>, information: &Mat<f64>) {
        let fs = times(information, &self.s);
        let sfs = dot(&self.s, &fs);
        if sfs > 0.0 {
            let coef = (self.kappa - 1.0) / sfs;
            for (i, fi) in fs.iter().enumerate() {
                for (j, fj) in fs.iter().enumerate() {
                    h[(i, j)] += coef * fi * fj;
                }
            }
        }
    }
}

/// `F s`.
fn times(f: &Mat<f64>, s: &[f64]) -> Vec<f64> {
    (0..s.len())
        .map(|i| s.iter().enumerate().map(|(j, sj)| f[(i, j)] * sj).sum())
        .collect()
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// When the model's curvature is corrected by a [`Secant`], and by which.
#[derive(Default)]
pub(super) struct CurvatureTracker {
    secant: Option<Secant>,
    /// Accepted steps in a row with a gain ratio in [`SECANT_GAINS`].
    under_predicted: usize,
}

impl CurvatureTracker {
    /// The model's curvature at `point`.
    pub(super) fn curvature(&self, point: &Point) -> Mat<f64> {
        let mut h = point.information.clone();
        if let Some(secant) = &self.secant {
            secant.add_to(&mut h, &point.information);
        }
        h
    }

    /// After the step from `previous` to `next` was accepted with gain ratio `gain`.
    pub(super) fn accepted(&mut self, gain: f64, previous: &Point, next: &Point) {
        self.under_predicted = if SECANT_GAINS.contains(&gain) {
            self.under_predicted + 1
        } else {
            0
        };
        if next.relaxed {
            // A changed cost function: its curvature is measured afresh.
            *self = Self::default();
        } else if self.under_predicted >= SECANT_AFTER || self.secant.is_some() {
            self.secant = Secant::along(previous, next).or(self.secant.take());
        }
    }
}
