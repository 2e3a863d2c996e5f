//! Hill TOML and the built-in catalogue.
//!
//! A hill gives the estimator two things: where it is (for the World Magnetic Model) and its
//! in-run geometry, the straight ramp's gradient γ and the take-off table's α, which become
//! the pseudo pitch measurements θ = -γ and θ = -α. The azimuth of the hill axis fixes the
//! hill frame, in which yaw is measured and into which the reference field is rotated.
//!
//! ```toml
//! name = "Adlerschanze HS108, Hinterzarten"
//! latitude_deg = 47.899167
//! longitude_deg = 8.110833
//! altitude_m = 885.0
//! azimuth_deg = 0.0          # hill axis (downhill), clockwise from true north
//! inrun_angle_deg = 35.0     # γ, from the FIS hill certificate
//! takeoff_angle_deg = 10.5   # α
//! ```
//!
//! The catalogue only holds values found in published sources, each with its source; a value
//! that could not be found is absent (and such a hill must be completed in a file), and a
//! value from a source weaker than a FIS certificate is flagged as unverified.

use std::path::Path;

use serde::{Deserialize, Serialize};
use toml::Spanned;

use telemark_estimator::estimate::HillGeometry;

use super::error::shown;
use super::{FormatError, parse_toml, read_bytes, span_line, utf8_text};

/// A hill, in degrees and metres.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Hill {
    pub name: String,
    /// WGS 84.
    pub latitude_deg: f64,
    /// WGS 84, east positive.
    pub longitude_deg: f64,
    /// Above sea level; the difference to the WGS 84 ellipsoid height (≈ 50 m in central
    /// Europe) changes the model field by far less than its own uncertainty.
    pub altitude_m: f64,
    /// Hill axis, pointing downhill, clockwise from true north.
    pub azimuth_deg: f64,
    /// γ: gradient of the straight in-run ramp.
    pub inrun_angle_deg: f64,
    /// α: gradient of the take-off table.
    pub takeoff_angle_deg: f64,
}

impl Hill {
    /// The in-run's and the take-off table's gradients, rad, as the estimator takes them.
    pub fn geometry(&self) -> HillGeometry {
        HillGeometry {
            gamma: self.inrun_angle_deg.to_radians(),
            alpha: self.takeoff_angle_deg.to_radians(),
        }
    }
}

/// The numeric fields of a hill, in the order of [`CatalogueHill::values`].
pub const HILL_FIELDS: [&str; 6] = [
    "latitude_deg",
    "longitude_deg",
    "altitude_m",
    "azimuth_deg",
    "inrun_angle_deg",
    "takeoff_angle_deg",
];

/// One catalogue value and where it comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sourced {
    /// `None`: no published value was found.
    pub value: Option<f64>,
    /// False when the source is weaker than a FIS certificate or official page (a
    /// newspaper, a fan site, the town's altitude for the hill's).
    pub verified: bool,
    pub source: &'static str,
}

const fn known(value: f64, source: &'static str) -> Sourced {
    Sourced {
        value: Some(value),
        verified: true,
        source,
    }
}

const fn unverified(value: f64, source: &'static str) -> Sourced {
    Sourced {
        value: Some(value),
        verified: false,
        source,
    }
}

const UNKNOWN: Sourced = Sourced {
    value: None,
    verified: false,
    source: "no published value found",
};

/// A built-in hill.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CatalogueHill {
    /// What to pass as `--hill`.
    pub key: &'static str,
    pub name: &'static str,
    pub note: &'static str,
    /// In the order of [`HILL_FIELDS`].
    pub values: [Sourced; 6],
}

const WIKI_ADLER: &str = "de.wikipedia.org/wiki/Adler-Skistadion (47° 53′ 57″ N, 8° 6′ 39″ O)";
const WIKI_OLYMPIA: &str = "de.wikipedia.org/wiki/Große_Olympiaschanze via de-academic.com (47° 28′ 52,6″ N, 11° 7′ 3,9″ O)";
const WIKI_HOCHFIRST: &str = "de.wikipedia.org/wiki/Hochfirstschanze, 2007 copy on wikipedia.classicistranieri.com (47° 54′ 15″ N, 8° 13′ 09″ O)";

