//! `telemark._telemark`: the native layer of the Python package. Every function calls the
//! `telemark` library that the command-line tool is a thin layer over, with the same option
//! checks ([`EstimateArgs::plan`]), so results and messages are the CLI's by construction; the
//! pure-Python package (`python/telemark/`) turns what comes back into pandas tables and result
//! objects.
//!
//! A recording handed over as columns (a DataFrame or a dict of arrays) is written as CSV text
//! in memory, each number in Rust's shortest round-trip form, and read by the CLI's own parser:
//! the same checks and messages, and bit-identical values. Its messages name the row index
//! where a file's would name the line.

use std::path::{Path, PathBuf};

use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1, PyUntypedArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use telemark::commands::{
    self, BatchOptions, EstimateArgs, Outcome, Plan, estimate_orientation_of, estimate_sources,
    sources_with,
};
use telemark::formats::noise::{NoiseOptions, Spelling};
use telemark::formats::output::{ATTITUDE_COLUMNS, AttitudeRow, Params, Status};
use telemark::formats::recording::{Units, load_recording, parse_recording};

create_exception!(
    telemark,
    TelemarkError,
    PyValueError,
    "A recording, hill, phases file, manifest or option telemark cannot use; the message is the \
     command-line tool's (file, line or row, and column)."
);

/// A recording as the caller gave it: a file, or columns under a label that messages name.
enum Recording {
    File(PathBuf),
    Table { label: PathBuf, csv: Vec<u8> },
}

impl Recording {
    fn new(
        recording: PathBuf,
        table: Option<(Vec<String>, Vec<Bound<'_, PyAny>>)>,
    ) -> PyResult<Self> {
        Ok(match table {
            None => Recording::File(recording),
            Some((names, columns)) => Recording::Table {
                csv: csv_of(&names, &columns)?,
                label: recording,
            },
        })
    }

    /// The error as the CLI prints it, for columns with the row index (0-based, as the
    /// table's positions) instead of the line: `label:5:` (line 5, the header being line 1)
    /// becomes `label row 3:`, and the header's `label:1:` becomes `label:`.
    fn error(&self, e: &anyhow::Error) -> PyErr {
        let text = format!("{e:#}");
        let Recording::Table { label, .. } = self else {
            return TelemarkError::new_err(text);
        };
        let prefix = format!("{}:", label.display());
        let mut out = String::with_capacity(text.len());
        let mut rest = text.as_str();
        while let Some(at) = rest.find(&prefix) {
            let after = &rest[at + prefix.len()..];
            let digits = after.len() - after.trim_start_matches(|c: char| c.is_ascii_digit()).len();
            out.push_str(&rest[..at]);
            match after[..digits].parse::<u64>() {
                Ok(line) if after[digits..].starts_with(':') => {
                    out.push_str(&label.display().to_string());
                    if line > 1 {
                        out.push_str(&format!(" row {}", line - 2));
                    }
                    out.push(':');
                    rest = &after[digits + 1..];
                }
                _ => {
                    out.push_str(&prefix);
                    rest = after;
                }
            }
        }
        out.push_str(rest);
        TelemarkError::new_err(out)
    }
}

/// A CSV field: as it is, or quoted when it holds a separator, a quote or a line break.
fn field(text: &str) -> String {
    if text.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_owned()
    }
}

/// A column of a table: numbers (a numpy array, read without a copy) or text.
enum Column<'py> {
    Numbers(PyReadonlyArray1<'py, f64>),
    Text(Vec<String>),
}

impl Column<'_> {
    fn len(&self) -> usize {
        match self {
            Column::Numbers(a) => a.len(),
            Column::Text(t) => t.len(),
        }
    }

    /// Appends the field of `row` (nothing past the column's end: an empty field, which the
    /// parser reports like a file's).
    fn write_field(&self, row: usize, csv: &mut String) {
        use std::fmt::Write as _;
        match self {
            Column::Numbers(a) => {
                if let Some(x) = a.as_array().get(row) {
                    let _ = write!(csv, "{x}");
                }
            }
            Column::Text(t) => {
                if let Some(s) = t.get(row) {
                    csv.push_str(&field(s));
                }
            }
        }
    }
}

