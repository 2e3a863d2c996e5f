//! `report.svg`: the per-recording figure of issues #5 and #10.
//!
//! The panels follow the paper's Figure 2 — (a) the Euler angles with their ±1σ band, the
//! pseudo attitude measurements, the phase boundaries and the static windows; (b) estimated vs
//! measured magnetometer; (c) the gyroscope corrected by the estimated bias; (d) the standard
//! deviation of the parameters, relative for the sensor parameters as in the paper but in
//! degrees for the initial attitude (its roll and yaw are near 0, so σ/|θ̂| would be huge for any
//! σ). Then the noise (issue #10): (e) its σ, estimated with their Cramér-Rao σ or said to be
//! fixed, and (f) the consistency check per noise class; the noise classes themselves are a
//! strip along the bottom of every time panel. Last, when the truth is known (simulated data),
//! the paper's Figure 1: the estimated vs true angles and the error with the ±1σ band. Panels
//! are lettered in the order drawn.
//!
//! Long recordings are reduced per pixel column before drawing (the first, lowest, highest
//! and last sample of every column), so the figure looks the same as drawing every sample but
//! a 10-minute recording at 100 Hz stays around a megabyte. NaN values are gaps, never
//! zeros. The SVG is rendered to memory and written atomically.
//!
//! The parts: `layout` (the rows), `style` (sizes, captions, colours), `time_chart` (a chart
//! over the time axis with its context, and the lines, bands and markers on it), `strip` (time
//! intervals along it), `reduce` (the per-pixel-column reduction behind them), `legend`,
//! `sigma` (the bar charts of (d)), `noise` (the table of the noise σ), `consistency` (its
//! panel), `numbers` (how values are printed) and `panels` (which draws what where).

use std::io;
use std::path::Path;

use anyhow::{Context, Result, anyhow, bail};
use plotters::prelude::*;

mod consistency;
mod disturbances;
mod layout;
mod legend;
mod noise;
mod numbers;
mod panels;
mod reduce;
mod sigma;
mod strip;
mod style;
mod time_chart;

#[cfg(test)]
mod fixtures;
#[cfg(test)]
mod tests;

pub use consistency::{Consistency, ConsistencyEntry};
use layout::Layout;
pub use noise::{NoiseReport, NoiseSigma};
pub use strip::{Interval, Strip};
use style::WIDTH;

/// Everything the report shows. All per-sample slices have one entry per element of `time`.
pub struct ReportData<'a> {
    /// Shown on top of the figure (e.g. the recording id).
    pub title: String,
    /// Sample times, s.
    pub time: &'a [f64],
    /// Estimated roll, pitch, yaw, degrees.
    pub attitude_deg: &'a [[f64; 3]],
    /// 1σ of the estimated angles, degrees.
    pub attitude_std_deg: &'a [[f64; 3]],
    /// Pseudo attitude measurement per sample, degrees, NaN where absent.
    pub pseudo_deg: &'a [[f64; 3]],
    /// Phase boundaries: ("in-run", t), ("transition", t), ("table", t), ("take-off", t).
    pub phase_marks: &'a [(&'a str, f64)],
    /// Static windows `[t0, t1]`, s.
    pub static_windows: &'a [[f64; 2]],
    /// Stretches `[t0, t1]`, s, whose magnetometer readings the estimate left out as a local
    /// disturbance; shaded in panel (b).
    pub magnetic_disturbances: &'a [[f64; 2]],
    /// Measured magnetometer, µT.
    pub mag_measured: &'a [[f64; 3]],
    /// Magnetometer predicted by the estimate, µT.
    pub mag_estimated: &'a [[f64; 3]],
    /// Gyroscope minus the estimated bias, rad/s.
    pub gyro_corrected: &'a [[f64; 3]],
    /// Initial-attitude parameter name and σ in degrees (`None`: no Cramér-Rao bound). Shown
    /// absolute: roll and yaw start near 0, where a relative σ means nothing.
    pub initial_attitude_std_deg: &'a [(String, Option<f64>)],
    /// Sensor parameter name and relative σ (a fraction; `None`: no Cramér-Rao bound).
    pub parameters: &'a [(String, Option<f64>)],
    /// Simulated true attitude, degrees, if known.
    pub truth_deg: Option<&'a [[f64; 3]]>,
    /// Time intervals marked along the bottom of every time panel (the noise classes).
    pub strips: &'a [Strip],
    /// The noise σ and the consistency check, in a row of their own; `None`: no such row.
    pub noise: Option<&'a NoiseReport>,
}

/// Renders `data` and writes it to `path` atomically (temporary file in the same folder,
/// then renamed), so a failure leaves the previous file or none, never a truncated one.
/// Inputs are validated first: a per-sample field whose length differs from `time` is an
/// error naming the field.
pub fn write_report(path: &Path, data: &ReportData) -> Result<()> {
    let svg = render_report(data)?;
    persist(path, &svg, None).with_context(|| format!("writing the report {}", path.display()))
}

/// Renders `data` to an SVG document (what [`write_report`] writes).
pub fn render_report(data: &ReportData) -> Result<String> {
    validate(data)?;
    let mut svg = String::new();
    {
        let layout = Layout::new(data.noise.is_some(), data.truth_deg.is_some());
        let root = SVGBackend::with_string(&mut svg, (WIDTH, layout.height())).into_drawing_area();
        panels::draw(&root, data, &layout).map_err(|e| anyhow!("drawing the report: {e}"))?;
        root.present()
            .map_err(|e| anyhow!("drawing the report: {e}"))?;
    }
    Ok(svg)
}

/// Writes `svg` atomically; `interrupt_after` (tests) fails the write after that many bytes.
fn persist(path: &Path, svg: &str, interrupt_after: Option<usize>) -> Result<()> {
    crate::formats::output::write_atomic(path, |w| match interrupt_after {
        None => w.write_all(svg.as_bytes()),
        Some(n) => {
            w.write_all(&svg.as_bytes()[..n.min(svg.len())])?;
            Err(io::Error::other("interrupted"))
        }
    })?;
    Ok(())
}

fn validate(data: &ReportData) -> Result<()> {
    let n = data.time.len();
    if n == 0 {
        bail!("report: `time` is empty; there is nothing to draw");
    }
    let mut fields: Vec<(&str, usize)> = vec![
        ("attitude_deg", data.attitude_deg.len()),
        ("attitude_std_deg", data.attitude_std_deg.len()),
        ("pseudo_deg", data.pseudo_deg.len()),
        ("mag_measured", data.mag_measured.len()),
        ("mag_estimated", data.mag_estimated.len()),
        ("gyro_corrected", data.gyro_corrected.len()),
    ];
    if let Some(t) = data.truth_deg {
        fields.push(("truth_deg", t.len()));
    }
    for (name, len) in fields {
        if len != n {
            bail!("report: `{name}` has {len} samples but `time` has {n}; they must match");
        }
    }
    if !data.time.iter().any(|t| t.is_finite()) {
        bail!("report: `time` has no finite value");
    }
    for strip in data.strips {
        let known = strip.categories.len();
        if let Some(i) = strip.intervals.iter().find(|i| i.category >= known) {
            bail!(
                "report: the strip `{}` has an interval of category {} but {known} categories",
                strip.name,
                i.category
            );
        }
    }
    Ok(())
}
