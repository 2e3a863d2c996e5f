//! Inputs that were not measured (issue 15): lost samples and a saturated gyro.
//!
//! # Gaps
//! A recording is sampled at its median step `h`. An interval longer than 1.5 `h` lost the
//! samples between: it is bridged with `round(Δt/h) − 1` samples inserted evenly into it, on
//! which nothing is measured, up to [`super::Settings::max_gap`] of missing time (`Δt − h`);
//! a longer gap is an error. The inserted samples keep the RK4 steps at the recording's own
//! step, so the inputs' interpolation, not the integration, is what is unknown. They are
//! internal: the outputs list the bridged gaps, and `attitude.csv` keeps one row per recorded
//! sample.
//!
//! # Saturation
//! A saturated sample of an input (its reading clipped at the sensor's range) is unknown too;
//! the truth lies beyond the clipped value, so the prediction there is held at least at it.
//!
//! # Prediction and its uncertainty
//! On every run of unknown samples of an input, between the known samples `a` and `b`
//! (`T = t_b − t_a`), the input is predicted by the line through `u_a`, `u_b` across a gap, and
//! across a saturated run by the least-squares parabola through the known samples on both
//! flanks (each [`FLANK`] or `T/2` long), held at least at the clipped reading: a line would
//! cut off the peak, which lies beyond the sensor's range by construction.
//!
//! The smoother's noise model, white input noise held over each interval, does not describe an
//! input that is unknown over `T`: the error of the prediction is correlated across the run and its
//! integral, the attitude error it causes, grows like `T^{3/2}` or faster. It is modelled as the
//! rate's deviation from the prediction being a Brownian bridge (a random walk of intensity `q`
//! pinned at both ends, the angular acceleration as white noise): the variance of its integral from
//! `t_a` to `t_a + τ` is `V(τ) = q (τ³/3 − τ⁴/(4T))`, `V(T) = q T³/12`. The intensity at the run's
//! own time scale comes from the recording itself: every window of the same number of intervals of
//! known samples within [`NEIGHBOURHOOD`] of the run is predicted from its ends as the run is, and
//! the mean square `D` of the integrated prediction error (the measured noise at the window's ends
//! included, as at the run's) sets `V(T) = D`. The interval `k → k+1` of the run then gets the
//! extra input variance `(V(τ_{k+1}) − V(τ_k)) / h_k²`, since the smoother maps an input noise `w`
//! held over `h_k` to an angle increment of about `h_k w`
//! ([`crate::smoother::Noise::input_extra_var`]). So the attitude σ grows through the run to the
//! whole `D` after it, which is what the gap costs where nothing measures the attitude again (the
//! heading in flight). Where later measurements pin the attitude, the σ inside the run is
//! conservative: independent increments with this `V` have a larger variance between two pinned
//! ends than the correlated bridge (up to ~1.9× in σ at the run's middle). A clipped peak's
//! predicted excess beyond the clipped readings, `E = ∫ (p − clip) dt`, is an extrapolation beyond
//! what the sensor saw and as uncertain as its size: `E²` is added to `D`.

use telemark_models::Model;

use super::{EstimateError, Recording};

/// An interval is a gap when it is longer than this many median steps.
const GAP_STEPS: f64 = 1.5;
/// The windows that calibrate a run's prediction lie within this of it, s, on each side...
const NEIGHBOURHOOD: f64 = 1.0;
/// ...widened (doubled until the whole recording) while fewer than this many disjoint windows
/// fit.
const MIN_DISJOINT: usize = 5;
/// A clipped peak's parabola is fitted over its flanks, each this long or half the run,
/// whichever is longer, s (at least 3 samples each).
const FLANK: f64 = 0.1;
/// More unknown samples of one input than this fraction of the recording leave too little of
/// the motion measured for an estimate: an error.
pub const MAX_UNKNOWN_FRACTION: f64 = 0.1;

/// What made an input unknown.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UnknownKind {
    /// Samples lost: the whole sample (every input and output) is missing.
    Gap,
    /// The input's reading was clipped at the sensor's range.
    Saturated,
}

impl UnknownKind {
    pub fn name(self) -> &'static str {
        match self {
            Self::Gap => "gap",
            Self::Saturated => "saturated",
        }
    }
}