/// Columns of floats or of text as CSV bytes, the floats in Rust's shortest round-trip form.
fn csv_of(names: &[String], columns: &[Bound<'_, PyAny>]) -> PyResult<Vec<u8>> {
    let columns: Vec<Column> = columns
        .iter()
        .map(|c| match c.extract::<PyReadonlyArray1<f64>>() {
            Ok(a) => Ok(Column::Numbers(a)),
            Err(_) => c.extract::<Vec<String>>().map(Column::Text),
        })
        .collect::<PyResult<_>>()?;
    let rows = columns.iter().map(Column::len).max().unwrap_or(0);
    let mut csv = names.iter().map(|n| field(n)).collect::<Vec<_>>().join(",");
    csv.push('\n');
    for row in 0..rows {
        for (i, column) in columns.iter().enumerate() {
            if i > 0 {
                csv.push(',');
            }
            column.write_field(row, &mut csv);
        }
        csv.push('\n');
    }
    Ok(csv.into_bytes())
}

/// The rows of `attitude.csv` as an `n × 11` array, in the order of [`ATTITUDE_COLUMNS`].
fn attitude_array<'py>(py: Python<'py>, rows: &[AttitudeRow]) -> PyResult<Bound<'py, PyAny>> {
    let flat: Vec<f64> = rows.iter().flat_map(AttitudeRow::values).collect();
    Ok(PyArray1::from_vec(py, flat)
        .reshape([rows.len(), ATTITUDE_COLUMNS.len()])?
        .into_any())
}

/// One estimate as the Python package receives it.
struct Jump {
    number: usize,
    count: usize,
    takeoff_s: Option<f64>,
    result: Result<(Status, Params, Vec<AttitudeRow>), String>,
    out_dir: PathBuf,
}

impl Jump {
    fn into_py<'py>(self, py: Python<'py>, keep: bool) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("number", self.number)?;
        d.set_item("count", self.count)?;
        d.set_item("takeoff_s", self.takeoff_s)?;
        d.set_item("out", keep.then(|| self.out_dir.clone()))?;
        match self.result {
            Ok((status, params, rows)) => {
                d.set_item("status", status.as_str())?;
                let json = serde_json::to_string(&params)
                    .map_err(|e| TelemarkError::new_err(e.to_string()))?;
                d.set_item("params", json)?;
                d.set_item("attitude", attitude_array(py, &rows)?)?;
                d.set_item("error", None::<String>)?;
            }
            Err(message) => {
                d.set_item("status", Status::Failed.as_str())?;
                d.set_item("error", message)?;
            }
        }
        Ok(d)
    }
}

/// Runs the estimate `args` describe on `recording` into `out_dir`.
fn run_estimate(
    recording: &Recording,
    phases: Option<&Path>,
    plan: &Plan,
    out_dir: &Path,
) -> anyhow::Result<Vec<Jump>> {
    let single = |status, params, rows| Jump {
        number: 1,
        count: 1,
        takeoff_s: None,
        result: Ok((status, params, rows)),
        out_dir: out_dir.to_path_buf(),
    };
    match plan {
        Plan::Orientation(opts) => {
            let o = match recording {
                Recording::File(path) => commands::estimate_orientation(path, opts, out_dir)?,
                Recording::Table { label, csv } => {
                    estimate_orientation_of(label, csv, opts, out_dir)?
                }
            };
            Ok(vec![single(o.status, o.params, o.attitude)])
        }
        Plan::Jump(opts) => {
            let outcome = match recording {
                Recording::File(path) => commands::estimate_recording(path, phases, opts, out_dir)?,
                Recording::Table { label, csv } => {
                    let sources = sources_with(label, csv.clone(), phases, opts)?;
                    estimate_sources(label, phases, sources, opts, out_dir)?
                }
            };
            Ok(match outcome {
                Outcome::Single(e) => {
                    let mut jump = single(e.status, e.params, e.attitude);
                    jump.takeoff_s = Some(e.takeoff);
                    vec![jump]
                }
                Outcome::Session(jumps) => jumps
                    .into_iter()
                    .map(|j| Jump {
                        result: match j.result {
                            Ok(e) => Ok((e.status, e.params, e.attitude)),
                            Err(ref e) => Err(format!("{}: {e:#}", j.label())),
                        },
                        number: j.number,
                        count: j.count,
                        takeoff_s: Some(j.takeoff),
                        out_dir: j.out_dir,
                    })
                    .collect(),
            })
        }
    }
}

