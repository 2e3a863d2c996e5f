//! `params.json`: what one estimate found (the parameters with their σ, the noise used, the
//! fit's starts, bridged stretches and consistency), written for the user and read back by
//! `batch --resume`. Apart from the CSV outputs because it is a serde format of its own, with
//! the reports it nests and the tests that it reads back exactly.

use std::io;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::write_atomic;
#[cfg(doc)]
use super::{NOISE_COLUMNS, PARAMETERS};
use crate::formats::provenance::Provenance;
use crate::formats::{FormatError, parse_json, read_bytes};

/// One estimated parameter in `params.json`. `std` and `rel_std` are `null` when the
/// Cramér-Rao bound does not exist (singular information matrix). `rel_std` = `std`/|`value`|
/// is not meaningful for the initial attitude (`roll0`, `pitch0`, `yaw0`): roll and yaw start
/// near 0 in the in-run track, so it is huge for any σ; their `std` in degrees is the figure.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Parameter {
    pub name: String,
    pub unit: String,
    pub value: f64,
    pub std: Option<f64>,
    pub rel_std: Option<f64>,
}

/// `params.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Params {
    /// The 12 of [`PARAMETERS`], then the estimated noise σ (`gyro_noise@track`, …; see
    /// [`NOISE_COLUMNS`]), each with its Cramér-Rao σ.
    pub parameters: Vec<Parameter>,
    pub converged: bool,
    pub iterations: usize,
    pub cost: f64,
    pub cost_mode: String,
    pub sensitivities: String,
    /// `estimate`, `fixed` or `paper`.
    #[serde(default)]
    pub noise_mode: String,
    /// The normalised innovations per noise class against their χ² band.
    #[serde(default)]
    pub consistency: ConsistencyReport,
    /// The σ the smoother used for each of [`NOISE_COLUMNS`] (estimated, fixed or the
    /// paper's), with the Cramér-Rao σ where estimated: what `summary.csv` shows.
    #[serde(default)]
    pub noise_used: Vec<Parameter>,
    /// The stretches where inputs were not measured and were bridged (issue 15): gaps, and
    /// the saturated readings of each gyro axis.
    #[serde(default)]
    pub bridged: Vec<BridgedReport>,
    /// The stretches whose magnetometer readings were left out as disturbances.
    #[serde(default)]
    pub magnetic_disturbances: Vec<DisturbanceReport>,
    /// The starts of the fit (one unless the first did not explain the data).
    #[serde(default)]
    pub starts: Vec<StartReport>,
    /// Human-readable notes of the run (warnings, iteration log), in order.
    pub log: Vec<String>,
    /// What the outputs were made from (absent in files of older versions).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub provenance: Option<Provenance>,
    /// The σ corrected for correlated measurement errors, where they were (recordings
    /// without a hill).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error_correlation: Option<ErrorCorrelationReport>,
}

/// `params.json`'s correction of the σ for correlated measurement errors: the integrated
/// autocorrelation κ of each measured output's innovations (the smoother counted κ of its
/// readings as one), and the parameters with their σ so corrected.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ErrorCorrelationReport {
    pub kappa: Vec<KappaReport>,
    /// As `parameters` (without the noise), with the corrected σ.
    pub parameters: Vec<Parameter>,
}

/// κ of one noise parameter's innovations.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KappaReport {
    pub name: String,
    pub kappa: f64,
}

/// One bridged stretch of `params.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BridgedReport {
    /// `gap` (samples lost: every input and the magnetometer) or `saturated` (one gyro axis
    /// clipped at its range).
    pub kind: String,
    /// The inputs without readings (`gyro_x`, …).
    pub inputs: Vec<String>,
    /// The last recorded sample before the stretch and the first after it, s.
    pub from_s: f64,
    pub to_s: f64,
    /// Samples without the inputs: lost (for a gap; they are not in `attitude.csv`) or
    /// saturated.
    pub samples: usize,
    /// The largest achievable attitude σ over roll, pitch and yaw inside the stretch, degrees.
    pub max_std_deg: f64,
}

