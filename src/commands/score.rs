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
        &["truth_qw", "truth_qx", "truth_qy", "truth_qz", "movement"],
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
    let (mut sq, mut sq_norm, mut sq_turned, mut n) = ([0.0; 3], [0.0; 3], [0.0; 2], 0usize);
    for k in 0..truth[0].len() {
        let Some(t) = truth_at(k) else { continue };
        if truth[4][k] != 1.0 {
            continue;
        }
        let q = estimate_at(k);
        if let Some(d) = offset {
            let e = errors(mul(about_vertical(-d), q), t);
            sq_turned[0] += e[0] * e[0];
            sq_turned[1] += e[1] * e[1];
        }
        let e = errors(q, t);
        for m in 0..3 {
            sq[m] += e[m] * e[m];
            if let Some(s) = &std {
                sq_norm[m] += (e[m].to_degrees() / s[m][k]).powi(2);
            }
        }
        n += 1;
    }
    if n == 0 {
        bail!(
            "{}: no sample with movement = 1 and a truth quaternion",
            recording.display()
        );
    }
    let measure = |m: usize| Measure {
        rmse_deg: (sq[m] / n as f64).sqrt().to_degrees(),
        rms_normalised: std.as_ref().map(|_| (sq_norm[m] / n as f64).sqrt()),
    };
    let turned = |m: usize| offset.map(|_| (sq_turned[m] / n as f64).sqrt().to_degrees());
    Ok(Score {
        samples: n,
        total: measure(0),
        heading: measure(1),
        inclination: measure(2),
        rest_heading_offset_deg: offset.map(f64::to_degrees),
        total_without_offset_deg: turned(0),
        heading_without_offset_deg: turned(1),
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