/// Estimates a recording (a file, or `table` = (names, columns) under the label `recording`)
/// as `telemark estimate` does; the keyword options are the CLI's, `None` meaning its default.
/// Without `out` the files are written into a temporary folder that is removed afterwards.
/// Returns one dict per jump.
#[pyfunction]
#[pyo3(signature = (
    recording, table=None, *, hill=None, phases=None, date=None, model=None, out=None,
    cost=None, sensitivities=None, bounds=Vec::new(), gyro_unit=None, acc_unit=None, mag_unit=None, axes=None,
    max_iterations=None, noise=None, gyro_noise=None, mag_noise=None, pseudo_noise_deg=None,
    mag_ref_ut=None, max_gap=None, correlated_errors=false
))]
#[allow(clippy::too_many_arguments)]
fn estimate<'py>(
    py: Python<'py>,
    recording: PathBuf,
    table: Option<(Vec<String>, Vec<Bound<'py, PyAny>>)>,
    hill: Option<String>,
    phases: Option<PathBuf>,
    date: Option<String>,
    model: Option<String>,
    out: Option<PathBuf>,
    cost: Option<String>,
    sensitivities: Option<String>,
    bounds: Vec<String>,
    gyro_unit: Option<String>,
    acc_unit: Option<String>,
    mag_unit: Option<String>,
    axes: Option<String>,
    max_iterations: Option<usize>,
    noise: Option<String>,
    gyro_noise: Option<String>,
    mag_noise: Option<String>,
    pseudo_noise_deg: Option<String>,
    mag_ref_ut: Option<String>,
    max_gap: Option<f64>,
    correlated_errors: bool,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    let defaults = EstimateArgs::default();
    let args = EstimateArgs {
        hill,
        model,
        phases: phases.is_some(),
        date,
        mag_ref_ut,
        cost: cost.unwrap_or(defaults.cost),
        sensitivities: sensitivities.unwrap_or(defaults.sensitivities),
        bounds,
        gyro_unit: gyro_unit.unwrap_or(defaults.gyro_unit),
        acc_unit: acc_unit.unwrap_or(defaults.acc_unit),
        mag_unit: mag_unit.unwrap_or(defaults.mag_unit),
        axes: axes.unwrap_or(defaults.axes),
        max_iterations,
        noise: NoiseOptions {
            mode: noise,
            gyro: gyro_noise,
            mag: mag_noise,
            pseudo_deg: pseudo_noise_deg,
        },
        max_gap: max_gap.unwrap_or(defaults.max_gap),
        correlated_errors,
    };
    let recording = Recording::new(recording, table)?;
    let plan = args
        .plan(Spelling::Manifest)
        .map_err(|e| recording.error(&e))?;
    let temporary = match out {
        Some(_) => None,
        None => Some(tempfile::tempdir().map_err(|e| {
            TelemarkError::new_err(format!("cannot create a temporary output folder: {e}"))
        })?),
    };
    let keep = temporary.is_none();
    let out_dir = out.unwrap_or_else(|| {
        temporary
            .as_ref()
            .map(|t| t.path().to_path_buf())
            .unwrap_or_default()
    });
    let jumps = py
        .detach(|| run_estimate(&recording, phases.as_deref(), &plan, &out_dir))
        .map_err(|e| recording.error(&e))?;
    jumps.into_iter().map(|j| j.into_py(py, keep)).collect()
}

