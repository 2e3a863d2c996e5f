//! The one error type of the file layer, and the warnings.
//!
//! Every variant carries the file and, where there is one, the line and the column or field,
//! because the user has to find the mistake in a file the tool did not write. The `Display`
//! text starts with `file:line:` like a compiler's, so editors and terminals can jump to it.

use std::fmt;
use std::path::{Path, PathBuf};

/// Why a file could not be used.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FormatError {
    /// The file does not exist.
    #[error("{}: no such file", .path.display())]
    MissingFile { path: PathBuf },

    /// The file exists but could not be read.
    #[error("{}: cannot read: {source}", .path.display())]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },

    /// The first line is not a header (empty, or numbers): the columns cannot be named.
    #[error(
        "{}:1: no header row; the first line must name the columns, e.g. `time_s,gyro_x,gyro_y,gyro_z,acc_x,acc_y,acc_z,mag_x,mag_y,mag_z`",
        .path.display()
    )]
    MissingHeader { path: PathBuf },

    /// A required CSV column is absent (possibly misspelt: then `suggestion` is the header
    /// name that looks like it).
    #[error(
        "{}:1: missing column `{column}`{}; the header has: {}",
        .path.display(),
        .suggestion.as_ref().map(|s| format!(" (did you mean `{}`?)", excerpt(s))).unwrap_or_default(),
        header_list(.header)
    )]
    MissingColumn {
        path: PathBuf,
        column: String,
        suggestion: Option<String>,
        header: Vec<String>,
    },

    /// A required CSV column appears more than once, so which one is meant is ambiguous.
    #[error("{}:1: column `{column}` appears more than once", .path.display())]
    DuplicateColumn { path: PathBuf, column: String },

    /// A row does not have as many fields as the header. `column` is the first column a
    /// short row lacks; `None` for a row with more fields than the header.
    #[error(
        "{}:{line}: {}",
        .path.display(),
        row_length(.column.as_deref(), *.found, *.expected)
    )]
    RowLength {
        path: PathBuf,
        line: u64,
        column: Option<String>,
        expected: usize,
        found: usize,
    },

    /// The header is one field holding another separator: a spreadsheet's semicolon or tab
    /// export, which a comma-separated reader would only report as missing columns.
    #[error(
        "{}:1: the columns are separated by `{}`, not by commas; write the file comma-separated, with a decimal point (`{}`)",
        .path.display(),
        .separator.escape_default(),
        .example
    )]
    WrongSeparator {
        path: PathBuf,
        separator: char,
        /// The header the file should have.
        example: String,
    },

    /// The CSV could not be parsed (for example invalid UTF-8).
    #[error("{}:{line}: {message}", .path.display())]
    Csv {
        path: PathBuf,
        line: u64,
        message: String,
    },

    /// A field that must be a number is not.
    #[error("{}:{line}: column `{column}`: {}", .path.display(), not_a_number(.value))]
    NotNumeric {
        path: PathBuf,
        line: u64,
        column: String,
        value: String,
    },

    /// A NaN or infinite value: the smoother would propagate it into every estimate.
    #[error(
        "{}:{line}: column `{column}`: `{}` is not a finite number (NaN and infinity are not allowed)",
        .path.display(),
        excerpt(.value)
    )]
    NotFinite {
        path: PathBuf,
        line: u64,
        column: String,
        value: String,
    },

    /// Time went backwards or repeated.
    #[error(
        "{}:{line}: column `time_s`: {} s does not come after the previous sample's {} s (time must be strictly increasing, without duplicates)",
        .path.display(),
        shown(*.time),
        shown(*.previous)
    )]
    TimeNotIncreasing {
        path: PathBuf,
        line: u64,
        previous: f64,
        time: f64,
    },

    /// A gap longer than the estimator bridges (`--max-gap`).
    #[error(
        "{}:{line}: column `time_s`: gap from {} s to {} s: {} s without samples beyond the median step of {} s, more than the {} s that are bridged (--max-gap, or `max_gap` in a camp's [defaults])",
        .path.display(),
        shown(*.from),
        shown(*.to),
        rounded(*.missing, 3),
        rounded(*.step, 3),
        rounded(*.max, 3)
    )]
    Gap {
        path: PathBuf,
        line: u64,
        from: f64,
        to: f64,
        step: f64,
        /// Time without samples beyond one step, s.
        missing: f64,
        /// The longest gap bridged, s.
        max: f64,
    },

    /// Too short to estimate anything. `line` is where the file ends.
    #[error(
        "{}:{line}: the recording ends after {found} samples; at least {minimum} are needed",
        .path.display()
    )]
    TooFewSamples {
        path: PathBuf,
        line: u64,
        found: usize,
        minimum: usize,
    },

    /// The magnetometer's axes do not turn with the gyro's, another assignment of its columns
    /// does.
    #[error(
        "{}: columns `mag_x,mag_y,mag_z`: the readings do not turn with the gyro's axes (an RMS \
         misfit of {recorded_ut:.1} µT over {windows} stretches of turning) but read as {best} \
         they do ({best_ut:.1} µT): the magnetometer is mounted in its own frame; reorder and \
         negate its columns to the gyro's axes (or all three negated, if its frame is \
         left-handed: the turning cannot tell a field from its opposite)",
        .path.display()
    )]
    MagAxes {
        path: PathBuf,
        recorded_ut: f64,
        best: String,
        best_ut: f64,
        windows: usize,
    },

    /// A jump's sensor does not turn and read gravity as the ski does on the hill.
    #[error("{}: columns `gyro_*`, `acc_*`, `mag_*`: {seen}: {verdict}", .path.display())]
    Mounting {
        path: PathBuf,
        /// The pitch-up and the in-run's gravity as read, against the hill's.
        seen: String,
        verdict: String,
    },

    /// The gyro reads faster than any gyro can: a unit mistake.
    #[error(
        "{}: columns `gyro_x,gyro_y,gyro_z`: {share:.1} % of the samples turn faster than \
         {limit:.0} rad/s (up to {largest:.0} rad/s), beyond any MEMS gyro's range{}",
        .path.display(),
        .hint.as_ref().map(|h| format!("; {h}")).unwrap_or_default()
    )]
    GyroOutOfRange {
        path: PathBuf,
        share: f64,
        limit: f64,
        largest: f64,
        hint: Option<String>,
    },

    /// The accelerometer's typical norm is far from gravity: a unit mistake.
    #[error(
        "{}: columns `acc_x,acc_y,acc_z`: median norm {median:.3} m/s² is {ratio:.2}× gravity; \
         {hint}",
        .path.display()
    )]
    AccelerationMismatch {
        path: PathBuf,
        median: f64,
        ratio: f64,
        hint: String,
    },

    /// The magnetometer's typical norm is far from the Earth's field: usually a unit mistake.
    #[error(
        "{}: columns `mag_x,mag_y,mag_z`: median norm {median_ut:.1} µT is {ratio:.2}× the reference field's {reference_ut:.1} µT{}",
        .path.display(),
        .hint.as_ref().map(|h| format!("; {h}")).unwrap_or_default()
    )]
    MagnitudeMismatch {
        path: PathBuf,
        median_ut: f64,
        reference_ut: f64,
        ratio: f64,
        hint: Option<String>,
    },

    /// A TOML file does not parse or does not have the expected fields.
    #[error("{}:{line}:{column}: {message}", .path.display())]
    Toml {
        path: PathBuf,
        line: usize,
        column: usize,
        message: String,
    },

    /// A JSON file does not parse or does not have the expected fields.
    #[error("{}:{line}:{column}: {message}", .path.display())]
    Json {
        path: PathBuf,
        line: usize,
        column: usize,
        message: String,
    },

    /// A text file (TOML, JSON) holds bytes that are not UTF-8, at the character `column` of
    /// `line`.
    #[error(
        "{}:{line}:{column}: not valid UTF-8 text; save the file as UTF-8",
        .path.display()
    )]
    NotUtf8 {
        path: PathBuf,
        line: usize,
        column: usize,
    },

    /// A field parses but its value is not acceptable.
    #[error("{}:{line}: field `{field}`: {message}", .path.display())]
    InvalidField {
        path: PathBuf,
        line: usize,
        field: String,
        message: String,
    },

    /// A phase boundary or static window lies outside the recording's time span.
    #[error(
        "{}:{line}: field `{field}`: {} s is outside the recording {} ({} s to {} s)",
        .path.display(),
        shown(*.time),
        .recording.display(),
        shown(*.start),
        shown(*.end)
    )]
    PhaseOutsideRecording {
        path: PathBuf,
        line: usize,
        field: String,
        time: f64,
        recording: PathBuf,
        start: f64,
        end: f64,
    },

    /// Phase boundaries not in the order in-run, transition, table, take-off.
    #[error(
        "{}:{line}: field `{field}`: {} s is not after `{previous_field}` = {} s (the order is inrun_start < transition_start < table_start < takeoff)",
        .path.display(),
        shown(*.time),
        shown(*.previous)
    )]
    PhasesOutOfOrder {
        path: PathBuf,
        line: usize,
        field: String,
        time: f64,
        previous_field: String,
        previous: f64,
    },

    /// Two recordings of a camp share an id, so their output folders would collide.
    #[error(
        "{}:{line}: field `id`: `{}` is already used on line {first_line}",
        .path.display(),
        excerpt(.id)
    )]
    DuplicateId {
        path: PathBuf,
        line: usize,
        id: String,
        first_line: usize,
    },

    /// Neither a catalogue hill nor an existing file.
    #[error(
        "unknown hill `{}`: not in the catalogue and no such file; the catalogue has: {}",
        excerpt(.name),
        .known.join(", ")
    )]
    UnknownHill { name: String, known: Vec<String> },

    /// A catalogue hill lacks a value that could not be sourced; the user must supply it.
    #[error(
        "hill `{name}`: the catalogue has no published value for {}; write a hill TOML with them (`telemark hills` prints a template) and pass its path",
        .missing.join(", ")
    )]
    IncompleteHill { name: String, missing: Vec<String> },

    /// The World Magnetic Model is not valid on this date.
    #[error(
        "date {date} is outside the World Magnetic Model's validity ({min} to {max}); give the reference field with --mag-ref-ut N,E,D (µT, north, east, down)"
    )]
    DateOutsideModel {
        date: String,
        min: String,
        max: String,
    },

    /// The World Magnetic Model refused the position.
    #[error("hill `{hill}`: the World Magnetic Model cannot be evaluated there: {message}")]
    ModelPosition { hill: String, message: String },

    /// A malformed command-line value (date, unit, field override).
    #[error("`{}`: {message}", excerpt(.value))]
    InvalidValue { value: String, message: String },

    /// An output could not be written; the previous file, if any, is untouched.
    #[error("{}: cannot write: {source}", .path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// How a message shows a number read from a file: as Rust prints it for ordinary magnitudes
