//! `telemark score`: an orientation estimate against optical truth with the error metric of the
//! BROAD benchmark (Laidig et al. 2021, `calculateRMSE` of its example code, as
//! `data/broad/README.md` describes it). For each sample with movement = 1 and a truth, the
//! error quaternion `e = q_est ⊗ q_truth⁻¹` (in the truth's global frame) gives the total error
//! `2 acos |e_w|`, the heading error `2 atan |e_z / e_w|` (about the vertical) and the
//! inclination error `2 acos √(e_w² + e_z²)`; each is a root mean square in degrees. With the
//! estimate's `orientation_std.csv` the same samples give RMS(error / reported σ): about 1 when
//! the σ are honest.
//!
//! A diagnostic beside the benchmark's figures: the mean signed heading error over the samples
//! at rest (movement = 0) with a truth. The benchmark's north is a convention of its optical
//! frame; an estimate whose north is the calibrated field's differs from it by a constant there,
//! which adds to every heading error. The scores with that constant turned out are given too,
//! never in place of the benchmark's.
//!
//! A second diagnostic: the truth's clock. An optical system and an IMU sampled by different
//! devices may be offset by a few milliseconds, and against a truth offset by one sample an
//! estimate's error in fast motion grows by the rotation in that sample (2.8° at 14 rad/s and
//! 285.7 Hz). The estimate at sample k is scored against the truth of `k − lag` (interpolated
//! between samples) for lags from −4 to 4 samples in quarter samples, over the movement samples
//! whose truth has no gap within 5 samples, and the lag with the least total RMSE is reported
//! with its figures: how much of an error is the clocks', never the benchmark's figure.

use std::path::Path;

use anyhow::{Context, Result, bail};
use serde::Serialize;

use crate::formats::read_bytes;
use crate::jumps::inputs::column_indices;

/// The frame of the truth quaternions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TruthFrame {
    /// East-north-up (BROAD's global frame), with magnetic north.
    Enu,
    /// North-east-down, as the estimate.
    Ned,
}

impl std::str::FromStr for TruthFrame {
    type Err = anyhow::Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "enu" => Ok(Self::Enu),
            "ned" => Ok(Self::Ned),
            other => bail!("truth frame `{other}`: expected enu or ned"),
        }
    }
}

/// One error measure: its RMS and the RMS of the error over its reported σ.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Measure {
    pub rmse_deg: f64,
    /// `None` without `orientation_std.csv`.
    pub rms_normalised: Option<f64>,
}

/// The score of one estimate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Score {
    pub samples: usize,
    pub total: Measure,
    pub heading: Measure,
    pub inclination: Measure,
    /// Mean signed heading error at rest, degrees (`None` without a truth at rest).
    pub rest_heading_offset_deg: Option<f64>,
    /// Total and heading RMSE, degrees, with that offset turned out of the estimate.
    pub total_without_offset_deg: Option<f64>,
    pub heading_without_offset_deg: Option<f64>,
    /// The scores at the truth's best lag (`None` if no movement sample has a truth without
    /// gaps within [`MAX_LAG`] + 1 samples).
    pub best_alignment: Option<Alignment>,
}

/// The estimate scored against the truth `lag_samples` earlier (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Alignment {
    pub lag_samples: f64,
    /// The lag in milliseconds, from the recording's sampling interval.
    pub lag_ms: f64,
    /// Movement samples scored (those whose truth has no gap near them).
    pub samples: usize,
    pub total: Measure,
    pub heading: Measure,
    pub inclination: Measure,
    /// The total RMSE at lag 0 over the same samples, for comparison.
    pub total_unshifted_deg: f64,
}

/// The largest lag of the truth scanned, samples.
pub const MAX_LAG: f64 = 4.0;
/// The scan's step, samples.
const LAG_STEP: f64 = 0.25;