/// How an unknown stretch of an input was predicted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Prediction {
    /// The line between the known samples at both ends (gaps).
    Linear,
    /// The least-squares parabola through the known samples on both flanks (a clipped peak).
    Quadratic,
}

/// A run of unknown samples of one input, bridged.
#[derive(Debug, Clone, PartialEq)]
pub struct BridgedRun {
    pub kind: UnknownKind,
    /// The model input.
    pub input: usize,
    /// The known samples at both ends, on the bridged time axis (`from < to`); the unknown
    /// ones lie strictly between.
    pub from: usize,
    pub to: usize,
    /// Their times, s.
    pub start: f64,
    pub end: f64,
    pub prediction: Prediction,
    /// `V(T)`: the variance of the integrated prediction error over the run, in the input's
    /// unit times s, squared (rad² for a gyro).
    pub variance: f64,
}

impl BridgedRun {
    /// Samples without the input.
    pub fn unknown(&self) -> usize {
        self.to - self.from - 1
    }
}

/// A recording with its gaps bridged and its unknown inputs predicted.
#[derive(Debug, Clone)]
pub(super) struct Bridged {
    /// On the bridged time axis: inputs complete (predicted where unknown), the other channels
    /// `NaN` on inserted samples.
    pub recording: Recording,
    /// Per sample, whether it was recorded (not inserted into a gap).
    pub recorded: Vec<bool>,
    /// Per sample, whether every input is known (recorded and not saturated).
    pub known: Vec<bool>,
    /// `N × nu` extra input variances of the intervals (empty if nothing was bridged).
    pub extra_var: Vec<f64>,
    pub runs: Vec<BridgedRun>,
}

/// The recording's median sampling step.
pub(super) fn median_step(time: &[f64]) -> f64 {
    let mut steps: Vec<f64> = time.windows(2).map(|w| w[1] - w[0]).collect();
    if steps.is_empty() {
        return f64::NAN;
    }
    let mid = steps.len() / 2;
    *steps.select_nth_unstable_by(mid, f64::total_cmp).1
}

/// Bridges the gaps of `recording` up to `max_gap` s of missing time, and predicts every
/// unknown input of `model` (see the module docs).
pub(super) fn bridge<M: Model + ?Sized>(
    model: &M,
    recording: &Recording,
    max_gap: f64,
) -> Result<Bridged, EstimateError> {
    let time = &recording.time;
    if let Some(k) = (1..time.len())
        .find(|&k| time[k].partial_cmp(&time[k - 1]) != Some(std::cmp::Ordering::Greater))
    {
        return Err(EstimateError::Invalid {
            what: "recording",
            why: format!("time not strictly increasing at sample {k}"),
        });
    }
    let step = median_step(time);
    // The bridged axis: each sample's source (`None` = inserted).
    let mut source: Vec<Option<usize>> = Vec::with_capacity(time.len());
    let mut axis = Vec::with_capacity(time.len());
    for k in 0..time.len() {
        if k > 0 {
            let dt = time[k] - time[k - 1];
            if dt > GAP_STEPS * step {
                let missing = dt - step;
                if missing > max_gap + 0.5 * step {
                    return Err(EstimateError::Gap {
                        from: time[k - 1],
                        to: time[k],
                        missing,
                        max: max_gap,
                    });
                }
                let inserted = ((dt / step).round() as usize).max(2) - 1;
                for j in 1..=inserted {
                    axis.push(time[k - 1] + dt * j as f64 / (inserted + 1) as f64);
                    source.push(None);
                }
            }
        }
        axis.push(time[k]);
        source.push(Some(k));
    }
    let n = axis.len();
    let mut out = Recording::new(axis);
    let inputs = model.inputs();
    let mut known = vec![true; n];
    let mut runs = Vec::new();
    let mut extra_var = Vec::new();
    for channel in &recording.channels {
        let values: Vec<f64> = source
            .iter()
            .map(|s| {
                s.map_or(f64::NAN, |k| {
                    channel.values.get(k).copied().unwrap_or(f64::NAN)
                })
            })
            .collect();
        // A bridged sample is no repeat: it is no reading at all.
        let mut held: Vec<bool> = source
            .iter()
            .map(|s| s.is_some_and(|k| channel.held.get(k).copied().unwrap_or(false)))
            .collect();
        let Some(j) = inputs.iter().position(|v| v.name == channel.name) else {
            out = out
                .with_channel(&channel.name, values)
                .with_held(&channel.name, held);
            continue;
        };
        let kind: Vec<Option<UnknownKind>> = source
            .iter()
            .map(|s| match s {
                None => Some(UnknownKind::Gap),
                Some(k) if channel.saturated.get(*k).copied().unwrap_or(false) => {
                    Some(UnknownKind::Saturated)
                }
                Some(_) => None,
            })
            .collect();
        let unknown = kind.iter().filter(|c| c.is_some()).count();
        if unknown as f64 > MAX_UNKNOWN_FRACTION * n as f64 {
            return Err(EstimateError::TooManyUnknown {
                input: channel.name.clone(),
                unknown,
                samples: n,
            });
        }
        let mut values = values;
        let input_runs = predict(&out.time, &mut values, &kind, j, step);
        for (k, c) in kind.iter().enumerate() {
            known[k] &= c.is_none();
            // A predicted input is no reading of an output that shares its column.
            held[k] |= c.is_some();
        }
        if !input_runs.is_empty() {
            if extra_var.is_empty() {
                extra_var = vec![0.0; n * inputs.len()];
            }
            for run in &input_runs {
                add_bridge_variance(&out.time, run, inputs.len(), &mut extra_var);
            }
        }
        runs.extend(input_runs);
        out = out
            .with_channel(&channel.name, values)
            .with_held(&channel.name, held);
    }
    runs.sort_by_key(|r| (r.from, r.input));
    Ok(Bridged {
        recording: out,
        recorded: source.iter().map(Option::is_some).collect(),
        known,
        extra_var,
        runs,
    })
}