/// The jumps the phase detector finds in a recording, as `telemark phases` prints them: per
/// jump a dict with `samples` (start, end), `phases` (the phases file's fields, JSON), `toml`
/// (the phases file) and `notes`.
#[pyfunction]
#[pyo3(signature = (recording, table=None, *, hill, gyro_unit=None, acc_unit=None, mag_unit=None, axes=None))]
#[allow(clippy::too_many_arguments)]
fn detect_phases<'py>(
    py: Python<'py>,
    recording: PathBuf,
    table: Option<(Vec<String>, Vec<Bound<'py, PyAny>>)>,
    hill: String,
    gyro_unit: Option<String>,
    acc_unit: Option<String>,
    mag_unit: Option<String>,
    axes: Option<String>,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    let recording = Recording::new(recording, table)?;
    let defaults = EstimateArgs::default();
    let detected = py
        .detach(|| -> anyhow::Result<_> {
            let units = Units {
                gyro: gyro_unit.unwrap_or(defaults.gyro_unit).parse()?,
                acc: acc_unit.unwrap_or(defaults.acc_unit).parse()?,
                mag: mag_unit.unwrap_or(defaults.mag_unit).parse()?,
                axes: axes.unwrap_or(defaults.axes).parse()?,
            };
            let hill = telemark::formats::hill::resolve_hill(&hill)?;
            let rec = match &recording {
                Recording::File(path) => load_recording(path, units)?,
                Recording::Table { label, csv } => parse_recording(label, csv, units)?,
            };
            let jumps = commands::detect_jumps(&rec, &hill, &units.axes)?;
            jumps
                .into_iter()
                .map(|j| {
                    Ok((
                        (j.samples.start, j.samples.end),
                        serde_json::to_string(&j.phases)?,
                        toml::to_string(&j.phases)?,
                        j.notes,
                    ))
                })
                .collect::<anyhow::Result<Vec<_>>>()
        })
        .map_err(|e| recording.error(&e))?;
    detected
        .into_iter()
        .map(|(samples, json, toml, notes)| {
            let d = PyDict::new(py);
            d.set_item("samples", samples)?;
            d.set_item("phases", json)?;
            d.set_item("toml", toml)?;
            d.set_item("notes", notes)?;
            Ok(d)
        })
        .collect()
}

/// Writes a synthetic camp with known truth, as `telemark simulate`; returns the written
/// recordings as dicts (`id`, `recording`, `truth_parameters`, `truth_attitude`).
#[pyfunction]
#[pyo3(signature = (
    out, *, athletes=2, jumps=2, session_jumps=None, seed=1, date="2026-01-15", hill=None,
    transition_shape="minimum-jerk", model=None
))]
#[allow(clippy::too_many_arguments)]
fn simulate<'py>(
    py: Python<'py>,
    out: PathBuf,
    athletes: u32,
    jumps: u32,
    session_jumps: Option<u32>,
    seed: u64,
    date: &str,
    hill: Option<String>,
    transition_shape: &str,
    model: Option<String>,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    use telemark::synthetic::{CampSpec, synthetic_hill, write_camp};
    use telemark_estimator::sim::TransitionShape;
    let spec = (|| -> anyhow::Result<CampSpec> {
        let Some(transition) = TransitionShape::from_name(transition_shape) else {
            anyhow::bail!("unknown transition shape `{transition_shape}`");
        };
        if session_jumps == Some(0) {
            anyhow::bail!("session_jumps: a session holds at least 1 jump");
        }
        Ok(CampSpec {
            athletes,
            jumps,
            session_jumps,
            seed,
            date: telemark::formats::field::parse_date(date)?,
            hill: match &hill {
                Some(h) => telemark::formats::hill::resolve_hill(h)?,
                None => synthetic_hill(),
            },
            transition,
            gyro_noise: None,
            mag_noise: None,
            clocks: None,
            model: model
                .map(|m| commands::model_by_name(&m).map(|_| m))
                .transpose()?,
        })
    })()
    .map_err(|e| TelemarkError::new_err(format!("{e:#}")))?;
    let written = py
        .detach(|| write_camp(&out, &spec))
        .map_err(|e| TelemarkError::new_err(format!("{e:#}")))?;
    written
        .into_iter()
        .map(|w| {
            let d = PyDict::new(py);
            d.set_item("id", w.id)?;
            d.set_item("recording", w.recording)?;
            d.set_item("truth_parameters", w.truth_parameters)?;
            d.set_item("truth_attitude", w.truth_attitude)?;
            Ok(d)
        })
        .collect()
}