impl Measure {
    /// The RMSE and, where the σ were given, RMS(error/σ), as a user reads them.
    fn described(&self) -> String {
        match self.rms_normalised {
            Some(r) => format!("{:.2}° (RMS error/σ {r:.2})", self.rmse_deg),
            None => format!("{:.2}°", self.rmse_deg),
        }
    }
}

/// "total …, heading …, inclination …" of the three measures.
pub fn described(total: &Measure, heading: &Measure, inclination: &Measure) -> String {
    format!(
        "total {}, heading {}, inclination {}",
        total.described(),
        heading.described(),
        inclination.described()
    )
}

impl Alignment {
    /// The diagnostic as a sentence.
    pub fn sentence(&self) -> String {
        format!(
            "  against the truth {:.2} samples ({:.1} ms) earlier the errors are least: {} over \
             {} movement samples (total {:.2}° unshifted; a diagnostic of the two clocks, not \
             the benchmark's figure)",
            self.lag_samples,
            self.lag_ms,
            described(&self.total, &self.heading, &self.inclination),
            self.samples,
            self.total_unshifted_deg,
        )
    }
}

/// Sums of squared errors (and of squared errors over their σ) of the three measures.
#[derive(Default, Clone, Copy)]
struct Sums {
    sq: [f64; 3],
    sq_norm: [f64; 3],
    n: usize,
}

impl Sums {
    fn add(&mut self, e: [f64; 3], std: Option<[f64; 3]>) {
        for m in 0..3 {
            self.sq[m] += e[m] * e[m];
            if let Some(s) = std {
                self.sq_norm[m] += (e[m].to_degrees() / s[m]).powi(2);
            }
        }
        self.n += 1;
    }

    fn measure(&self, m: usize, with_std: bool) -> Measure {
        let n = self.n as f64;
        Measure {
            rmse_deg: (self.sq[m] / n).sqrt().to_degrees(),
            rms_normalised: with_std.then(|| (self.sq_norm[m] / n).sqrt()),
        }
    }
}

/// The truth between samples `k` and `k + 1` at fraction `f`, normalised linear interpolation
/// on the shorter arc (`None` in a gap).
fn truth_between(truth: &[Option<[f64; 4]>], k: usize, f: f64) -> Option<[f64; 4]> {
    let a = normalised(truth[k]?);
    if f == 0.0 {
        return Some(a);
    }
    let b = normalised(truth.get(k + 1).copied()??);
    let sign = if a.iter().zip(&b).map(|(x, y)| x * y).sum::<f64>() < 0.0 {
        -1.0
    } else {
        1.0
    };
    Some(normalised(std::array::from_fn(|i| {
        (1.0 - f) * a[i] + f * sign * b[i]
    })))
}

/// The scan of the truth's lag (see the module docs) over the `moving` samples, with the
/// estimate `estimate` and σ `std` (degrees) per sample; `dt` the sampling interval, s.
fn best_alignment(
    estimate: &[[f64; 4]],
    truth: &[Option<[f64; 4]>],
    std: Option<&[[f64; 3]]>,
    moving: &[bool],
    dt: f64,
) -> Option<Alignment> {
    let reach = MAX_LAG as usize + 1;
    let n = truth.len();
    let scored: Vec<usize> = (reach..n.saturating_sub(reach))
        .filter(|&k| moving[k] && (k - reach..=k + reach).all(|j| truth[j].is_some()))
        .collect();
    if scored.is_empty() {
        return None;
    }
    let steps = (MAX_LAG / LAG_STEP).round() as i64;
    let at_lag = |lag: f64| {
        let mut sums = Sums::default();
        for &k in &scored {
            // The truth at k − lag: between samples ⌊k − lag⌋ and the next.
            let at = k as f64 - lag;
            let base = at.floor();
            let Some(t) = truth_between(truth, base as usize, at - base) else {
                continue;
            };
            sums.add(errors(estimate[k], t), std.map(|s| s[k]));
        }
        sums
    };
    let scan: Vec<(f64, Sums)> = (-steps..=steps)
        .map(|i| {
            let lag = i as f64 * LAG_STEP;
            (lag, at_lag(lag))
        })
        .collect();
    let unshifted = scan[steps as usize].1;
    let &(lag, sums) = scan.iter().min_by(|a, b| a.1.sq[0].total_cmp(&b.1.sq[0]))?;
    let with_std = std.is_some();
    Some(Alignment {
        lag_samples: lag,
        lag_ms: lag * dt * 1e3,
        samples: sums.n,
        total: sums.measure(0, with_std),
        heading: sums.measure(1, with_std),
        inclination: sums.measure(2, with_std),
        total_unshifted_deg: unshifted.measure(0, false).rmse_deg,
    })
}