/// Predicts the unknown samples of one input (`kind[k]` set) in `values`, returning its runs.
/// A run at either end of the recording holds the nearest known value.
fn predict(
    time: &[f64],
    values: &mut [f64],
    kind: &[Option<UnknownKind>],
    input: usize,
    step: f64,
) -> Vec<BridgedRun> {
    let n = values.len();
    let known = |k: usize| kind[k].is_none();
    let mut runs = Vec::new();
    let mut k = 0;
    while k < n {
        if known(k) {
            k += 1;
            continue;
        }
        let first = k;
        while k < n && !known(k) {
            k += 1;
        }
        // Unknown samples first..k.
        if first == 0 || k == n {
            let hold = if first == 0 { k } else { first - 1 };
            if hold < n && known(hold) {
                let v = values[hold];
                values[first..k].fill(v);
            }
            continue;
        }
        let (a, b) = (first - 1, k);
        let saturated = kind[first..k].contains(&Some(UnknownKind::Saturated));
        // A clipped peak needs the curvature of its flanks; a gap is bridged by the line.
        let quadratic = if saturated {
            Curve::quadratic(time, values, &known, a, b, step)
        } else {
            None
        };
        let (prediction, curve) = match quadratic {
            Some(c) => (Prediction::Quadratic, c),
            None => (Prediction::Linear, Curve::linear(time, values, a, b)),
        };
        let mut variance = calibrate(time, values, &known, a, b, prediction, step)
            .unwrap_or_else(|| fallback_variance(values, &known, time[b] - time[a]));
        // The predicted excess beyond the clipped readings, integrated.
        let mut excess = 0.0;
        for j in first..k {
            let mut v = curve.at(time[j]);
            if kind[j] == Some(UnknownKind::Saturated) {
                // The truth lies beyond the clipped reading.
                let clipped = values[j];
                let beyond = v * clipped.signum() - clipped.abs();
                if beyond < 0.0 {
                    v = clipped;
                } else {
                    excess += beyond * 0.5 * (time[j + 1] - time[j - 1]);
                }
            }
            values[j] = v;
        }
        // Beyond the sensor's range the peak is an extrapolation of its flanks, as uncertain as
        // its size (without this term the long clipped runs of the tests of issue 15 came out
        // at 2.3 times their σ; with it at 1.0 in mean square).
        variance += excess * excess;
        runs.push(BridgedRun {
            kind: if saturated {
                UnknownKind::Saturated
            } else {
                UnknownKind::Gap
            },
            input,
            from: a,
            to: b,
            start: time[a],
            end: time[b],
            prediction,
            variance,
        });
    }
    runs
}

