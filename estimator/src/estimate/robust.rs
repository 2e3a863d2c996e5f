//! Magnetic disturbances (issue 15): samples whose sensor innovation lies far outside its
//! predicted distribution are excluded by iterated χ² gating.
//!
//! Steel in an in-run tower, floodlights or a binding add a local field for a second or two.
//! The model has no term for it, so the fit bends the attitude and the sensor parameters
//! towards it, and with the noise estimated it inflates the magnetometer's σ until the
//! disturbance looks like noise. The rule:
//!
//! 1. After a fit, every sample with sensor readings (the measured outputs, not the pseudo
//!    attitude) gets its normalised innovation squared `d_k = ν_kᵀ S_k⁻¹ ν_k` from the filter's
//!    prediction, `S_k = H P_{k|k−1} Hᵀ + R` (also on samples already excluded, against their
//!    readings): χ² with `m_k` degrees of freedom where the model explains the readings.
//! 2. A sample is flagged if `d_k` exceeds the χ² quantile at `1 −` [`SEED_PROBABILITY`], and
//!    a flagged stretch grows over its neighbours while theirs exceed the quantile at
//!    `1 −` [`GROW_PROBABILITY`] (a disturbance rises and falls smoothly; its flanks are less
//!    extreme than its middle).
//! 3. The flagged samples' sensor readings are excluded and the fit is refined from where it
//!    stood; steps 1-3 repeat until the flagged set no longer changes (at most [`MAX_ROUNDS`]),
//!    or until a refit decreases the cost by less than the optimiser's decrease tolerance: the
//!    estimate has settled, and further rounds would only extend the stretches over their
//!    flanks.
//!
//! On a clean recording of `N` samples the first step flags anything with probability about
//! `N · 1e-7` (0.05 % for a 45 s jump at 100 Hz). More than [`MAX_FLAGGED`] of the samples
//! flagged is not a disturbance but a fit that does not explain the data (a local minimum):
//! nothing is excluded, and the fit is judged as it is.

use super::consistency::chi2_upper_quantile;

/// Probability under the model that a sample starts a flagged stretch.
pub const SEED_PROBABILITY: f64 = 1e-7;
/// Probability under the model that a neighbouring sample extends it.
pub const GROW_PROBABILITY: f64 = 1e-2;
/// At most this many rounds of gating and refitting.
pub const MAX_ROUNDS: usize = 4;
/// Above this fraction of the samples flagged, nothing is excluded (see the module docs).
pub const MAX_FLAGGED: f64 = 0.2;

/// A stretch of samples whose sensor readings were excluded as a disturbance.
#[derive(Debug, Clone, PartialEq)]
pub struct Disturbance {
    /// First and last flagged sample (inclusive), on the estimate's time axis.
    pub first: usize,
    pub last: usize,
    /// Their times, s.
    pub start: f64,
    pub end: f64,
    /// Samples whose readings were excluded.
    pub samples: usize,
    /// The largest normalised innovation squared among them, at the final fit.
    pub peak: f64,
}

/// The flags of the rule's step 2 from every sample's `(d_k, m_k)` (`None`: no readings).
pub(super) fn flag(nis: &[Option<(f64, usize)>]) -> Vec<bool> {
    let threshold = |m: usize, p: f64| chi2_upper_quantile(m as f64, p);
    let mut seeds: Vec<[f64; 2]> = vec![[f64::INFINITY; 2]; 64];
    let mut limits = |m: usize| {
        let l = &mut seeds[m.min(63)];
        if l[0].is_infinite() {
            *l = [
                threshold(m, SEED_PROBABILITY),
                threshold(m, GROW_PROBABILITY),
            ];
        }
        *l
    };
    let n = nis.len();
    let exceeds = |k: usize, which: usize, limits: &mut dyn FnMut(usize) -> [f64; 2]| {
        nis[k].is_some_and(|(d, m)| m > 0 && d > limits(m)[which])
    };
    let mut flags = vec![false; n];
    for k in 0..n {
        if flags[k] || !exceeds(k, 0, &mut limits) {
            continue;
        }
        flags[k] = true;
        // Grow both ways over samples above the lower threshold; samples without readings
        // (inserted into a gap) neither stop nor extend a stretch.
        for dir in [-1isize, 1] {
            let mut j = k as isize + dir;
            while j >= 0 && (j as usize) < n {
                let ju = j as usize;
                match nis[ju] {
                    None => {}
                    Some(_) if exceeds(ju, 1, &mut limits) => flags[ju] = true,
                    Some(_) => break,
                }
                j += dir;
            }
        }
    }
    flags
}

/// The flagged stretches as intervals (samples without readings inside a stretch join it).
pub(super) fn stretches(
    flags: &[bool],
    nis: &[Option<(f64, usize)>],
    time: &[f64],
) -> Vec<Disturbance> {
    let mut out: Vec<Disturbance> = Vec::new();
    let mut open: Option<Disturbance> = None;
    for k in 0..flags.len() {
        if flags[k] {
            let d = nis[k].map_or(0.0, |(d, _)| d);
            match &mut open {
                Some(s) => {
                    s.last = k;
                    s.end = time[k];
                    s.samples += 1;
                    s.peak = s.peak.max(d);
                }
                None => {
                    open = Some(Disturbance {
                        first: k,
                        last: k,
                        start: time[k],
                        end: time[k],
                        samples: 1,
                        peak: d,
                    })
                }
            }
        } else if nis[k].is_some()
            && let Some(s) = open.take()
        {
            out.push(s);
        }
    }
    out.extend(open);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stretch_grows_over_its_flanks_and_across_inserted_samples() {
        let seed = chi2_upper_quantile(3.0, SEED_PROBABILITY);
        let grow = chi2_upper_quantile(3.0, GROW_PROBABILITY);
        let d = |v: f64| Some((v, 3));
        let nis = vec![
            d(1.0),
            d(grow + 1.0), // flank
            None,          // inserted into a gap
            d(seed + 1.0), // seed
            d(grow + 0.5), // flank
            d(grow - 0.5), // below: ends the stretch
            d(grow + 2.0), // not connected to a seed: not flagged
            d(2.0),
        ];
        let flags = flag(&nis);
        assert_eq!(flags, [false, true, false, true, true, false, false, false]);
        let time: Vec<f64> = (0..8).map(|k| 0.01 * k as f64).collect();
        let s = stretches(&flags, &nis, &time);
        assert_eq!(s.len(), 1);
        assert_eq!((s[0].first, s[0].last, s[0].samples), (1, 4, 3));
        assert_eq!(s[0].peak, seed + 1.0);
        // Nothing above the seed threshold: nothing flagged.
        assert!(flag(&[d(grow + 5.0), d(seed - 0.1)]).iter().all(|f| !f));
    }
}