/// (the shortest text that reads back the same, usually as written), in exponent form for huge
/// or tiny ones, so that `1e300` does not print as 301 digits.
pub(crate) fn shown(x: f64) -> String {
    if x != 0.0 && x.is_finite() && !(1e-6..1e15).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        x.to_string()
    }
}

/// A number the tool computed (a median step, a converted rate), rounded to `digits`
/// significant digits: `0.009999999999990905` → `0.01`.
pub(crate) fn rounded(x: f64, digits: usize) -> String {
    if x == 0.0 || !x.is_finite() {
        return shown(x);
    }
    let text = format!("{:.*e}", digits.saturating_sub(1), x);
    text.parse::<f64>().map_or(text, shown)
}

/// A user's text quoted in a message: at most [`EXCERPT_CHARS`] characters, control
/// characters escaped, so that a message stays one short line whatever the file holds.
pub(crate) fn excerpt(text: &str) -> String {
    shortened(text, EXCERPT_CHARS)
}

/// `text` in at most `max` characters (and an ellipsis), control characters escaped.
pub(crate) fn shortened(text: &str, max: usize) -> String {
    let mut out = String::new();
    for (i, c) in text.chars().enumerate() {
        if i == max {
            out.push('…');
            break;
        }
        if c.is_control() || c == '\u{feff}' {
            out.extend(c.escape_default());
        } else {
            out.push(c);
        }
    }
    out
}