/// Estimates every recording of a camp manifest in parallel (the GIL released), as `telemark
/// batch`; returns the summary's path and the counts. A failed recording is in the summary, not
/// an exception; only a manifest that cannot be used at all raises.
#[pyfunction]
#[pyo3(signature = (
    manifest, out, *, jobs=None, shard=None, max_iterations=None, model=None, resume=false,
    report=false, correlated_errors=false
))]
#[allow(clippy::too_many_arguments)]
fn batch<'py>(
    py: Python<'py>,
    manifest: PathBuf,
    out: PathBuf,
    jobs: Option<usize>,
    shard: Option<String>,
    max_iterations: Option<usize>,
    model: Option<String>,
    resume: bool,
    report: bool,
    correlated_errors: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let run = py.detach(|| -> anyhow::Result<_> {
        let opts = BatchOptions {
            jobs,
            shard: shard.as_deref().map(str::parse).transpose()?,
            max_iterations,
            model,
            resume,
            report,
            correlated_errors,
        };
        let o = commands::batch(&manifest, &out, &opts)?;
        let counts = [Status::Ok, Status::NotConverged, Status::Failed].map(|s| o.count(s));
        let report = o.analysis.as_ref().and_then(|a| a.report.clone());
        Ok((o.summary_path, o.recordings, o.skipped, counts, report))
    });
    let (summary, recordings, skipped, [ok, not_converged, failed], report) =
        run.map_err(|e| TelemarkError::new_err(format!("{e:#}")))?;
    let d = PyDict::new(py);
    d.set_item("summary", summary)?;
    d.set_item("recordings", recordings)?;
    d.set_item("skipped", skipped)?;
    d.set_item("ok", ok)?;
    d.set_item("not_converged", not_converged)?;
    d.set_item("failed", failed)?;
    d.set_item("report", report)?;
    Ok(d)
}

/// The compiled models (`telemark models`), each a dict of its name, doc, states, inputs,
/// outputs, parameters (unit, initial guess, bounds) and constants.
#[pyfunction]
fn models(py: Python<'_>) -> PyResult<Vec<Bound<'_, PyDict>>> {
    let variables = |vs: &[telemark_models::Variable]| -> PyResult<Vec<Bound<'_, PyDict>>> {
        vs.iter()
            .map(|v| {
                let d = PyDict::new(py);
                d.set_item("name", v.name)?;
                d.set_item("unit", v.unit)?;
                d.set_item("doc", v.doc)?;
                Ok(d)
            })
            .collect()
    };
    telemark_models::MODELS
        .iter()
        .map(|m| {
            let d = PyDict::new(py);
            d.set_item("name", m.name())?;
            d.set_item("doc", m.doc())?;
            d.set_item("states", variables(m.states())?)?;
            d.set_item("inputs", variables(m.inputs())?)?;
            d.set_item("outputs", variables(m.outputs())?)?;
            let parameters = m
                .parameters()
                .iter()
                .map(|p| {
                    let d = PyDict::new(py);
                    d.set_item("name", p.name)?;
                    d.set_item("unit", p.unit)?;
                    d.set_item("initial", p.initial)?;
                    d.set_item("lower", p.lower)?;
                    d.set_item("upper", p.upper)?;
                    d.set_item("doc", p.doc)?;
                    Ok(d)
                })
                .collect::<PyResult<Vec<_>>>()?;
            d.set_item("parameters", parameters)?;
            let constants = m
                .constants()
                .iter()
                .map(|c| {
                    let d = PyDict::new(py);
                    d.set_item("name", c.name)?;
                    d.set_item("unit", c.unit)?;
                    d.set_item("default", c.default)?;
                    d.set_item("doc", c.doc)?;
                    Ok(d)
                })
                .collect::<PyResult<Vec<_>>>()?;
            d.set_item("constants", constants)?;
            Ok(d)
        })
        .collect()
}

#[pymodule]
fn _telemark(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("TelemarkError", m.py().get_type::<TelemarkError>())?;
    m.add("ATTITUDE_COLUMNS", ATTITUDE_COLUMNS.to_vec())?;
    m.add("VERSION", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(estimate, m)?)?;
    m.add_function(wrap_pyfunction!(detect_phases, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(batch, m)?)?;
    m.add_function(wrap_pyfunction!(models, m)?)?;
    Ok(())
}
