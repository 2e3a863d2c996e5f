//! Recording CSV: one ski of one jump.
//!
//! Header row required; the columns `time_s,gyro_x,gyro_y,gyro_z,acc_x,acc_y,acc_z,mag_x,
//! mag_y,mag_z` in s, rad/s, m/s², µT in the ski (body) frame of the paper's Conventions.
//! Column order is free and extra columns are ignored, so a logger's raw export with its own
//! extra channels can be used as it is. Units other than rad/s, m/s² and µT are converted at
//! load, and the axes read as `--axes` names them ([`Units`]), so everything after loading
//! works in the estimator's units and the body's axes.
//!
//! Loading rejects what would silently spoil an estimate: non-numbers, NaN or infinity, time
//! that is not strictly increasing, gaps longer than the estimator bridges (`--max-gap`), too
//! few samples. A saturated gyro is not an error: [`saturated_samples`] finds the clipped
//! readings, which the estimator bridges like lost samples. The magnetometer's norm is checked
//! against the reference field separately ([`check_mag_norm`]), since that needs the hill and
//! the date (without a hill, against the Earth's field anywhere), and so are rates beyond any
//! gyro ([`check_gyro_range`]) and, where the accelerometer is read as gravity, its norm
//! ([`check_acc_norm`]): each names the unit the values look like.

use std::path::{Path, PathBuf};

use super::FormatError;
use super::error::shown;
use super::table::{TableEnd, read_table};

mod units;

pub(crate) use units::STANDARD_GRAVITY;
pub use units::{AccUnit, Axes, GyroUnit, MagUnit, SignedAxis, Units};

/// The columns a recording must have, in the canonical order.
pub const COLUMNS: [&str; 10] = [
    "time_s", "gyro_x", "gyro_y", "gyro_z", "acc_x", "acc_y", "acc_z", "mag_x", "mag_y", "mag_z",
];

/// Fewer samples than this cannot hold an in-run, a flight and a static window.
pub const MIN_SAMPLES: usize = 50;

/// The longest gap bridged unless `--max-gap` says otherwise, s of missing time.
pub const DEFAULT_MAX_GAP_S: f64 = telemark_estimator::estimate::DEFAULT_MAX_GAP;

/// The largest `--max-gap` accepted, s: the bridged σ was validated on gaps up to 0.5 s (README,
/// "Real recordings"); over seconds the attitude in a gap is a guess of the motion.
pub const MAX_GAP_LIMIT_S: f64 = 2.0;

/// An interval longer than this many median steps is a gap (as the estimator counts it).
const GAP_STEPS: f64 = 1.5;

/// A gyro axis equal to its extreme value for this many consecutive samples is saturated.
pub const SATURATION_RUN: usize = 5;

/// Below this rate (rad/s, ≈ 57 °/s) a repeated extreme value is quantisation, not clipping:
/// low-cost gyros clip at 250 °/s or more.
pub const SATURATION_MIN_RATE: f64 = 1.0;

/// One ski of one jump, in s, rad/s, m/s², µT, body frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// Where it was loaded from, for messages.
    pub path: PathBuf,
    pub time: Vec<f64>,
    pub gyro: Vec<[f64; 3]>,
    pub acc: Vec<[f64; 3]>,
    pub mag: Vec<[f64; 3]>,
}

impl Recording {
    /// The recording with its three sensors read in `axes` (see [`Axes::apply`]).
    pub fn turned(&self, axes: &Axes) -> Recording {
        let turn = |v: &[[f64; 3]]| v.iter().map(|&s| axes.apply(s)).collect();
        Recording {
            path: self.path.clone(),
            time: self.time.clone(),
            gyro: turn(&self.gyro),
            acc: turn(&self.acc),
            mag: turn(&self.mag),
        }
    }

    /// Samples `samples` of the recording (one jump of a longer one), on the recording's own
    /// time axis and under its path, so that outputs and messages still refer to the file.
    pub fn slice(&self, samples: std::ops::Range<usize>) -> Recording {
        Recording {
            path: self.path.clone(),
            time: self.time[samples.clone()].to_vec(),
            gyro: self.gyro[samples.clone()].to_vec(),
            acc: self.acc[samples.clone()].to_vec(),
            mag: self.mag[samples].to_vec(),
        }
    }
}