/// A prediction of an input over a run: `c0 + c1 x + c2 x²`, `x = (t − centre) / scale`.
struct Curve {
    centre: f64,
    scale: f64,
    c: [f64; 3],
}

impl Curve {
    /// The line through the known samples `a` and `b`.
    fn linear(time: &[f64], values: &[f64], a: usize, b: usize) -> Self {
        let (centre, scale) = (0.5 * (time[a] + time[b]), 0.5 * (time[b] - time[a]));
        Self {
            centre,
            scale,
            c: [
                0.5 * (values[a] + values[b]),
                0.5 * (values[b] - values[a]),
                0.0,
            ],
        }
    }

    /// The least-squares parabola through the known samples on both flanks of `a → b`, each
    /// flank [`FLANK`] long or half the run, whichever is longer; `None` with fewer than 3
    /// known samples on either flank.
    fn quadratic(
        time: &[f64],
        values: &[f64],
        known: &dyn Fn(usize) -> bool,
        a: usize,
        b: usize,
        step: f64,
    ) -> Option<Self> {
        let flank = flank_samples(time[b] - time[a], step);
        let before: Vec<usize> = (a.saturating_sub(flank - 1)..=a)
            .filter(|&k| known(k))
            .collect();
        let after: Vec<usize> = (b..(b + flank).min(values.len()))
            .filter(|&k| known(k))
            .collect();
        if before.len() < 3 || after.len() < 3 {
            return None;
        }
        let centre = 0.5 * (time[a] + time[b]);
        let scale = 0.5 * (time[b] - time[a]) + flank as f64 * step;
        let mut normal = nalgebra::Matrix3::<f64>::zeros();
        let mut rhs = nalgebra::Vector3::<f64>::zeros();
        for &k in before.iter().chain(&after) {
            let x = (time[k] - centre) / scale;
            let row = nalgebra::Vector3::new(1.0, x, x * x);
            normal += row * row.transpose();
            rhs += row * values[k];
        }
        let c = normal.cholesky()?.solve(&rhs);
        Some(Self {
            centre,
            scale,
            c: [c[0], c[1], c[2]],
        })
    }

    fn at(&self, t: f64) -> f64 {
        let x = (t - self.centre) / self.scale;
        self.c[0] + x * (self.c[1] + x * self.c[2])
    }
}

/// Samples on each flank of a run of length `span` that fit its parabola.
fn flank_samples(span: f64, step: f64) -> usize {
    ((FLANK.max(0.5 * span) / step).round() as usize).max(3)
}

/// The mean square of the integrated error of `prediction` over the windows of the recording's
/// known samples that span as many intervals as the run `a → b`, within [`NEIGHBOURHOOD`] of it
/// (widened until [`MIN_DISJOINT`] disjoint ones fit), times `ν/(ν − 2)` for `ν` disjoint
/// windows: a variance estimated from `ν` samples predicts a new one as Student's t, whose
/// variance is that much larger (without it the σ of flight gaps came out 15 % small). `None`
/// if too few fit anywhere.
fn calibrate(
    time: &[f64],
    values: &[f64],
    known: &dyn Fn(usize) -> bool,
    a: usize,
    b: usize,
    prediction: Prediction,
    step: f64,
) -> Option<f64> {
    let n = values.len();
    let len = b - a;
    let margin = match prediction {
        Prediction::Linear => 0,
        Prediction::Quadratic => flank_samples(time[b] - time[a], step) - 1,
    };
    // Windows `i..=i+len` with `margin` known samples on each side.
    let mut prefix = vec![0usize; n + 1];
    for k in 0..n {
        prefix[k + 1] = prefix[k] + usize::from(known(k));
    }
    let all_known = |lo: usize, hi: usize| prefix[hi] - prefix[lo] == hi - lo;
    let usable: Vec<usize> = (margin..n.saturating_sub(len + margin))
        .filter(|&i| all_known(i - margin, i + len + margin + 1))
        .collect();
    let centre = 0.5 * (time[a] + time[b]);
    let mut reach = NEIGHBOURHOOD + 0.5 * (time[b] - time[a]);
    loop {
        let chosen: Vec<usize> = usable
            .iter()
            .copied()
            .filter(|&i| (0.5 * (time[i] + time[i + len]) - centre).abs() <= reach)
            .collect();
        // Overlapping windows are not independent: count the disjoint ones.
        let mut disjoint = 0;
        let mut free_from = 0;
        for &i in &chosen {
            if i >= free_from {
                disjoint += 1;
                free_from = i + len;
            }
        }
        let whole = reach > time[n - 1] - time[0];
        if disjoint >= MIN_DISJOINT || (whole && disjoint >= 3) {
            let sum: f64 = chosen
                .iter()
                .map(|&i| window_error(time, values, known, i, i + len, prediction, step).powi(2))
                .sum();
            let nu = disjoint as f64;
            return Some(sum / chosen.len() as f64 * nu / (nu - 2.0));
        }
        if whole {
            return None;
        }
        reach *= 2.0;
    }
}

