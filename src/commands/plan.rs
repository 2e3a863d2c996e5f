//! The options of `estimate` as a user spells them — on the command line, or as the Python
//! package's keyword arguments — turned into the settings of a jump or of an orientation
//! estimate. Both front ends go through [`EstimateArgs::plan`], so they share one set of
//! checks, messages and defaults.

use anyhow::{Result, anyhow, bail};

use super::estimate::{EstimateOptions, MODEL, parse_bound, parse_cost, parse_sensitivities};
use super::orientation::{DEFAULT_MODEL, OrientationOptions};
use crate::formats::field::{parse_date, parse_mag_override};
use crate::formats::hill::resolve_hill;
use crate::formats::noise::{NoiseOptions, Spelling};
use crate::formats::recording::{DEFAULT_MAX_GAP_S, Units, check_max_gap};

/// `estimate`'s options, unparsed; [`Default`] gives the command line's defaults.
#[derive(Debug, Clone)]
pub struct EstimateArgs {
    /// A catalogue key or a hill TOML; `None`: a recording of any 9-axis IMU, no jump.
    pub hill: Option<String>,
    pub model: Option<String>,
    /// Whether a phases file is given (it belongs to a jump).
    pub phases: bool,
    pub date: Option<String>,
    pub mag_ref_ut: Option<String>,
    pub cost: String,
    pub sensitivities: String,
    pub bounds: Vec<String>,
    pub gyro_unit: String,
    pub acc_unit: String,
    pub mag_unit: String,
    /// `--axes`: the body's x, y, z as the file's axes.
    pub axes: String,
    pub max_iterations: Option<usize>,
    pub noise: NoiseOptions,
    pub max_gap: f64,
    /// Correct a jump's σ for correlated measurement errors (always done without a hill).
    pub correlated_errors: bool,
}

impl Default for EstimateArgs {
    fn default() -> Self {
        EstimateArgs {
            hill: None,
            model: None,
            phases: false,
            date: None,
            mag_ref_ut: None,
            cost: "pem".to_owned(),
            sensitivities: "analytic".to_owned(),
            bounds: Vec::new(),
            gyro_unit: "rad/s".to_owned(),
            acc_unit: "m/s^2".to_owned(),
            mag_unit: "uT".to_owned(),
            axes: "x,y,z".to_owned(),
            max_iterations: None,
            noise: NoiseOptions::default(),
            max_gap: DEFAULT_MAX_GAP_S,
            correlated_errors: false,
        }
    }
}

/// What to run: a jump on a hill, or the orientation of a recording without one.
#[derive(Debug, Clone)]
pub enum Plan {
    Jump(EstimateOptions),
    Orientation(OrientationOptions),
}

impl EstimateArgs {
    /// Checks every option, argument mistakes before any file but the hill is read; `spelling`
    /// is how the noise options are named in messages.
    pub fn plan(&self, spelling: Spelling) -> Result<Plan> {
        let sensitivities = parse_sensitivities(&self.sensitivities)?;
        let units = Units {
            gyro: self.gyro_unit.parse()?,
            acc: self.acc_unit.parse()?,
            mag: self.mag_unit.parse()?,
            axes: self.axes.parse()?,
        };
        let noise = self
            .noise
            .settings_spelled(spelling)
            .map_err(anyhow::Error::msg)?;
        let max_gap = check_max_gap(self.max_gap).map_err(|e| anyhow!("--max-gap: {e}"))?;
        let Some(hill) = &self.hill else {
            if self.phases
                || self.date.is_some()
                || self.mag_ref_ut.is_some()
                || !self.bounds.is_empty()
            {
                bail!(
                    "--phases, --date, --mag-ref-ut and --bounds belong to a jump: give \
                     --hill too, or leave them out for a recording without a hill"
                );
            }
            return Ok(Plan::Orientation(OrientationOptions {
                model: self
                    .model
                    .clone()
                    .unwrap_or_else(|| DEFAULT_MODEL.to_owned()),
                units,
                cost: parse_cost(&self.cost)?,
                sensitivities,
                max_iterations: self.max_iterations,
                noise,
                max_gap,
            }));
        };
        let Some(date) = &self.date else {
            bail!("--date is needed with --hill, for the World Magnetic Model");
        };
        Ok(Plan::Jump(EstimateOptions {
            model: self.model.clone().unwrap_or_else(|| MODEL.to_owned()),
            hill: resolve_hill(hill)?,
            date: parse_date(date)?,
            mag_ref_ned_ut: self
                .mag_ref_ut
                .as_deref()
                .map(parse_mag_override)
                .transpose()?,
            units,
            cost: parse_cost(&self.cost)?,
            sensitivities,
            bounds: self
                .bounds
                .iter()
                .map(|b| parse_bound(b))
                .collect::<Result<_>>()?,
            max_iterations: self.max_iterations,
            noise,
            max_gap,
            correlated_errors: self.correlated_errors,
        }))
    }
}