/// Longest quoted text in a message.
pub(crate) const EXCERPT_CHARS: usize = 40;

/// At most this many header names are listed in a message.
const LISTED_COLUMNS: usize = 16;

fn header_list(header: &[String]) -> String {
    let mut names: Vec<String> = header
        .iter()
        .take(LISTED_COLUMNS)
        .map(|h| excerpt(h))
        .collect();
    if header.len() > LISTED_COLUMNS {
        names.push(format!("… ({} columns)", header.len()));
    }
    format!("`{}`", names.join(","))
}

fn not_a_number(value: &str) -> String {
    if value.is_empty() {
        "the field is empty; a number is needed".to_owned()
    } else {
        format!("`{}` is not a number", excerpt(value))
    }
}

fn row_length(column: Option<&str>, found: usize, expected: usize) -> String {
    match column {
        Some(c) => format!(
            "column `{}`: missing; the row has {found} fields, the header {expected}",
            excerpt(c)
        ),
        None => format!(
            "field {}: the row has {found} fields, the header only {expected} (a separator too many, or a column without a name)",
            expected + 1
        ),
    }
}

impl FormatError {
    pub(crate) fn read(path: &Path, source: std::io::Error) -> Self {
        if source.kind() == std::io::ErrorKind::NotFound {
            FormatError::MissingFile {
                path: path.to_path_buf(),
            }
        } else {
            FormatError::Read {
                path: path.to_path_buf(),
                source,
            }
        }
    }
}