/// One stretch of `params.json`'s `magnetic_disturbances`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DisturbanceReport {
    /// First and last sample left out, s.
    pub from_s: f64,
    pub to_s: f64,
    /// Samples whose magnetometer readings were left out.
    pub samples: usize,
    /// The largest normalised innovation squared among them (χ² with 3 degrees of freedom for
    /// an undisturbed reading).
    pub peak_nis: f64,
}

/// One start of `params.json`'s `starts`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StartReport {
    /// Where the fit started, in words.
    pub start: String,
    pub cost: f64,
    pub iterations: usize,
    /// The fit explains the data (see the log for why not, if not).
    pub explained: bool,
    /// This fit is the estimate.
    pub kept: bool,
}

/// `params.json`'s `consistency`: per noise class, `Σ ν_kᵀ S_k⁻¹ ν_k / Σ m_k` of the
/// magnetometer (about 1 when the noise model fits) with its 99.9 % band, and the same for the
/// pseudo attitude (whose σ is a conservative floor, so it normally lies below its band), and
/// for a model's declared pseudo readings (`class`: their outputs, such as `pos_n+pos_e+pos_d`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ConsistencyReport {
    /// Central probability of the bands.
    pub band: f64,
    pub classes: Vec<ClassReport>,
    pub pseudo_attitude: Option<ClassReport>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pseudo_readings: Option<ClassReport>,
    /// Every class within its band.
    pub within: bool,
}

/// One class of [`ConsistencyReport`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClassReport {
    pub class: String,
    pub samples: usize,
    pub degrees_of_freedom: usize,
    /// Normalised innovation squared per degree of freedom.
    pub mean: f64,
    pub lower: f64,
    pub upper: f64,
    pub within: bool,
}

/// Writes `params.json`. Non-finite numbers, which JSON cannot hold, become `null`.
pub fn write_params(path: &Path, params: &Params) -> Result<(), FormatError> {
    write_atomic(path, |w| {
        serde_json::to_writer_pretty(&mut *w, params).map_err(io::Error::other)?;
        writeln!(w)
    })
}

/// Reads a `params.json` back (for `batch --resume`).
pub fn load_params(path: &Path) -> Result<Params, FormatError> {
    parse_params(path, &read_bytes(path)?)
}