/// The built-in hills. Values are only those found in the sources named with each; see
/// [`Sourced`].
pub const CATALOGUE: &[CatalogueHill] = &[
    CatalogueHill {
        key: "hinterzarten-hs108",
        name: "Adlerschanze (Rothaus-Schanze) HS108, Hinterzarten",
        note: "the paper's hill, in its profile before the 2020-22 rebuild (now HS111); γ and the azimuth are on the FIS certificate HS108_2009 cited by the paper, which could not be consulted",
        values: [
            known(47.899167, WIKI_ADLER),
            known(8.110833, WIKI_ADLER),
            unverified(
                885.0,
                "xxl-sports.eu/de/skocznia-orlow-hinterzarten-ger: altitude of the site (\"Auf der Höhe 885 M\")",
            ),
            UNKNOWN,
            UNKNOWN,
            unverified(
                10.5,
                "xxl-sports.eu/de/skocznia-orlow-hinterzarten-ger: Schwellenneigungswinkel 10,50°",
            ),
        ],
    },
    CatalogueHill {
        key: "hinterzarten-hs111",
        name: "Adlerschanze (Rothaus-Schanze) HS111, Hinterzarten",
        note: "the same hill after the 2020-22 rebuild of the in-run (K100)",
        values: [
            known(47.899167, WIKI_ADLER),
            known(8.110833, WIKI_ADLER),
            unverified(
                885.0,
                "xxl-sports.eu/de/skocznia-orlow-hinterzarten-ger: altitude of the site (\"Auf der Höhe 885 M\")",
            ),
            UNKNOWN,
            UNKNOWN,
            unverified(
                11.2,
                "skispringen.com/sommer-grand-prix-hinterzarten-2017 (updated after 2022): Neigung Schanzentisch 11,2°",
            ),
        ],
    },
    CatalogueHill {
        key: "garmisch-hs142",
        name: "Große Olympiaschanze HS142, Garmisch-Partenkirchen",
        note: "the hill built in 2007; α of the old HS125 hill (10.5°) does not apply",
        values: [
            known(47.481269, WIKI_OLYMPIA),
            known(11.117750, WIKI_OLYMPIA),
            UNKNOWN,
            UNKNOWN,
            unverified(
                35.0,
                "B.T. (Danish newspaper), 2016-01-01, via pressreader.com: \"Rampen hælder 35 grader\"",
            ),
            UNKNOWN,
        ],
    },
    CatalogueHill {
        key: "titisee-neustadt-hs142",
        name: "Hochfirstschanze HS142, Titisee-Neustadt",
        note: "profile of 2003 (K125)",
        values: [
            known(47.904167, WIKI_HOCHFIRST),
            known(8.219167, WIKI_HOCHFIRST),
            UNKNOWN,
            UNKNOWN,
            UNKNOWN,
            unverified(
                11.0,
                "Wikipedia, 2007 copy: Neigungswinkel am Schanzentisch 11,0°",
            ),
        ],
    },
];

impl CatalogueHill {
    /// The hill, if every value is known.
    pub fn hill(&self) -> Result<Hill, FormatError> {
        let missing: Vec<String> = HILL_FIELDS
            .iter()
            .zip(&self.values)
            .filter(|(_, v)| v.value.is_none())
            .map(|(f, _)| f.to_string())
            .collect();
        if !missing.is_empty() {
            return Err(FormatError::IncompleteHill {
                name: self.key.to_string(),
                missing,
            });
        }
        let v = self.values.map(|s| s.value.unwrap_or_default());
        Ok(Hill {
            name: self.name.to_string(),
            latitude_deg: v[0],
            longitude_deg: v[1],
            altitude_m: v[2],
            azimuth_deg: v[3],
            inrun_angle_deg: v[4],
            takeoff_angle_deg: v[5],
        })
    }

    /// A hill TOML with the known values and their sources, and the missing ones commented
    /// out, for the user to complete from the hill certificate.
    pub fn toml_template(&self) -> String {
        let mut s = format!("# {}\n# {}\nname = {:?}\n", self.key, self.note, self.name);
        for (field, v) in HILL_FIELDS.iter().zip(&self.values) {
            match v.value {
                Some(x) => {
                    let flag = if v.verified { "" } else { "unverified: " };
                    s += &format!("{field} = {x:?}  # {flag}{}\n", v.source);
                }
                None => s += &format!("# {field} =   # not published in the catalogue's sources\n"),
            }
        }
        s
    }
}

/// Finds a catalogue hill by key (case-insensitive).
pub fn find_in_catalogue(key: &str) -> Option<&'static CatalogueHill> {
    CATALOGUE.iter().find(|c| c.key.eq_ignore_ascii_case(key))
}

/// A catalogue key or a hill TOML path: wherever a built-in name works, a file does.
pub fn resolve_hill(name_or_path: &str) -> Result<Hill, FormatError> {
    resolve_hill_in(name_or_path, Path::new(""))
}