/// The signed rotation about the vertical of an error quaternion, rad.
fn signed_heading(e: [f64; 4]) -> f64 {
    let e = if e[0] < 0.0 { e.map(|v| -v) } else { e };
    2.0 * (e[3] / e[0]).atan()
}

/// A rotation by `angle` about the global vertical.
fn about_vertical(angle: f64) -> [f64; 4] {
    let (s, c) = (angle / 2.0).sin_cos();
    [c, 0.0, 0.0, s]
}

/// Hamilton product, scalar first.
fn mul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

fn normalised(q: [f64; 4]) -> [f64; 4] {
    let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    q.map(|v| v / n)
}

/// The benchmark's total, heading and inclination errors, rad, of `estimate` against `truth`
/// (both sensor-to-global, scalar first, the same global frame).
pub fn errors(estimate: [f64; 4], truth: [f64; 4]) -> [f64; 3] {
    let t = normalised(truth);
    let e = mul(normalised(estimate), [t[0], -t[1], -t[2], -t[3]]);
    let total = 2.0 * e[0].abs().min(1.0).acos();
    let heading = 2.0 * (e[3] / e[0]).abs().atan();
    let inclination = 2.0 * (e[0] * e[0] + e[3] * e[3]).sqrt().min(1.0).acos();
    [total, heading, inclination]
}

/// `q_ENU = q_c ⊗ q_NED`, `q_c = (0, 1/√2, 1/√2, 0)`: north and east swapped, down flipped.
pub fn enu_of_ned(q: [f64; 4]) -> [f64; 4] {
    let h = std::f64::consts::FRAC_1_SQRT_2;
    mul([0.0, h, h, 0.0], q)
}

/// The columns `names` of a CSV file (gzip if it ends in `.gz`), by header name, as numbers
/// (`nan` allowed); errors name the file, line and column.
fn columns(path: &Path, names: &[&str]) -> Result<Vec<Vec<f64>>> {
    let bytes = read_bytes(path)?;
    let mut reader = csv::Reader::from_reader(bytes.as_slice());
    let header = reader
        .headers()
        .with_context(|| format!("{}:1: cannot read the header", path.display()))?
        .clone();
    let index = column_indices(path, &header, names)?;
    let mut out = vec![Vec::new(); names.len()];
    for (row, record) in reader.records().enumerate() {
        let line = row + 2;
        let record =
            record.with_context(|| format!("{}:{line}: unreadable row", path.display()))?;
        for (c, &i) in index.iter().enumerate() {
            let text = record.get(i).unwrap_or("");
            let v: f64 = text.trim().parse().with_context(|| {
                format!(
                    "{}:{line}: column `{}`: `{text}` is not a number",
                    path.display(),
                    names[c]
                )
            })?;
            out[c].push(v);
        }
    }
    Ok(out)
}