/// `∫ (u − prediction) dt` over the known window `i → j`, predicted from outside it as a run
/// would be (trapezoidal rule on the samples).
fn window_error(
    time: &[f64],
    values: &[f64],
    known: &dyn Fn(usize) -> bool,
    i: usize,
    j: usize,
    prediction: Prediction,
    step: f64,
) -> f64 {
    let curve = match prediction {
        Prediction::Linear => Curve::linear(time, values, i, j),
        Prediction::Quadratic => Curve::quadratic(time, values, known, i, j, step)
            .unwrap_or_else(|| Curve::linear(time, values, i, j)),
    };
    let err = |k: usize| values[k] - curve.at(time[k]);
    (i..j)
        .map(|k| 0.5 * (err(k) + err(k + 1)) * (time[k + 1] - time[k]))
        .sum()
}

/// Without any window to learn from: the input's spread over the recording's known samples,
/// integrated over the run's length `span`.
fn fallback_variance(values: &[f64], known: &dyn Fn(usize) -> bool, span: f64) -> f64 {
    let v: Vec<f64> = (0..values.len())
        .filter(|&k| known(k))
        .map(|k| values[k])
        .collect();
    if v.len() < 2 {
        return 0.0;
    }
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (v.len() - 1) as f64;
    var * span * span
}

/// Adds the run's extra input variance to its intervals (see the module docs).
fn add_bridge_variance(time: &[f64], run: &BridgedRun, nu: usize, extra: &mut [f64]) {
    let span = run.end - run.start;
    let q = 12.0 * run.variance / span.powi(3);
    let cumulative = |tau: f64| q * (tau.powi(3) / 3.0 - tau.powi(4) / (4.0 * span));
    for k in run.from..run.to {
        let (t0, t1) = (time[k] - run.start, time[k + 1] - run.start);
        let h = time[k + 1] - time[k];
        extra[k * nu + run.input] += (cumulative(t1) - cumulative(t0)).max(0.0) / (h * h);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The extra variances of a run integrate (times `h²`) to its `V(T)`, and grow towards its
    /// later part as the bridge's `V(τ)`.
    #[test]
    fn the_bridge_variance_sums_to_the_run_variance() {
        let time: Vec<f64> = (0..40).map(|k| 0.01 * k as f64).collect();
        let run = BridgedRun {
            kind: UnknownKind::Gap,
            input: 1,
            from: 5,
            to: 35,
            start: time[5],
            end: time[35],
            prediction: Prediction::Linear,
            variance: 2.5e-3,
        };
        let mut extra = vec![0.0; 40 * 2];
        add_bridge_variance(&time, &run, 2, &mut extra);
        let total: f64 = (0..39).map(|k| extra[k * 2 + 1] * 1e-4).sum();
        assert!((total / run.variance - 1.0).abs() < 1e-9, "{total}");
        assert!((0..40).all(|k| extra[k * 2] == 0.0));
        assert!((0..5).chain(35..40).all(|k| extra[k * 2 + 1] == 0.0));
        // V'(τ) = q τ² (1 − τ/T) peaks at 2T/3, the interval from τ = 0.19 s or 0.2 s.
        let peak = (5..35).max_by(|&a, &b| extra[a * 2 + 1].total_cmp(&extra[b * 2 + 1]));
        assert!(matches!(peak, Some(24 | 25)), "{peak:?}");
    }
}