/// `--max-gap` (and the camp's `max_gap`): finite, not negative, at most [`MAX_GAP_LIMIT_S`].
pub fn check_max_gap(seconds: f64) -> Result<f64, String> {
    if seconds.is_finite() && (0.0..=MAX_GAP_LIMIT_S).contains(&seconds) {
        Ok(seconds)
    } else {
        Err(format!(
            "{} s is not a gap length from 0 to {MAX_GAP_LIMIT_S} s",
            shown(seconds)
        ))
    }
}

/// Loads and checks a recording, converting to rad/s and µT; gaps up to the default
/// [`DEFAULT_MAX_GAP_S`].
pub fn load_recording(path: &Path, units: Units) -> Result<Recording, FormatError> {
    let bytes = super::read_bytes(path)?;
    parse_recording(path, &bytes, units)
}

/// As [`load_recording`], from the file's bytes; `path` is what messages name.
pub fn parse_recording(path: &Path, bytes: &[u8], units: Units) -> Result<Recording, FormatError> {
    parse_recording_with_gaps(path, bytes, units, DEFAULT_MAX_GAP_S)
}

/// As [`parse_recording`], with gaps up to `max_gap` s of missing time.
pub fn parse_recording_with_gaps(
    path: &Path,
    bytes: &[u8],
    units: Units,
    max_gap: f64,
) -> Result<Recording, FormatError> {
    let mut rec = Recording {
        path: path.to_path_buf(),
        time: Vec::new(),
        gyro: Vec::new(),
        acc: Vec::new(),
        mag: Vec::new(),
    };
    let mut lines = Vec::new();
    let (kg, ka, km) = (
        units.gyro.to_rad_per_s(),
        units.acc.to_meters_per_s2(),
        units.mag.to_micro_tesla(),
    );
    let end = read_table(path, bytes, &COLUMNS, |line, v| {
        // A unit conversion can overflow what the file holds (1e307 gauss).
        let converted = |k: usize, factor: f64| {
            let x = v[k] * factor;
            if x.is_finite() {
                Ok(x)
            } else {
                Err(FormatError::NotFinite {
                    path: path.to_path_buf(),
                    line,
                    column: COLUMNS[k].to_string(),
                    value: shown(v[k]),
                })
            }
        };
        rec.time.push(v[0]);
        let axes = &units.axes;
        rec.gyro
            .push(axes.apply([converted(1, kg)?, converted(2, kg)?, converted(3, kg)?]));
        rec.acc
            .push(axes.apply([converted(4, ka)?, converted(5, ka)?, converted(6, ka)?]));
        rec.mag
            .push(axes.apply([converted(7, km)?, converted(8, km)?, converted(9, km)?]));
        lines.push(line);
        Ok(())
    })?;
    check_time(&rec, &lines, end, max_gap)?;
    Ok(rec)
}

fn check_time(
    rec: &Recording,
    lines: &[u64],
    end: TableEnd,
    max_gap: f64,
) -> Result<(), FormatError> {
    let t = &rec.time;
    for i in 1..t.len() {
        if t[i] <= t[i - 1] {
            return Err(FormatError::TimeNotIncreasing {
                path: rec.path.clone(),
                line: lines[i],
                previous: t[i - 1],
                time: t[i],
            });
        }
    }
    if t.len() < MIN_SAMPLES {
        return Err(FormatError::TooFewSamples {
            path: rec.path.clone(),
            line: end.line,
            found: t.len(),
            minimum: MIN_SAMPLES,
        });
    }
    let mut steps: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    steps.sort_by(f64::total_cmp);
    let step = steps[steps.len() / 2];
    for i in 1..t.len() {
        let dt = t[i] - t[i - 1];
        // As the estimator bridges it: the time without samples beyond one step.
        if dt > GAP_STEPS * step && dt - step > max_gap + 0.5 * step {
            return Err(FormatError::Gap {
                path: rec.path.clone(),
                line: lines[i],
                from: t[i - 1],
                to: t[i],
                step,
                missing: dt - step,
                max: max_gap,
            });
        }
    }
    Ok(())
}