/// Something the user should know, that does not stop the run.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Warning {
    /// No static window: the gyro biases start from 0 instead of the static mean.
    NoStaticWindow { path: PathBuf },
}

impl fmt::Display for Warning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Warning::NoStaticWindow { path } => write!(
                f,
                "{}: field `static`: no static window; the gyro biases start from 0",
                path.display()
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_shown_short() {
        assert_eq!(rounded(0.009999999999990905, 3), "0.01");
        assert_eq!(rounded(34.906585039886586, 4), "34.91");
        assert_eq!(rounded(123456.0, 3), "123000");
        assert_eq!(rounded(0.0, 3), "0");
        assert_eq!(shown(1e300), "1e300");
        assert_eq!(shown(-2.5e-9), "-2.5e-9");
        assert_eq!(shown(0.07), "0.07");
        assert_eq!(shown(f64::NAN), "NaN");
    }

    /// The message of issue 15: the step of a gap printed as 0.009999999999990905 s.
    #[test]
    fn the_gap_message_rounds_the_step() {
        let e = FormatError::Gap {
            path: "r.csv".into(),
            line: 21,
            from: 0.18,
            to: 0.85,
            step: 0.009999999999990905,
            missing: 0.660000000000001,
            max: 0.5,
        };
        assert_eq!(
            e.to_string(),
            "r.csv:21: column `time_s`: gap from 0.18 s to 0.85 s: 0.66 s without samples beyond the median step of 0.01 s, more than the 0.5 s that are bridged (--max-gap, or `max_gap` in a camp's [defaults])"
        );
        // Found by fuzzing: a time of 1e308 s printed a count of 20 digits.
        let e = FormatError::Gap {
            path: "r.csv".into(),
            line: 81,
            from: 0.78,
            to: 1e308,
            step: 0.01,
            missing: 1e308,
            max: 0.5,
        };
        assert!(
            e.to_string()
                .contains("gap from 0.78 s to 1e308 s: 1e308 s without samples"),
            "{e}"
        );
    }
}