/// As [`resolve_hill`], with a relative path taken relative to `base` (a manifest's folder).
pub(crate) fn resolve_hill_in(name_or_path: &str, base: &Path) -> Result<Hill, FormatError> {
    if let Some(c) = find_in_catalogue(name_or_path) {
        return c.hill();
    }
    let path = base.join(name_or_path);
    let looks_like_path = name_or_path.contains(['/', '\\']) || name_or_path.ends_with(".toml");
    if path.exists() || looks_like_path {
        return load_hill(&path);
    }
    Err(FormatError::UnknownHill {
        name: name_or_path.to_string(),
        known: CATALOGUE.iter().map(|c| c.key.to_string()).collect(),
    })
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawHill {
    name: Spanned<String>,
    latitude_deg: Spanned<f64>,
    longitude_deg: Spanned<f64>,
    altitude_m: Spanned<f64>,
    azimuth_deg: Spanned<f64>,
    inrun_angle_deg: Spanned<f64>,
    takeoff_angle_deg: Spanned<f64>,
}

/// Loads and checks a hill TOML.
pub fn load_hill(path: &Path) -> Result<Hill, FormatError> {
    parse_hill(path, &read_bytes(path)?)
}

/// As [`load_hill`], from the file's bytes; `path` is what messages name.
pub fn parse_hill(path: &Path, bytes: &[u8]) -> Result<Hill, FormatError> {
    let text = utf8_text(path, bytes)?;
    let raw: RawHill = parse_toml(path, text)?;
    let bad = |field: &str, v: &Spanned<f64>, message: String| FormatError::InvalidField {
        path: path.to_path_buf(),
        line: span_line(text, v),
        field: field.to_string(),
        message: format!("{} {message}", shown(*v.get_ref())),
    };
    let check = |field: &str, v: &Spanned<f64>, lo: f64, hi: f64| {
        let x = *v.get_ref();
        if x.is_finite() && (lo..=hi).contains(&x) {
            Ok(x)
        } else {
            Err(bad(field, v, format!("is outside [{lo}, {hi}]")))
        }
    };
    if raw.name.get_ref().trim().is_empty() {
        return Err(FormatError::InvalidField {
            path: path.to_path_buf(),
            line: span_line(text, &raw.name),
            field: "name".into(),
            message: "is empty".into(),
        });
    }
    let hill = Hill {
        name: raw.name.get_ref().clone(),
        latitude_deg: check("latitude_deg", &raw.latitude_deg, -90.0, 90.0)?,
        longitude_deg: check("longitude_deg", &raw.longitude_deg, -180.0, 180.0)?,
        altitude_m: check("altitude_m", &raw.altitude_m, -500.0, 9000.0)?,
        azimuth_deg: check("azimuth_deg", &raw.azimuth_deg, -360.0, 360.0)?,
        inrun_angle_deg: check("inrun_angle_deg", &raw.inrun_angle_deg, 0.0, 90.0)?,
        takeoff_angle_deg: check("takeoff_angle_deg", &raw.takeoff_angle_deg, 0.0, 90.0)?,
    };
    if hill.takeoff_angle_deg >= hill.inrun_angle_deg {
        return Err(bad(
            "takeoff_angle_deg",
            &raw.takeoff_angle_deg,
            format!(
                "is not smaller than inrun_angle_deg = {} (the table is flatter than the ramp)",
                shown(hill.inrun_angle_deg)
            ),
        ));
    }
    Ok(hill)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formats::testutil;

    const GOOD: &str = "name = \"Test hill\"\nlatitude_deg = 47.9\nlongitude_deg = 8.11\n\
        altitude_m = 900\nazimuth_deg = 30.0\ninrun_angle_deg = 35.0\ntakeoff_angle_deg = 10.5\n";

    #[test]
    fn loads_a_hill_file_by_path_wherever_a_name_works() {
        let dir = testutil::dir();
        let p = testutil::write(&dir, "hill.toml", GOOD);
        let h = resolve_hill(p.to_str().unwrap()).unwrap();
        assert_eq!(h.name, "Test hill");
        assert_eq!(h.altitude_m, 900.0);
        assert_eq!(h.inrun_angle_deg, 35.0);
        assert_eq!(h.takeoff_angle_deg, 10.5);
        assert_eq!(load_hill(&p).unwrap(), h);
        // Relative to a base folder (a camp manifest's).
        assert_eq!(resolve_hill_in("hill.toml", dir.path()).unwrap(), h);
    }

    #[test]
    fn unknown_hill_lists_the_catalogue() {
        let e = resolve_hill("holmenkollen").unwrap_err();
        assert!(matches!(e, FormatError::UnknownHill { .. }));
        let msg = e.to_string();
        assert!(
            msg.starts_with("unknown hill `holmenkollen`: not in the catalogue"),
            "{msg}"
        );
        for c in CATALOGUE {
            assert!(msg.contains(c.key), "{msg}");
        }
    }

    #[test]
    fn a_missing_hill_file_is_a_missing_file() {
        let e = resolve_hill("hills/nope.toml").unwrap_err();
        assert!(matches!(e, FormatError::MissingFile { .. }), "{e}");
        assert!(e.to_string().contains("hills/nope.toml: no such file"));
    }

    #[test]
    fn catalogue_values_are_sourced_and_gaps_are_not_filled() {
        let mut keys: Vec<&str> = CATALOGUE.iter().map(|c| c.key).collect();
        keys.sort_unstable();
        keys.dedup();
        assert_eq!(keys.len(), CATALOGUE.len());
        let paper = find_in_catalogue("Hinterzarten-HS108").expect("the paper's hill");
        assert_eq!(paper.values[5].value, Some(10.5));
        for c in CATALOGUE {
            for v in c.values {
                assert!(!v.source.is_empty());
                if v.value.is_none() {
                    assert!(!v.verified);
                }
            }
            // Resolving by name reports exactly the missing fields.
            match c.hill() {
                Ok(h) => assert_eq!(resolve_hill(c.key).unwrap(), h),
                Err(FormatError::IncompleteHill { name, missing }) => {
                    assert_eq!(name, c.key);
                    assert!(!missing.is_empty());
                    let msg = resolve_hill(c.key).unwrap_err().to_string();
                    assert!(msg.contains("no published value for"), "{msg}");
                    assert!(msg.contains(&missing[0]), "{msg}");
                }
                Err(e) => panic!("{e}"),
            }
        }
        let e = find_in_catalogue("hinterzarten-hs108")
            .unwrap()
            .hill()
            .unwrap_err();
        assert!(
            e.to_string().contains("azimuth_deg, inrun_angle_deg"),
            "{e}"
        );
    }

    #[test]
    fn catalogue_template_completed_by_the_user_loads() {
        let c = find_in_catalogue("hinterzarten-hs108").unwrap();
        let template = c.toml_template();
        assert!(template.contains("takeoff_angle_deg = 10.5  # unverified: xxl-sports.eu"));
        assert!(template.contains("# inrun_angle_deg ="));
        let completed = template
            .replace("# azimuth_deg =", "azimuth_deg = 12.0")
            .replace("# inrun_angle_deg =", "inrun_angle_deg = 35.0");
        let dir = testutil::dir();
        let p = testutil::write(&dir, "adler.toml", &completed);
        let h = load_hill(&p).unwrap();
        assert_eq!(h.latitude_deg, 47.899167);
        assert_eq!(h.azimuth_deg, 12.0);
        assert_eq!(h.takeoff_angle_deg, 10.5);
    }

    #[test]
    fn text_that_is_not_utf8_is_located() {
        let mut bytes = GOOD.as_bytes().to_vec();
        let at = GOOD.find("altitude_m = 9").unwrap() + "altitude_m = ".len();
        bytes.insert(at, 0xb5); // a Latin-1 µ
        let e = parse_hill(Path::new("h.toml"), &bytes)
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "h.toml:4:14: not valid UTF-8 text; save the file as UTF-8"
        );
    }

    #[test]
    fn bad_hill_files_name_line_and_field() {
        let dir = testutil::dir();
        let cases = [
            (
                GOOD.replace("latitude_deg = 47.9", "latitude_deg = 147.9"),
                "hill.toml:2: field `latitude_deg`: 147.9 is outside [-90, 90]",
            ),
            (
                GOOD.replace("takeoff_angle_deg = 10.5", "takeoff_angle_deg = 40"),
                "hill.toml:7: field `takeoff_angle_deg`: 40 is not smaller than inrun_angle_deg = 35",
            ),
            (
                GOOD.replace("inrun_angle_deg", "inrun_angle"),
                "hill.toml:6:1: unknown field `inrun_angle`",
            ),
            (
                GOOD.replace("altitude_m = 900\n", ""),
                "missing field `altitude_m`",
            ),
            (
                GOOD.replace("30.0", "\"north\""),
                "hill.toml:5:15: invalid type: string \"north\", expected f64",
            ),
            (
                GOOD.replace("Test hill", " "),
                "hill.toml:1: field `name`: is empty",
            ),
            // A huge value in exponent form, not as 301 digits.
            (
                GOOD.replace("47.9", "1e300"),
                "hill.toml:2: field `latitude_deg`: 1e300 is outside [-90, 90]",
            ),
            // Found by fuzzing: a long quoted value filled the message, cutting what follows it.
            (
                GOOD.replace("30.0", &format!("\"{}\"", "m7".repeat(500))),
                "hill.toml:5:15: invalid type: string \"m7m7m7m7m7m7m7m7m7m7m7m7m7m7m7m7m7m7m7m7…\", expected f64",
            ),
            // Columns count characters, not bytes (µ is two bytes).
            (
                GOOD.replace("name = \"Test hill\"", "name = \"µµ\" x"),
                "hill.toml:1:13: ",
            ),
        ];
        for (text, expected) in cases {
            let p = testutil::write(&dir, "hill.toml", &text);
            let msg = load_hill(&p).unwrap_err().to_string();
            assert!(msg.contains(expected), "{msg}\nexpected: {expected}");
        }
    }
}
