//! Camp manifest TOML: the recordings of a training camp, for `telemark batch`.
//!
//! ```toml
//! hill = "hills/adler.toml"        # a catalogue key or a hill TOML (relative to this file)
//! date = 2025-08-15                # a TOML date or "YYYY-MM-DD"
//!
//! [defaults]                       # all optional
//! model = "ski_euler_acc"          # a model of `telemark models` (default ski_euler)
//! gyro_unit = "deg/s"              # rad/s | deg/s
//! acc_unit = "g"                   # m/s^2 | g | mg
//! axes = "x,y,z"                   # the body's x, y, z as the file's axes (see --axes)
//! mag_unit = "uT"                  # uT | nT | mG | gauss
//! cost = "paper"                   # paper | fem | pem
//! sensitivities = "analytic"       # analytic | fd-forward | fd-central
//! mag_ref_ut = [21.0, 1.5, 43.0]   # reference field N, E, D in µT instead of the WMM
//! noise = "estimate"               # estimate | fixed | paper (see `formats::noise`)
//! gyro_noise = 0.02                # with noise = "fixed": rad/s, or "track=0.05,flight=0.01"
//! mag_noise = 0.5                  #   µT
//! pseudo_noise_deg = 1.0           #   degrees
//! max_gap = 0.5                    # longest gap (lost samples) bridged, s (at most 2)
//! correlated_errors = true         # σ corrected for correlated errors (default false)
//!
//! [[recording]]
//! id = "a1-j1-left"                # becomes the output folder DIR/<id>/
//! file = "a1/j1_left.csv"
//! phases = "a1/j1.phases.toml"
//! athlete = "A1"
//! jump = 1
//! ski = "left"
//! axes = "-y,x,z"                  # this recording's sensor turned by 90° about z
//! ```
//!
//! The manifest is checked as a whole (hill, date, defaults, ids) before any recording is
//! processed, so a typo fails the batch at once instead of failing every recording. The
//! recordings' own files are not opened here: a batch goes on past a bad recording.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use toml::Spanned;

use super::error::{excerpt, shortened};
use super::field::{self, Date};
use super::hill::{Hill, resolve_hill_in};
use super::noise::NoiseOptions;
use super::recording::{Axes, Units};
use super::{FormatError, parse_toml, read_bytes, span_line, utf8_text};

/// Accepted `cost` values.
pub const COST_MODES: [&str; 3] = ["paper", "fem", "pem"];
/// Accepted `sensitivities` values.
pub const SENSITIVITIES: [&str; 3] = ["analytic", "fd-forward", "fd-central"];

/// Longest path quoted in a message about the manifest.
const PATH_CHARS: usize = 200;

/// A loaded, checked camp manifest; paths are resolved against the manifest's folder.
#[derive(Debug, Clone, PartialEq)]
pub struct Camp {
    pub path: PathBuf,
    pub hill: Hill,
    pub date: Date,
    pub defaults: Defaults,
    pub recordings: Vec<CampRecording>,
}

/// Settings for every recording of the camp; `None` leaves the command-line default.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Defaults {
    /// A model of `telemark models`, checked at load.
    pub model: Option<String>,
    pub units: Units,
    pub cost: Option<String>,
    pub sensitivities: Option<String>,
    /// North, east, down, µT.
    pub mag_ref_ned_ut: Option<[f64; 3]>,
    /// Checked at load (`noise.settings()` succeeds).
    pub noise: NoiseOptions,
    /// The longest gap bridged, s.
    pub max_gap: Option<f64>,
    /// Correct the σ for correlated measurement errors (`--correlated-errors`).
    pub correlated_errors: bool,
}

impl Camp {
    /// How `entry`'s file is read: the camp's units, and the entry's own axes where it has them.
    pub fn units_of(&self, entry: &CampRecording) -> Units {
        Units {
            axes: entry.axes.unwrap_or(self.defaults.units.axes),
            ..self.defaults.units
        }
    }
}