/// Scores the estimate in `out` (its `attitude.csv`, and `orientation_std.csv` if present)
/// against the truth columns `truth_qw … truth_qz` and `movement` of `recording`.
pub fn score(recording: &Path, out: &Path, frame: TruthFrame) -> Result<Score> {
    let truth = columns(
        recording,
        &[
            "truth_qw", "truth_qx", "truth_qy", "truth_qz", "movement", "time_s",
        ],
    )?;
    let attitude = out.join("attitude.csv");
    let est = columns(&attitude, &["q_w", "q_x", "q_y", "q_z"])?;
    if est[0].len() != truth[0].len() {
        bail!(
            "{} has {} rows, the recording {}: not an estimate of this recording",
            attitude.display(),
            est[0].len(),
            truth[0].len()
        );
    }
    let std_path = out.join("orientation_std.csv");
    let std = if std_path.is_file() {
        Some(columns(
            &std_path,
            &["total_std_deg", "heading_std_deg", "inclination_std_deg"],
        )?)
    } else {
        None
    };
    let estimate_at = |k: usize| {
        let q = [est[0][k], est[1][k], est[2][k], est[3][k]];
        match frame {
            TruthFrame::Enu => enu_of_ned(q),
            TruthFrame::Ned => q,
        }
    };
    let truth_at = |k: usize| {
        let t = [truth[0][k], truth[1][k], truth[2][k], truth[3][k]];
        t.iter().all(|v| v.is_finite()).then_some(t)
    };
    // The constant heading offset at rest.
    let at_rest: Vec<f64> = (0..truth[0].len())
        .filter(|&k| truth[4][k] == 0.0)
        .filter_map(|k| {
            let t = normalised(truth_at(k)?);
            let e = mul(normalised(estimate_at(k)), [t[0], -t[1], -t[2], -t[3]]);
            Some(signed_heading(e))
        })
        .collect();
    let offset = (!at_rest.is_empty()).then(|| at_rest.iter().sum::<f64>() / at_rest.len() as f64);
    let n = truth[0].len();
    let estimates: Vec<[f64; 4]> = (0..n).map(estimate_at).collect();
    let truths: Vec<Option<[f64; 4]>> = (0..n).map(truth_at).collect();
    let stds: Option<Vec<[f64; 3]>> = std
        .as_ref()
        .map(|s| (0..n).map(|k| [s[0][k], s[1][k], s[2][k]]).collect());
    let moving: Vec<bool> = truth[4].iter().map(|&m| m == 1.0).collect();
    let (mut sums, mut turned) = (Sums::default(), Sums::default());
    for k in (0..n).filter(|&k| moving[k]) {
        let Some(t) = truths[k] else { continue };
        if let Some(d) = offset {
            turned.add(errors(mul(about_vertical(-d), estimates[k]), t), None);
        }
        sums.add(errors(estimates[k], t), stds.as_ref().map(|s| s[k]));
    }
    if sums.n == 0 {
        bail!(
            "{}: no sample with movement = 1 and a truth quaternion",
            recording.display()
        );
    }
    let dt = (truth[5][n - 1] - truth[5][0]) / (n - 1).max(1) as f64;
    let with_std = stds.is_some();
    let turned_rmse = |m: usize| offset.map(|_| turned.measure(m, false).rmse_deg);
    Ok(Score {
        samples: sums.n,
        total: sums.measure(0, with_std),
        heading: sums.measure(1, with_std),
        inclination: sums.measure(2, with_std),
        rest_heading_offset_deg: offset.map(f64::to_degrees),
        total_without_offset_deg: turned_rmse(0),
        heading_without_offset_deg: turned_rmse(1),
        best_alignment: best_alignment(&estimates, &truths, stds.as_deref(), &moving, dt),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn axis_angle(axis: [f64; 3], angle: f64) -> [f64; 4] {
        let (s, c) = (angle / 2.0).sin_cos();
        [c, axis[0] * s, axis[1] * s, axis[2] * s]
    }

    #[test]
    fn a_turn_about_the_vertical_is_all_heading_and_one_about_north_all_inclination() {
        let truth = normalised([0.8, 0.1, -0.3, 0.5]);
        let turn = 7f64.to_radians();
        let about_up = mul(axis_angle([0.0, 0.0, 1.0], turn), truth);
        let [total, heading, inclination] = errors(about_up, truth);
        assert!((total - turn).abs() < 1e-12 && (heading - turn).abs() < 1e-12);
        assert!(inclination.abs() < 1e-7, "{inclination}");
        let about_north = mul(axis_angle([0.0, 1.0, 0.0], turn), truth);
        let [total, heading, inclination] = errors(about_north, truth);
        assert!((total - turn).abs() < 1e-12 && (inclination - turn).abs() < 1e-12);
        assert!(heading.abs() < 1e-12);
        // The sign of a quaternion does not matter.
        let [total, ..] = errors(about_up.map(|v| -v), truth);
        assert!((total - turn).abs() < 1e-12);
    }

    #[test]
    fn a_constant_heading_offset_is_measured_at_rest() {
        let truth = normalised([0.8, 0.1, -0.3, 0.5]);
        let d = 3f64.to_radians();
        let e = mul(
            mul(about_vertical(d), truth),
            [truth[0], -truth[1], -truth[2], -truth[3]],
        );
        assert!((signed_heading(e) - d).abs() < 1e-12);
        assert!((signed_heading(e.map(|v| -v)) - d).abs() < 1e-12);
    }

    #[test]
    fn the_scan_finds_a_truth_one_and_a_half_samples_late_and_scores_it_exactly() {
        // A turn at 2 rad/s about a tilted axis sampled every 5 ms; the truth's sample j
        // holds the attitude of sample j + 1.5, so the estimate at k agrees with the truth
        // 1.5 samples earlier (between samples, where the interpolation is exact by symmetry).
        let (rate, dt) = (2.0, 0.005);
        let axis = {
            let a = [0.3, -0.5, 0.8];
            let n = a.iter().map(|v: &f64| v * v).sum::<f64>().sqrt();
            a.map(|v| v / n)
        };
        let attitude = |s: f64| mul(axis_angle(axis, rate * dt * s), [0.9, 0.1, 0.3, -0.2]);
        let n = 400;
        let estimate: Vec<[f64; 4]> = (0..n).map(|k| normalised(attitude(k as f64))).collect();
        let mut truth: Vec<Option<[f64; 4]>> =
            (0..n).map(|j| Some(attitude(j as f64 + 1.5))).collect();
        // A gap: the samples within 5 of it are not scored.
        truth[200] = None;
        let moving = vec![true; n];
        let std = vec![[0.1, 0.1, 0.1]; n];
        let a = best_alignment(&estimate, &truth, Some(&std), &moving, dt).expect("scored");
        assert_eq!(a.lag_samples, 1.5);
        assert!((a.lag_ms - 7.5).abs() < 1e-9, "{}", a.lag_ms);
        assert_eq!(a.samples, n - 2 * 5 - 11);
        assert!(a.total.rmse_deg < 1e-6, "{}", a.total.rmse_deg);
        let unshifted = (1.5 * rate * dt).to_degrees();
        assert!(
            (a.total_unshifted_deg - unshifted).abs() < 1e-6,
            "{} against {unshifted}",
            a.total_unshifted_deg
        );
        // Without a movement sample clear of gaps there is nothing to scan.
        assert!(best_alignment(&estimate, &truth, None, &vec![false; n], dt).is_none());
    }

    #[test]
    fn ned_turns_into_enu() {
        // The NED axes are ENU's (y, x, −z): a sensor whose x points north has, in ENU, its x
        // along y.
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let q = enu_of_ned([1.0, 0.0, 0.0, 0.0]);
        let rotate = |q: [f64; 4], v: [f64; 3]| {
            let r = mul(mul(q, [0.0, v[0], v[1], v[2]]), [q[0], -q[1], -q[2], -q[3]]);
            [r[1], r[2], r[3]]
        };
        for (v, expected) in [
            ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
            ([0.0, 1.0, 0.0], [1.0, 0.0, 0.0]),
            ([0.0, 0.0, 1.0], [0.0, 0.0, -1.0]),
        ] {
            let r = rotate(q, v);
            for i in 0..3 {
                assert!((r[i] - expected[i]).abs() < 1e-12, "{r:?}");
            }
        }
        assert!((q[1] - h).abs() < 1e-12);
    }
}