/// As [`load_params`], from the file's bytes; `path` is what messages name.
pub fn parse_params(path: &Path, bytes: &[u8]) -> Result<Params, FormatError> {
    parse_json(path, bytes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formats::output::{NOISE_COLUMNS, PARAMETERS};
    use crate::formats::testutil;

    #[test]
    fn params_json_round_trips_with_the_contract_keys() {
        let dir = testutil::dir();
        let p = dir.path().join("params.json");
        let params = Params {
            parameters: PARAMETERS
                .iter()
                .enumerate()
                .map(|(i, (n, u))| Parameter {
                    name: n.to_string(),
                    unit: u.to_string(),
                    value: i as f64,
                    std: (i != 3).then_some(0.5),
                    rel_std: (i != 3).then_some(0.01),
                })
                .collect(),
            converged: false,
            iterations: 42,
            cost: 1234.5,
            cost_mode: "paper".into(),
            sensitivities: "analytic".into(),
            noise_mode: "estimate".into(),
            bridged: vec![BridgedReport {
                kind: "gap".into(),
                inputs: vec!["gyro_x".into(), "gyro_y".into(), "gyro_z".into()],
                from_s: 12.5,
                to_s: 12.81,
                samples: 30,
                max_std_deg: 1.25,
            }],
            magnetic_disturbances: vec![DisturbanceReport {
                from_s: 4.0,
                to_s: 5.25,
                samples: 126,
                peak_nis: 1830.5,
            }],
            starts: vec![StartReport {
                start: "the initial guess".into(),
                cost: -2100.25,
                iterations: 6,
                explained: true,
                kept: true,
            }],
            consistency: ConsistencyReport {
                band: 0.999,
                classes: vec![ClassReport {
                    class: "flight".into(),
                    samples: 300,
                    degrees_of_freedom: 900,
                    mean: 1.01,
                    lower: 0.85,
                    upper: 1.17,
                    within: true,
                }],
                pseudo_attitude: None,
                pseudo_readings: None,
                within: true,
            },
            noise_used: vec![Parameter {
                name: "gyro_noise@still".into(),
                unit: "rad/s".into(),
                value: 0.002,
                std: Some(1e-4),
                rel_std: Some(0.05),
            }],
            log: vec!["no static window".into()],
            provenance: None,
            error_correlation: None,
        };
        write_params(&p, &params).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        for key in [
            "parameters",
            "converged",
            "iterations",
            "cost",
            "cost_mode",
            "sensitivities",
            "noise_mode",
            "consistency",
            "bridged",
            "magnetic_disturbances",
            "starts",
            "log",
        ] {
            assert!(v.get(key).is_some(), "{key}");
        }
        for (list, keys) in [
            (
                "bridged",
                &["kind", "inputs", "from_s", "to_s", "samples", "max_std_deg"][..],
            ),
            (
                "magnetic_disturbances",
                &["from_s", "to_s", "samples", "peak_nis"],
            ),
            (
                "starts",
                &["start", "cost", "iterations", "explained", "kept"],
            ),
        ] {
            for key in keys {
                assert!(v[list][0].get(key).is_some(), "{list}: {key}");
            }
        }
        let first = &v["parameters"][0];
        for key in ["name", "unit", "value", "std", "rel_std"] {
            assert!(first.get(key).is_some(), "{key}");
        }
        assert_eq!(v["parameters"][3]["name"], "gyro_bias_x");
        assert!(v["parameters"][3]["std"].is_null());
        let back: Params = serde_json::from_str(&text).unwrap();
        assert_eq!(back, params);
    }

    /// `batch --resume` rebuilds summary rows from params.json: every f64 must read back to the
    /// same bits (serde_json's default parser may be off by one ulp).
    #[test]
    fn params_json_numbers_and_provenance_read_back_exactly() {
        use crate::formats::provenance::{InputFile, JumpOf, Provenance};
        let dir = testutil::dir();
        let p = dir.path().join("params.json");
        // Deterministic "random" bits: a multiplicative sequence over the finite doubles.
        let mut bits: u64 = 0x2545_f491_4f6c_dd1d;
        let mut next = || loop {
            bits = bits.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
            let x = f64::from_bits(bits);
            if x.is_finite() {
                return x;
            }
        };
        for _ in 0..50 {
            let mut provenance = Provenance::new(
                vec![InputFile::new("recording", Path::new("a.csv"), b"x")],
                serde_json::json!({ "cost": "pem" }),
            );
            provenance.jump = JumpOf {
                number: 2,
                count: 3,
                takeoff_s: next(),
            };
            let params = Params {
                parameters: PARAMETERS
                    .iter()
                    .map(|(n, u)| Parameter {
                        name: n.to_string(),
                        unit: u.to_string(),
                        value: next(),
                        std: Some(next()),
                        rel_std: Some(next()),
                    })
                    .collect(),
                converged: true,
                iterations: 3,
                cost: next(),
                cost_mode: "pem".into(),
                sensitivities: "analytic".into(),
                noise_mode: "estimate".into(),
                bridged: Vec::new(),
                magnetic_disturbances: Vec::new(),
                starts: Vec::new(),
                consistency: ConsistencyReport::default(),
                noise_used: NOISE_COLUMNS
                    .iter()
                    .map(|n| Parameter {
                        name: n.to_string(),
                        unit: "rad/s".into(),
                        value: next(),
                        std: Some(next()),
                        rel_std: None,
                    })
                    .collect(),
                log: Vec::new(),
                provenance: Some(provenance),
                error_correlation: None,
            };
            write_params(&p, &params).unwrap();
            let back = load_params(&p).unwrap();
            let all_bits = |q: &Params| -> Vec<u64> {
                let mut v: Vec<f64> = q
                    .parameters
                    .iter()
                    .flat_map(|p| [p.value, p.std.unwrap(), p.rel_std.unwrap()])
                    .collect();
                v.push(q.cost);
                v.push(q.provenance.as_ref().unwrap().jump.takeoff_s);
                v.into_iter().map(f64::to_bits).collect()
            };
            assert_eq!(all_bits(&back), all_bits(&params));
            assert_eq!(back, params);
        }
    }
}