/// One `[[recording]]` entry.
#[derive(Debug, Clone, PartialEq)]
pub struct CampRecording {
    pub id: String,
    pub file: PathBuf,
    pub phases: Option<PathBuf>,
    pub athlete: Option<String>,
    pub jump: Option<u32>,
    pub ski: Option<String>,
    /// The entry's own `axes`, for a sensor mounted unlike the camp's others.
    pub axes: Option<Axes>,
    /// Line of the entry's `id` in the manifest, for messages.
    pub line: usize,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCamp {
    hill: Spanned<String>,
    date: Spanned<toml::Value>,
    #[serde(default)]
    defaults: Option<RawDefaults>,
    #[serde(default)]
    recording: Vec<RawRecording>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDefaults {
    model: Option<Spanned<String>>,
    gyro_unit: Option<Spanned<String>>,
    acc_unit: Option<Spanned<String>>,
    mag_unit: Option<Spanned<String>>,
    axes: Option<Spanned<String>>,
    cost: Option<Spanned<String>>,
    sensitivities: Option<Spanned<String>>,
    mag_ref_ut: Option<Spanned<Vec<f64>>>,
    noise: Option<Spanned<String>>,
    gyro_noise: Option<Spanned<toml::Value>>,
    mag_noise: Option<Spanned<toml::Value>>,
    pseudo_noise_deg: Option<Spanned<toml::Value>>,
    max_gap: Option<Spanned<f64>>,
    correlated_errors: Option<bool>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRecording {
    id: Spanned<String>,
    file: String,
    phases: Option<String>,
    athlete: Option<String>,
    jump: Option<u32>,
    ski: Option<String>,
    axes: Option<Spanned<String>>,
}

/// An `axes` field, checked.
fn parse_axes(
    text: &str,
    value: &Spanned<String>,
    invalid: &dyn Fn(usize, &str, String) -> FormatError,
) -> Result<Axes, FormatError> {
    value
        .get_ref()
        .parse()
        .map_err(|e: FormatError| invalid(span_line(text, value), "axes", e.to_string()))
}

/// The noise options of `[defaults]`, checked: a number or a per-class string for each σ.
fn noise_defaults(
    d: &RawDefaults,
    text: &str,
    invalid: &dyn Fn(usize, &str, String) -> FormatError,
) -> Result<NoiseOptions, FormatError> {
    let value =
        |v: &Option<Spanned<toml::Value>>, field: &str| -> Result<Option<String>, FormatError> {
            let Some(v) = v else { return Ok(None) };
            match v.get_ref() {
                toml::Value::Float(x) => Ok(Some(x.to_string())),
                toml::Value::Integer(x) => Ok(Some(x.to_string())),
                toml::Value::String(s) => Ok(Some(s.clone())),
                other => Err(invalid(
                    span_line(text, v),
                    field,
                    format!(
                        "expected a number or a string like \"track=0.05,flight=0.01\", found {}",
                        other.type_str()
                    ),
                )),
            }
        };
    let options = NoiseOptions {
        mode: d.noise.as_ref().map(|m| m.get_ref().clone()),
        gyro: value(&d.gyro_noise, "gyro_noise")?,
        mag: value(&d.mag_noise, "mag_noise")?,
        pseudo_deg: value(&d.pseudo_noise_deg, "pseudo_noise_deg")?,
    };
    if let Err(message) = options.settings() {
        // The message starts with the option it is about.
        let spans = [
            ("noise", d.noise.as_ref().map(|v| span_line(text, v))),
            (
                "gyro_noise",
                d.gyro_noise.as_ref().map(|v| span_line(text, v)),
            ),
            (
                "mag_noise",
                d.mag_noise.as_ref().map(|v| span_line(text, v)),
            ),
            (
                "pseudo_noise_deg",
                d.pseudo_noise_deg.as_ref().map(|v| span_line(text, v)),
            ),
        ];
        let (field, line) = spans
            .iter()
            .filter(|(name, _)| {
                message.starts_with(&format!("{name}:")) || message.starts_with(&format!("{name} "))
            })
            .find_map(|(name, line)| line.map(|l| (*name, l)))
            .unwrap_or(("noise", 0));
        let message = message
            .strip_prefix(&format!("{field}: "))
            .unwrap_or(&message)
            .to_owned();
        return Err(invalid(line, field, message));
    }
    Ok(options)
}

/// Loads and checks a camp manifest: hill resolved, date parsed, defaults valid, ids unique
/// and usable as folder names, and the reference field available on that date.
pub fn load_camp(path: &Path) -> Result<Camp, FormatError> {
    parse_camp(path, &read_bytes(path)?)
}

/// As [`load_camp`], from the manifest's bytes; `path` is what messages name and where the
/// relative paths of the manifest (its hill file among them) are resolved from.
pub fn parse_camp(path: &Path, bytes: &[u8]) -> Result<Camp, FormatError> {
    let text = utf8_text(path, bytes)?;
    let raw: RawCamp = parse_toml(path, text)?;
    let base = path.parent().unwrap_or(Path::new(""));
    let invalid = |line: usize, field: &str, message: String| FormatError::InvalidField {
        path: path.to_path_buf(),
        line,
        field: field.to_string(),
        message,
    };

    let hill_line = span_line(text, &raw.hill);
    let hill = resolve_hill_in(raw.hill.get_ref(), base).map_err(|e| match e {
        // Say where the name came from; a mistake inside the hill file names its own line.
        FormatError::UnknownHill { .. } | FormatError::IncompleteHill { .. } => {
            invalid(hill_line, "hill", e.to_string())
        }
        FormatError::MissingFile { path } => invalid(
            hill_line,
            "hill",
            format!(
                "`{}`: no such file",
                shortened(&path.display().to_string(), PATH_CHARS)
            ),
        ),
        FormatError::Read { path, source } => invalid(
            hill_line,
            "hill",
            format!(
                "`{}`: cannot read: {source}",
                shortened(&path.display().to_string(), PATH_CHARS)
            ),
        ),
        e => e,
    })?;

    let date_line = span_line(text, &raw.date);
    let date_text = match raw.date.get_ref() {
        toml::Value::String(s) => s.clone(),
        toml::Value::Datetime(d) => d.to_string(),
        other => {
            return Err(invalid(
                date_line,
                "date",
                format!("expected YYYY-MM-DD, found {}", other.type_str()),
            ));
        }
    };
    let date =
        field::parse_date(&date_text).map_err(|e| invalid(date_line, "date", e.to_string()))?;

    let mut defaults = Defaults::default();
    if let Some(d) = &raw.defaults {
        if let Some(m) = &d.model {
            let known: Vec<&str> = telemark_models::MODELS.iter().map(|m| m.name()).collect();
            if !known.contains(&m.get_ref().as_str()) {
                return Err(invalid(
                    span_line(text, m),
                    "model",
                    format!(
                        "`{}` is not one of {}",
                        excerpt(m.get_ref()),
                        known.join(", ")
                    ),
                ));
            }
            defaults.model = Some(m.get_ref().clone());
        }
        if let Some(u) = &d.gyro_unit {
            defaults.units.gyro = u.get_ref().parse().map_err(|e: FormatError| {
                invalid(span_line(text, u), "gyro_unit", e.to_string())
            })?;
        }
        if let Some(u) = &d.acc_unit {
            defaults.units.acc = u
                .get_ref()
                .parse()
                .map_err(|e: FormatError| invalid(span_line(text, u), "acc_unit", e.to_string()))?;
        }
        if let Some(a) = &d.axes {
            defaults.units.axes = parse_axes(text, a, &invalid)?;
        }
        if let Some(u) = &d.mag_unit {
            defaults.units.mag = u
                .get_ref()
                .parse()
                .map_err(|e: FormatError| invalid(span_line(text, u), "mag_unit", e.to_string()))?;
        }
        for (value, field, allowed, slot) in [
            (&d.cost, "cost", &COST_MODES, &mut defaults.cost),
            (
                &d.sensitivities,
                "sensitivities",
                &SENSITIVITIES,
                &mut defaults.sensitivities,
            ),
        ] {
            if let Some(v) = value {
                if !allowed.contains(&v.get_ref().as_str()) {
                    return Err(invalid(
                        span_line(text, v),
                        field,
                        format!(
                            "`{}` is not one of {}",
                            excerpt(v.get_ref()),
                            allowed.join(", ")
                        ),
                    ));
                }
                *slot = Some(v.get_ref().clone());
            }
        }
        if let Some(m) = &d.mag_ref_ut {
            let line = span_line(text, m);
            let &[n, e, d] = m.get_ref().as_slice() else {
                return Err(invalid(
                    line,
                    "mag_ref_ut",
                    format!(
                        "expected [N, E, D] in µT, found {} numbers",
                        m.get_ref().len()
                    ),
                ));
            };
            field::check_earth_field([n, e, d]).map_err(|msg| invalid(line, "mag_ref_ut", msg))?;
            defaults.mag_ref_ned_ut = Some([n, e, d]);
        }
        defaults.noise = noise_defaults(d, text, &invalid)?;
        if let Some(g) = &d.max_gap {
            let v = super::recording::check_max_gap(*g.get_ref())
                .map_err(|e| invalid(span_line(text, g), "max_gap", e))?;
            defaults.max_gap = Some(v);
        }
        defaults.correlated_errors = d.correlated_errors.unwrap_or(false);
    }
    if defaults.mag_ref_ned_ut.is_none() {
        field::field_ned(&hill, date).map_err(|e| match e {
            FormatError::DateOutsideModel { .. } => invalid(
                date_line,
                "date",
                format!("{e}, or in this manifest as `mag_ref_ut = [N, E, D]` under [defaults]"),
            ),
            e => e,
        })?;
    }

    let mut first_line: HashMap<String, usize> = HashMap::new();
    let mut recordings = Vec::with_capacity(raw.recording.len());
    for r in &raw.recording {
        let id = r.id.get_ref().clone();
        let line = span_line(text, &r.id);
        let safe = !id.is_empty()
            && id != "."
            && id != ".."
            && id
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'));
        if !safe {
            return Err(invalid(
                line,
                "id",
                format!(
                    "`{}` must be non-empty and use only letters, digits, `-`, `_` and `.` (it names the output folder)",
                    excerpt(&id)
                ),
            ));
        }
        if let Some(&first) = first_line.get(&id) {
            return Err(FormatError::DuplicateId {
                path: path.to_path_buf(),
                line,
                id,
                first_line: first,
            });
        }
        first_line.insert(id.clone(), line);
        let axes = r
            .axes
            .as_ref()
            .map(|a| parse_axes(text, a, &invalid))
            .transpose()?;
        recordings.push(CampRecording {
            id,
            file: base.join(&r.file),
            phases: r.phases.as_ref().map(|p| base.join(p)),
            athlete: r.athlete.clone(),
            jump: r.jump,
            ski: r.ski.clone(),
            axes,
            line,
        });
    }
    if recordings.is_empty() {
        return Err(invalid(1, "recording", "no [[recording]] entries".into()));
    }
    Ok(Camp {
        path: path.to_path_buf(),
        hill,
        date,
        defaults,
        recordings,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formats::recording::{AccUnit, GyroUnit, MagUnit};
    use crate::formats::testutil;

    const HILL: &str = "name = \"Test hill\"\nlatitude_deg = 47.9\nlongitude_deg = 8.11\n\
        altitude_m = 900\nazimuth_deg = 30.0\ninrun_angle_deg = 35.0\ntakeoff_angle_deg = 10.5\n";

    const CAMP: &str = r#"hill = "hills/test.toml"
date = 2025-08-15

[defaults]
gyro_unit = "deg/s"
mag_unit = "nT"
cost = "fem"
sensitivities = "fd-central"

[[recording]]
id = "a1-j1-left"
file = "a1/j1_left.csv"
phases = "a1/j1.phases.toml"
athlete = "A1"
jump = 1
ski = "left"

[[recording]]
id = "a1-j1-right"
file = "/data/a1/j1_right.csv"
"#;

    fn load(text: &str) -> (tempfile::TempDir, Result<Camp, FormatError>) {
        let dir = testutil::dir();
        testutil::write(&dir, "camp/hills/test.toml", HILL);
        let p = testutil::write(&dir, "camp/camp.toml", text);
        let r = load_camp(&p);
        (dir, r)
    }

    #[test]
    fn the_accelerometer_unit_is_a_default_too() {
        let (_dir, c) = load(&CAMP.replace("mag_unit = \"nT\"", "acc_unit = \"mg\""));
        let units = c.unwrap().defaults.units;
        assert_eq!(
            (units.acc, units.mag),
            (AccUnit::MilliG, MagUnit::MicroTesla)
        );
    }

    #[test]
    fn loads_a_camp_with_paths_relative_to_the_manifest() {
        let (dir, c) = load(CAMP);
        let c = c.unwrap();
        let base = dir.path().join("camp");
        assert_eq!(c.hill.name, "Test hill");
        assert_eq!(c.date, field::parse_date("2025-08-15").unwrap());
        assert_eq!(c.defaults.units.gyro, GyroUnit::DegPerS);
        assert_eq!(c.defaults.units.mag, MagUnit::NanoTesla);
        assert_eq!(c.defaults.units.acc, AccUnit::default());
        assert_eq!(c.defaults.cost.as_deref(), Some("fem"));
        assert_eq!(c.defaults.sensitivities.as_deref(), Some("fd-central"));
        assert_eq!(c.recordings.len(), 2);
        let r = &c.recordings[0];
        assert_eq!(r.file, base.join("a1/j1_left.csv"));
        assert_eq!(r.phases, Some(base.join("a1/j1.phases.toml")));
        assert_eq!(
            (r.athlete.as_deref(), r.jump, r.ski.as_deref()),
            (Some("A1"), Some(1), Some("left"))
        );
        assert_eq!(r.line, 11);
        // Absolute paths stay absolute; optional fields may be absent.
        let r = &c.recordings[1];
        assert_eq!(r.file, PathBuf::from("/data/a1/j1_right.csv"));
        assert_eq!((r.phases.clone(), r.jump), (None, None));
    }

    #[test]
    fn date_may_be_a_string_and_defaults_are_optional() {
        let text = CAMP
            .replace("date = 2025-08-15", "date = \"2025-08-15\"")
            .replace("[defaults]\ngyro_unit = \"deg/s\"\nmag_unit = \"nT\"\ncost = \"fem\"\nsensitivities = \"fd-central\"\n", "");
        let (_d, c) = load(&text);
        let c = c.unwrap();
        assert_eq!(c.defaults, Defaults::default());
        assert_eq!(c.date, field::parse_date("2025-08-15").unwrap());
    }

    #[test]
    fn duplicate_ids_are_rejected() {
        let (_d, r) = load(&CAMP.replace("a1-j1-right", "a1-j1-left"));
        let e = r.unwrap_err();
        assert!(
            matches!(
                e,
                FormatError::DuplicateId {
                    line: 19,
                    first_line: 11,
                    ..
                }
            ),
            "{e:?}"
        );
        assert!(
            e.to_string()
                .contains("camp.toml:19: field `id`: `a1-j1-left` is already used on line 11"),
            "{e}"
        );
    }

    #[test]
    fn bad_manifests_name_line_and_field() {
        let cases = [
            (
                CAMP.replace("hills/test.toml", "holmenkollen"),
                "camp.toml:1: field `hill`: unknown hill `holmenkollen`: not in the catalogue and no such file; the catalogue has: hinterzarten-hs108",
            ),
            (
                CAMP.replace("hills/test.toml", "hinterzarten-hs108"),
                "camp.toml:1: field `hill`: hill `hinterzarten-hs108`: the catalogue has no published value for azimuth_deg, inrun_angle_deg",
            ),
            (
                CAMP.replace("hills/test.toml", "hills/none.toml"),
                "hills/none.toml`: no such file",
            ),
            (
                CAMP.replace("hills/test.toml", "hills/none.toml"),
                "camp.toml:1: field `hill`: `",
            ),
            // Found by fuzzing: a long hill name was quoted whole ("file name too long").
            (
                CAMP.replace("hills/test.toml", &format!("{}.toml", "h".repeat(40_000))),
                "hhh…`: cannot read: ",
            ),
            (
                CAMP.replace("2025-08-15", "\"15.08.2025\""),
                "camp.toml:2: field `date`: `15.08.2025`: not a date; expected YYYY-MM-DD",
            ),
            (
                CAMP.replace("2025-08-15", "2025"),
                "camp.toml:2: field `date`: expected YYYY-MM-DD, found integer",
            ),
            (
                CAMP.replace("2025-08-15", "2016-08-10"),
                "camp.toml:2: field `date`: date 2016-08-10 is outside the World Magnetic Model's validity (2020-01-01 to 2029-12-31); give the reference field with --mag-ref-ut N,E,D (µT, north, east, down), or in this manifest as `mag_ref_ut = [N, E, D]` under [defaults]",
            ),
            (
                CAMP.replace("\"fem\"", "\"mle\""),
                "camp.toml:7: field `cost`: `mle` is not one of paper, fem, pem",
            ),
            (
                CAMP.replace("\"fd-central\"", "\"numeric\""),
                "camp.toml:8: field `sensitivities`: `numeric` is not one of analytic, fd-forward, fd-central",
            ),
            (
                CAMP.replace("\"deg/s\"", "\"dps\""),
                "camp.toml:5: field `gyro_unit`: `dps`: unknown gyro unit",
            ),
            (
                CAMP.replace("\"nT\"", "\"T\""),
                "camp.toml:6: field `mag_unit`: `T`: unknown magnetometer unit",
            ),
            (
                CAMP.replace("mag_unit = \"nT\"", "acc_unit = \"G\""),
                "camp.toml:6: field `acc_unit`: `G`: unknown accelerometer unit",
            ),
            (
                CAMP.replace("ski = \"left\"", "skis = \"left\""),
                "camp.toml:16:1: unknown field `skis`",
            ),
            (
                CAMP.replace("id = \"a1-j1-right\"", "id = \"a1/j1\""),
                "camp.toml:19: field `id`: `a1/j1` must be non-empty",
            ),
            (
                CAMP.replace("file = \"/data/a1/j1_right.csv\"\n", ""),
                "missing field `file`",
            ),
            (
                CAMP.split("[[recording]]").next().unwrap().to_string(),
                "camp.toml:1: field `recording`: no [[recording]] entries",
            ),
            (
                CAMP.replace(
                    "sensitivities = \"fd-central\"",
                    "mag_ref_ut = [21000.0, 1500.0, 43000.0]",
                ),
                "camp.toml:8: field `mag_ref_ut`: |B| = ",
            ),
            (
                CAMP.replace(
                    "sensitivities = \"fd-central\"",
                    "mag_ref_ut = [21.0, 1.5, 43.0, 0.0]",
                ),
                "camp.toml:8: field `mag_ref_ut`: expected [N, E, D] in µT, found 4 numbers",
            ),
        ];
        for (text, expected) in cases {
            let (_d, r) = load(&text);
            let msg = r.unwrap_err().to_string();
            assert!(msg.contains(expected), "{msg}\nexpected: {expected}");
            assert!(msg.len() < 600, "{msg}");
        }
    }

    #[test]
    fn an_explicit_field_allows_dates_outside_the_model() {
        let text = CAMP.replace("2025-08-15", "2016-08-10").replace(
            "sensitivities = \"fd-central\"",
            "mag_ref_ut = [21.0, 1.5, 43.0]",
        );
        let (_d, c) = load(&text);
        assert_eq!(c.unwrap().defaults.mag_ref_ned_ut, Some([21.0, 1.5, 43.0]));
    }

    #[test]
    fn a_missing_manifest() {
        let dir = testutil::dir();
        let e = load_camp(&dir.path().join("camp.toml")).unwrap_err();
        assert!(matches!(e, FormatError::MissingFile { .. }));
    }
}