/// Per gyro axis, its saturated readings (empty for an axis that does not saturate): an axis
/// that holds its extreme value (at least [`SATURATION_MIN_RATE`]) for [`SATURATION_RUN`]
/// consecutive samples clipped there, and every reading at that extreme, of either sign, is
/// clipped.
pub fn saturated_samples(rec: &Recording) -> [Vec<bool>; 3] {
    std::array::from_fn(|axis| {
        let extreme = rec.gyro.iter().map(|g| g[axis].abs()).fold(0.0, f64::max);
        if extreme < SATURATION_MIN_RATE {
            return Vec::new();
        }
        let at_extreme: Vec<bool> = rec.gyro.iter().map(|g| g[axis].abs() == extreme).collect();
        let mut run = 0;
        let clipped = (0..rec.gyro.len()).any(|i| {
            let same = i > 0 && rec.gyro[i][axis] == rec.gyro[i - 1][axis];
            run = if at_extreme[i] && same && run > 0 {
                run + 1
            } else {
                usize::from(at_extreme[i])
            };
            run >= SATURATION_RUN
        });
        if clipped { at_extreme } else { Vec::new() }
    })
}

/// Writes a recording in the canonical column order, in rad/s and µT (for `simulate` and
/// for tests).
pub fn write_recording(path: &Path, rec: &Recording) -> Result<(), FormatError> {
    super::output::write_atomic(path, |w| {
        writeln!(w, "{}", COLUMNS.join(","))?;
        for i in 0..rec.time.len() {
            let (g, a, m) = (rec.gyro[i], rec.acc[i], rec.mag[i]);
            writeln!(
                w,
                "{},{},{},{},{},{},{},{},{},{}",
                rec.time[i], g[0], g[1], g[2], a[0], a[1], a[2], m[0], m[1], m[2]
            )?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formats::testutil;

    /// A clean 100 Hz recording of `n` samples as CSV text (canonical columns).
    fn csv_text(n: usize) -> String {
        let mut s = COLUMNS.join(",") + "\n";
        for i in 0..n {
            let t = i as f64 * 0.01;
            let w = 0.1 * (t * 3.0).sin();
            s += &format!(
                "{t:.2},{w},{},{},0.1,0.2,-9.81,20.5,0.3,43.1\n",
                0.2 * w,
                -0.3 * w
            );
        }
        s
    }

    fn load(text: &str) -> (tempfile::TempDir, Result<Recording, FormatError>) {
        let dir = testutil::dir();
        let p = testutil::write(&dir, "rec.csv", text);
        let r = load_recording(&p, Units::default());
        (dir, r)
    }

    /// Replaces line `line` (1-based) of `text`.
    fn with_line(text: &str, line: usize, new: &str) -> String {
        let mut v: Vec<&str> = text.lines().collect();
        v[line - 1] = new;
        v.join("\n") + "\n"
    }

    #[test]
    fn loads_a_clean_recording() {
        let (_d, r) = load(&csv_text(60));
        let r = r.unwrap();
        assert_eq!(r.time.len(), 60);
        assert_eq!(r.mag[3], [20.5, 0.3, 43.1]);
        assert_eq!(r.acc[0], [0.1, 0.2, -9.81]);
        assert!(r.path.ends_with("rec.csv"));
    }

    #[test]
    fn column_order_is_free_and_extra_columns_are_ignored() {
        let mut s = String::from(
            "temp_c,mag_z,mag_y,mag_x,acc_z,acc_y,acc_x,gyro_z,gyro_y,gyro_x,time_s,note\n",
        );
        for i in 0..60 {
            // The rates vary, so that they do not look saturated.
            let (x, y, z) = (7 + i, 8 - i, 9 + 2 * i);
            s += &format!("21.5,3,2,1,6,5,4,{z},{y},{x},{},x\n", i as f64 * 0.01);
        }
        let (_d, r) = load(&s);
        let r = r.unwrap();
        assert_eq!(r.gyro[10], [17.0, -2.0, 29.0]);
        assert_eq!(r.acc[10], [4.0, 5.0, 6.0]);
        assert_eq!(r.mag[10], [1.0, 2.0, 3.0]);
        assert_eq!(r.time[10], 0.1);
    }

    #[test]
    fn units_are_converted_at_load() {
        let dir = testutil::dir();
        let mut s = COLUMNS.join(",") + "\n";
        for i in 0..60 {
            // Rates fall from their extremes at the first sample (constant extremes would be
            // a saturated gyro).
            s += &format!(
                "{},{},{},{},0,0,1,20000,0,44000\n",
                i as f64 * 0.01,
                180 - i,
                90 - i,
                -45 + i
            );
        }
        let p = testutil::write(&dir, "rec.csv", &s);
        let units = Units {
            gyro: "deg/s".parse().unwrap(),
            acc: "g".parse().unwrap(),
            mag: "nT".parse().unwrap(),
            axes: Axes::default(),
        };
        let r = load_recording(&p, units).unwrap();
        let pi = std::f64::consts::PI;
        assert!((r.gyro[0][0] - pi).abs() < 1e-12);
        assert!((r.gyro[0][1] - pi / 2.0).abs() < 1e-12);
        assert!((r.gyro[0][2] + pi / 4.0).abs() < 1e-12);
        assert!((r.mag[0][0] - 20.0).abs() < 1e-12);
        assert!((r.mag[0][2] - 44.0).abs() < 1e-12);
        assert_eq!(r.acc[0], [0.0, 0.0, 9.80665]);
        for (unit, factor) in [
            ("m/s^2", 1.0),
            ("m/s²", 1.0),
            ("g", 9.80665),
            ("mg", 0.00980665),
        ] {
            assert_eq!(unit.parse::<AccUnit>().unwrap().to_meters_per_s2(), factor);
        }
        let e = "G".parse::<AccUnit>().unwrap_err().to_string();
        assert!(e.contains("`G`") && e.contains("m/s^2, g or mg"), "{e}");
        for (unit, factor) in [("uT", 1.0), ("µT", 1.0), ("mG", 0.1), ("gauss", 100.0)] {
            assert_eq!(unit.parse::<MagUnit>().unwrap().to_micro_tesla(), factor);
        }
        assert_eq!("rad/s".parse::<GyroUnit>().unwrap(), GyroUnit::RadPerS);
        let e = "T".parse::<MagUnit>().unwrap_err().to_string();
        assert!(
            e.contains("`T`") && e.contains("uT, nT, mG or gauss"),
            "{e}"
        );
        let e = "rpm".parse::<GyroUnit>().unwrap_err().to_string();
        assert!(e.contains("rad/s or deg/s"), "{e}");
    }

    #[test]
    fn axes_turn_all_three_sensors_and_only_rotations_are_accepted() {
        let turned: Axes = "-y,x,z".parse().unwrap();
        assert_eq!(turned.apply([1.0, 2.0, 3.0]), [-2.0, 1.0, 3.0]);
        assert_eq!(turned.name(), "-y,x,z");
        assert_eq!("−y, x, z".parse::<Axes>().unwrap(), turned);
        // Read turned and then turned back: as the file is.
        let back: Axes = "y,-x,z".parse().unwrap();
        assert_eq!(turned.then(&back), Axes::default());
        let v = [0.3, -1.2, 4.5];
        let twice = turned.then(&turned);
        assert_eq!(twice.apply(v), turned.apply(turned.apply(v)));
        assert_eq!(twice.name(), "-x,-y,z");
        let all: Vec<Axes> = Axes::rotations().collect();
        assert_eq!(all.len(), 24);
        assert_eq!(all[0], Axes::default());
        for (i, a) in all.iter().enumerate() {
            assert_eq!(
                a.name().parse::<Axes>().unwrap(),
                *a,
                "a rotation reads back"
            );
            assert!(!all[..i].contains(a), "{} twice", a.name());
        }
        for (bad, why) in [
            ("x,y", "not three axes"),
            ("x,y,w", "`w` is not an axis"),
            ("x,x,z", "an axis named twice"),
            ("-x,y,z", "a mirror, not a rotation"),
            ("y,x,z", "a mirror, not a rotation"),
        ] {
            let e = bad.parse::<Axes>().unwrap_err().to_string();
            assert!(
                e.contains(why) && e.contains("`-y,x,z` for a sensor"),
                "{bad}: {e}"
            );
        }
        // Read at load, for every sensor.
        let dir = testutil::dir();
        let p = testutil::write(&dir, "rec.csv", &csv_text(60));
        let plain = load_recording(&p, Units::default()).unwrap();
        let units = Units {
            axes: turned,
            ..Units::default()
        };
        let read = load_recording(&p, units).unwrap();
        for k in [0, 59] {
            assert_eq!(read.gyro[k], turned.apply(plain.gyro[k]));
            assert_eq!(read.acc[k], turned.apply(plain.acc[k]));
            assert_eq!(read.mag[k], turned.apply(plain.mag[k]));
        }
    }

    /// A value finite in the file can overflow in the conversion (1e307 gauss is 1e309 µT);
    /// it was accepted as infinity.
    #[test]
    fn a_conversion_that_overflows_is_refused() {
        let text = with_line(&csv_text(60), 5, "0.03,0.1,0.2,0.3,0.1,0.2,-9.8,1e307,0,43");
        let dir = testutil::dir();
        let p = testutil::write(&dir, "rec.csv", &text);
        let gauss = Units {
            mag: MagUnit::Gauss,
            ..Units::default()
        };
        let e = load_recording(&p, gauss).unwrap_err().to_string();
        assert!(
            e.contains("rec.csv:5: column `mag_x`: `1e307` is not a finite"),
            "{e}"
        );
        assert!(load_recording(&p, Units::default()).is_ok());
    }

    #[test]
    fn missing_file() {
        let dir = testutil::dir();
        let p = dir.path().join("nope.csv");
        let e = load_recording(&p, Units::default()).unwrap_err();
        assert!(matches!(e, FormatError::MissingFile { .. }));
        assert!(e.to_string().ends_with("nope.csv: no such file"), "{e}");
    }

    #[test]
    fn misnamed_column_suggests_the_closest_name() {
        let text = csv_text(60).replacen("gyro_y", "gyro-y", 1);
        let (_d, r) = load(&text);
        let e = r.unwrap_err();
        let msg = e.to_string();
        assert!(
            matches!(&e, FormatError::MissingColumn { column, suggestion: Some(s), .. }
                if column == "gyro_y" && s == "gyro-y")
        );
        assert!(msg.contains("rec.csv:1: missing column `gyro_y`"), "{msg}");
        assert!(msg.contains("(did you mean `gyro-y`?)"), "{msg}");
        // Case mistakes are suggested too.
        let (_d, r) = load(&csv_text(60).replacen("mag_z", "Mag_Z", 1));
        let msg = r.unwrap_err().to_string();
        assert!(
            msg.contains("missing column `mag_z` (did you mean `Mag_Z`?)"),
            "{msg}"
        );
    }

    #[test]
    fn missing_column_lists_the_header() {
        let text = csv_text(60).replacen(",acc_z", ",pressure", 1);
        let (_d, r) = load(&text);
        let msg = r.unwrap_err().to_string();
        assert!(msg.contains("rec.csv:1: missing column `acc_z`; the header has: `time_s,"));
        assert!(!msg.contains("did you mean"), "{msg}");
    }

    #[test]
    fn missing_header_row() {
        let text = csv_text(60);
        let no_header: String = text.lines().skip(1).map(|l| format!("{l}\n")).collect();
        for t in [no_header.as_str(), ""] {
            let (_d, r) = load(t);
            let e = r.unwrap_err();
            assert!(matches!(e, FormatError::MissingHeader { .. }), "{e:?}");
            assert!(e.to_string().contains("rec.csv:1: no header row"), "{e}");
        }
    }

    #[test]
    fn invalid_utf8_names_the_line() {
        let dir = testutil::dir();
        let mut bytes = csv_text(60).into_bytes();
        let pos = bytes
            .iter()
            .enumerate()
            .filter(|(_, b)| **b == b'\n')
            .nth(3)
            .unwrap()
            .0;
        bytes.insert(pos - 1, 0xff);
        let p = dir.path().join("rec.csv");
        std::fs::write(&p, bytes).unwrap();
        let e = load_recording(&p, Units::default()).unwrap_err();
        assert!(
            e.to_string()
                .contains("rec.csv:4: column `mag_z`: not valid UTF-8 text"),
            "{e}"
        );
    }

    #[test]
    fn duplicated_column_is_ambiguous() {
        let text = csv_text(60).replacen(",acc_z", ",acc_x", 1);
        let (_d, r) = load(&text);
        let e = r.unwrap_err();
        assert!(matches!(e, FormatError::DuplicateColumn { .. }));
        assert!(
            e.to_string()
                .contains("rec.csv:1: column `acc_x` appears more than once")
        );
    }

    #[test]
    fn non_numeric_field_names_line_and_column() {
        let text = with_line(&csv_text(60), 5, "0.03,0.1,0.2,0.3,0.1,abc,-9.8,20,0,43");
        let (_d, r) = load(&text);
        let e = r.unwrap_err();
        assert!(matches!(e, FormatError::NotNumeric { line: 5, .. }));
        assert!(
            e.to_string()
                .contains("rec.csv:5: column `acc_y`: `abc` is not a number"),
            "{e}"
        );
    }

    #[test]
    fn nan_and_infinity_are_rejected() {
        for bad in ["NaN", "inf", "-inf"] {
            let line = format!("0.03,0.1,0.2,0.3,0.1,0.2,-9.8,20,0,{bad}");
            let (_d, r) = load(&with_line(&csv_text(60), 5, &line));
            let e = r.unwrap_err();
            assert!(matches!(e, FormatError::NotFinite { line: 5, .. }), "{e}");
            assert!(
                e.to_string().contains(&format!(
                    "rec.csv:5: column `mag_z`: `{bad}` is not a finite"
                )),
                "{e}"
            );
        }
    }

    #[test]
    fn short_row_names_the_line() {
        let (_d, r) = load(&with_line(&csv_text(60), 7, "0.05,1,2"));
        let e = r.unwrap_err();
        assert!(matches!(e, FormatError::RowLength { line: 7, .. }), "{e}");
        assert!(
            e.to_string().contains(
                "rec.csv:7: column `gyro_z`: missing; the row has 3 fields, the header 10"
            )
        );
    }

    #[test]
    fn time_must_strictly_increase() {
        // Line 10 holds t = 0.08; repeat the previous sample's time there.
        let dup = with_line(&csv_text(60), 10, "0.07,0,0,0,0,0,-9.8,20,0,43");
        let (_d, r) = load(&dup);
        let e = r.unwrap_err();
        assert!(
            matches!(e, FormatError::TimeNotIncreasing { line: 10, .. }),
            "{e}"
        );
        assert!(
            e.to_string()
                .contains("rec.csv:10: column `time_s`: 0.07 s does not come after the previous sample's 0.07 s"),
            "{e}"
        );
        let back = with_line(&csv_text(60), 10, "0.01,0,0,0,0,0,-9.8,20,0,43");
        let (_d, r) = load(&back);
        assert!(matches!(
            r.unwrap_err(),
            FormatError::TimeNotIncreasing { line: 10, .. }
        ));
    }

    #[test]
    fn gaps_longer_than_the_limit_are_rejected() {
        let text = csv_text(200);
        let mut lines: Vec<&str> = text.lines().collect();
        // Remove 51 samples (lines 21..=71): 0.51 s missing from 0.18 s to 0.70 s.
        lines.drain(20..71);
        let (_d, r) = load(&(lines.join("\n") + "\n"));
        let e = r.unwrap_err();
        assert!(matches!(e, FormatError::Gap { line: 21, .. }), "{e:?}");
        assert!(
            e.to_string().ends_with(
                "rec.csv:21: column `time_s`: gap from 0.18 s to 0.7 s: 0.51 s without samples beyond the median step of 0.01 s, more than the 0.5 s that are bridged (--max-gap, or `max_gap` in a camp's [defaults])"
            ),
            "{e}"
        );
        // 0.5 s missing are bridged by default, and more with a higher limit.
        let mut lines: Vec<&str> = text.lines().collect();
        lines.drain(20..70);
        let (_d, r) = load(&(lines.join("\n") + "\n"));
        assert_eq!(r.unwrap().time.len(), 150);
        let mut lines: Vec<&str> = text.lines().collect();
        lines.drain(20..71);
        let bytes = lines.join("\n") + "\n";
        let r = parse_recording_with_gaps(
            Path::new("rec.csv"),
            bytes.as_bytes(),
            Units::default(),
            0.6,
        );
        assert_eq!(r.unwrap().time.len(), 149);
        assert!(check_max_gap(0.6).is_ok());
        assert_eq!(
            check_max_gap(5.0).unwrap_err(),
            "5 s is not a gap length from 0 to 2 s"
        );
    }

    #[test]
    fn irregular_short_steps_are_not_gaps() {
        let mut s = COLUMNS.join(",") + "\n";
        for i in 0..60 {
            // Every tenth step is 2 ms instead of 10 ms (logger jitter).
            let t = i as f64 * 0.01 + if i % 10 == 5 { -0.008 } else { 0.0 };
            s += &format!("{t:.3},{},0,0,0,0,-9.8,20,0,43\n", 0.01 * i as f64);
        }
        let (_d, r) = load(&s);
        assert_eq!(r.unwrap().time.len(), 60);
    }

    #[test]
    fn too_few_samples() {
        let (_d, r) = load(&csv_text(MIN_SAMPLES - 1));
        let e = r.unwrap_err();
        assert!(matches!(e, FormatError::TooFewSamples { found: 49, .. }));
        assert!(
            e.to_string().contains(
                "rec.csv:51: the recording ends after 49 samples; at least 50 are needed"
            )
        );
        let (_d, r) = load(&(COLUMNS.join(",") + "\n"));
        assert!(matches!(
            r.unwrap_err(),
            FormatError::TooFewSamples { found: 0, .. }
        ));
    }

    #[test]
    fn saturated_gyro_readings_are_found_not_refused() {
        let mut text = csv_text(60);
        // gyro_z clipped at -34.9 rad/s (2000 °/s) on lines 31..=36, once more on line 40 and at
        // +34.9 on line 45.
        for (line, v) in (31..=36)
            .map(|l| (l, -34.9))
            .chain([(40, -34.9), (45, 34.9)])
        {
            let t = (line - 2) as f64 * 0.01;
            text = with_line(&text, line, &format!("{t:.2},0.1,0.2,{v},0,0,-9.8,20,0,43"));
        }
        let (_d, r) = load(&text);
        let rec = r.expect("a saturated gyro is not an error");
        let [x, y, z] = saturated_samples(&rec);
        assert!(x.is_empty() && y.is_empty());
        let flagged: Vec<usize> = (0..z.len()).filter(|&k| z[k]).collect();
        // Line L holds sample L - 2.
        assert_eq!(flagged, [29, 30, 31, 32, 33, 34, 38, 43]);
        // The same extreme value reached only briefly is motion, not clipping.
        let mut text = csv_text(60);
        for line in 31..=34 {
            let t = (line - 2) as f64 * 0.01;
            text = with_line(
                &text,
                line,
                &format!("{t:.2},0.1,0.2,-34.9,0,0,-9.8,20,0,43"),
            );
        }
        let (_d, r) = load(&text);
        assert!(saturated_samples(&r.unwrap()).iter().all(Vec::is_empty));
    }

    #[test]
    fn quantised_slow_gyro_is_not_saturation() {
        let mut s = COLUMNS.join(",") + "\n";
        for i in 0..60 {
            s += &format!("{},0.01,0,0,0,0,-9.8,20,0,43\n", i as f64 * 0.01);
        }
        let (_d, r) = load(&s);
        assert!(saturated_samples(&r.unwrap()).iter().all(Vec::is_empty));
    }

    #[test]
    fn write_then_load_round_trips() {
        let dir = testutil::dir();
        let p = testutil::write(&dir, "a.csv", &csv_text(60));
        let r = load_recording(&p, Units::default()).unwrap();
        let q = dir.path().join("b.csv");
        write_recording(&q, &r).unwrap();
        let mut s = load_recording(&q, Units::default()).unwrap();
        s.path = r.path.clone();
        assert_eq!(r, s);
    }
}
