//! `report.svg`: the per-recording figure of issue #5.
//!
//! The panels follow the paper's Figure 2 — (a) the Euler angles with their ±1σ band, the
//! pseudo attitude measurements, the phase boundaries and the static windows; (b) estimated vs
//! measured magnetometer, the readings left out as a magnetic disturbance shaded; (c) the
//! gyroscope corrected by the estimated bias; (d) the standard deviation of the parameters,
//! relative for the sensor parameters as in the paper but in degrees for the initial attitude
//! (its roll and yaw are near 0, so σ/|θ̂| would be huge for any σ) — and, when the truth is
//! known (simulated data), its Figure 1: (e) estimated vs true angles and (f) the error with
//! the ±1σ band.
//!
//! Long recordings are reduced per pixel column before drawing (the first, lowest, highest
//! and last sample of every column), so the figure looks the same as drawing every sample but
//! a 10-minute recording at 100 Hz stays around a megabyte. NaN values are gaps, never
//! zeros. The SVG is rendered to memory and written atomically.

use std::io;
use std::ops::Range;
use std::path::Path;

use anyhow::{Context, Result, anyhow, bail};
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::full_palette::{
    BLUE_200, BLUE_800, BLUE_900, GREEN_200, GREEN_800, GREEN_900, GREY_300, GREY_500, GREY_800,
    ORANGE_800, RED_200, RED_800, RED_900,
};
use plotters::style::text_anchor::{HPos, Pos, VPos};

mod disturbances;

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
        let layout = Layout::new(data.truth_deg.is_some());
        let root = SVGBackend::with_string(&mut svg, (WIDTH, layout.height())).into_drawing_area();
        draw(&root, data, &layout).map_err(|e| anyhow!("drawing the report: {e}"))?;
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
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Layout and style

const WIDTH: u32 = 1600;
const TITLE_H: u32 = 60;
const ANGLE_ROW_H: u32 = 215;
const PANEL_H: u32 = 320;
const ERROR_ROW_H: u32 = 190;
/// Extra height of the first row of a panel, for its caption.
const CAPTION_H: u32 = 34;
/// Right margin of every chart, where its legend goes.
const LEGEND_W: i32 = 250;
const Y_LABEL_W: u32 = 95;
const FONT: &str = "sans-serif";
/// Font sizes as plotters takes them (the SVG backend writes size / 1.24 px).
const CAPTION_PT: f64 = 22.0;
const LABEL_PT: f64 = 17.0;
const DESC_PT: f64 = 19.0;

const ANGLES: [&str; 3] = ["roll", "pitch", "yaw"];
const AXES: [&str; 3] = ["x", "y", "z"];

const TITLE_A: &str =
    "(a) Euler angles: estimate ± 1σ, pseudo attitude measurements, phases, static windows";
const TITLE_B: &str = "(b) Magnetometer: estimated vs measured";
const TITLE_C: &str = "(c) Gyroscope corrected by the estimated bias";
const TITLE_D: &str = "(d) σ of the initial attitude";
const TITLE_D_SENSOR: &str = "Relative σ of the sensor parameters (Cramér-Rao bounds)";
/// Share of panel (d)'s width for the initial attitude's three bars.
const ATTITUDE_SIGMA_SHARE: f64 = 0.3;
const TITLE_E: &str = "(e) Estimated vs true Euler angles";
const TITLE_F: &str =
    "(f) Attitude error (estimate − truth, wrapped to ±180°) and the ±1σ band around zero";

const LEGEND_BAND: &str = "±1σ";
const LEGEND_PSEUDO: &str = "pseudo measurement";
const LEGEND_STATIC: &str = "static window";
const LEGEND_PHASE: &str = "phase boundary";
const LEGEND_REL_STD: &str = "relative σ";
const LEGEND_STD_DEG: &str = "σ [°]";
const LEGEND_NO_BOUND: &str = "no bound (singular)";

fn dark(k: usize) -> RGBColor {
    [RED_800, GREEN_800, BLUE_800][k]
}
fn darker(k: usize) -> RGBColor {
    [RED_900, GREEN_900, BLUE_900][k]
}
fn light(k: usize) -> RGBColor {
    [RED_200, GREEN_200, BLUE_200][k]
}

struct Layout {
    rows: Vec<u32>,
}

impl Layout {
    fn new(truth: bool) -> Self {
        let mut rows = vec![TITLE_H, ANGLE_ROW_H + CAPTION_H, ANGLE_ROW_H, ANGLE_ROW_H];
        rows.extend([PANEL_H; 3]);
        if truth {
            rows.push(PANEL_H);
            rows.extend([ERROR_ROW_H + CAPTION_H, ERROR_ROW_H, ERROR_ROW_H]);
        }
        Layout { rows }
    }
    fn height(&self) -> u32 {
        self.rows.iter().sum()
    }
}

type Area<'b> = DrawingArea<SVGBackend<'b>, Shift>;
type Chart<'c, 'b> = ChartContext<'c, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;
type DrawResult = std::result::Result<(), DrawingAreaErrorKind<io::Error>>;

/// What every time chart shares: the time range, the static windows and the phase marks.
struct TimeContext {
    x: Range<f64>,
    windows: Vec<(f64, f64)>,
    disturbed: Vec<(f64, f64)>,
    marks: Vec<(String, f64)>,
}

/// The spans that can be drawn, clipped to `x`.
fn spans_within(spans: &[[f64; 2]], x: &Range<f64>) -> Vec<(f64, f64)> {
    spans
        .iter()
        .filter(|w| w[0].is_finite() && w[1].is_finite() && w[1] > w[0])
        .map(|w| (w[0].max(x.start), w[1].min(x.end)))
        .filter(|(a, b)| b > a)
        .collect()
}

impl TimeContext {
    fn new(data: &ReportData) -> Self {
        let (lo, hi) = finite_min_max(data.time.iter().copied()).unwrap_or((0.0, 1.0));
        let x = if hi > lo { lo..hi } else { lo - 0.5..hi + 0.5 };
        let windows = spans_within(data.static_windows, &x);
        let disturbed = spans_within(data.magnetic_disturbances, &x);
        let mut marks: Vec<(String, f64)> = data
            .phase_marks
            .iter()
            .filter(|(_, t)| t.is_finite() && (x.contains(t) || *t == x.end))
            .map(|(name, t)| (name.to_string(), *t))
            .collect();
        marks.sort_by(|a, b| a.1.total_cmp(&b.1));
        TimeContext {
            x,
            windows,
            disturbed,
            marks,
        }
    }
}

fn draw(root: &Area, data: &ReportData, layout: &Layout) -> DrawResult {
    root.fill(&WHITE)?;
    let mut areas = Vec::new();
    let mut rest = root.clone();
    for &h in &layout.rows {
        let (top, bottom) = rest.split_vertically(h);
        areas.push(top);
        rest = bottom;
    }
    let ctx = TimeContext::new(data);
    draw_title(&areas[0], data, &ctx)?;

    // (a) one row per angle.
    for k in 0..3 {
        let est = |i: usize| data.attitude_deg[i][k];
        let std = |i: usize| data.attitude_std_deg[i][k];
        let pseudo = |i: usize| data.pseudo_deg[i][k];
        let n = data.time.len();
        let y = y_range(
            (0..n).flat_map(|i| [est(i), pseudo(i)]),
            (0..n).flat_map(|i| [est(i) - std(i), est(i) + std(i)]),
        );
        let mut chart = time_chart(
            &areas[1 + k],
            (k == 0).then_some(TITLE_A),
            &ctx,
            y,
            &format!("{} [°]", ANGLES[k]),
            k == 2,
        )?;
        let mut lg = Legend::new();
        draw_context(&mut chart, &ctx, &mut lg)?;
        draw_band(
            &mut chart,
            data.time,
            &est,
            &std,
            BLUE_800,
            Some(180.0),
            &mut lg,
        )?;
        draw_line(
            &mut chart,
            data.time,
            &est,
            ShapeStyle::from(BLUE_800).stroke_width(2),
            &format!("{} estimate", ANGLES[k]),
            Some(180.0),
            &mut lg,
        )?;
        draw_markers(&mut chart, data.time, &pseudo, ORANGE_800, &mut lg)?;
        draw_legend(&areas[1 + k], chart.plotting_area().get_pixel_range(), &lg)?;
    }

    // (b) magnetometer.
    let measured: Vec<Series> = (0..3)
        .map(|k| Series {
            value: Box::new(move |i| data.mag_measured[i][k]),
            style: ShapeStyle::from(light(k)).stroke_width(1),
            label: format!("{} measured", AXES[k]),
        })
        .collect();
    let estimated = (0..3).map(|k| Series {
        value: Box::new(move |i| data.mag_estimated[i][k]),
        style: ShapeStyle::from(darker(k)).stroke_width(2),
        label: format!("{} estimated", AXES[k]),
    });
    let mag: Vec<Series> = measured.into_iter().chain(estimated).collect();
    series_panel(
        &areas[4],
        TITLE_B,
        "magnetic field [µT]",
        &ctx,
        data.time,
        &mag,
        &ctx.disturbed,
    )?;

    // (c) corrected gyroscope, °/s.
    let gyro: Vec<Series> = (0..3)
        .map(|k| Series {
            value: Box::new(move |i| data.gyro_corrected[i][k].to_degrees()),
            style: ShapeStyle::from(dark(k).mix(0.85)).stroke_width(1),
            label: format!("ω_{} − bias", AXES[k]),
        })
        .collect();
    series_panel(
        &areas[5],
        TITLE_C,
        "angular rate [°/s]",
        &ctx,
        data.time,
        &gyro,
        &[],
    )?;

    // (d) σ: the initial attitude in degrees, the sensor parameters relative.
    let (left, right) = areas[6].split_horizontally((WIDTH as f64 * ATTITUDE_SIGMA_SHARE) as u32);
    draw_sigmas(&left, data.initial_attitude_std_deg, Sigmas::Degrees)?;
    draw_sigmas(&right, data.parameters, Sigmas::Relative)?;

    if let Some(truth) = data.truth_deg {
        let n = data.time.len();
        // (e) estimated vs true.
        {
            let y = y_range(
                (0..n).flat_map(|i| data.attitude_deg[i].into_iter().chain(truth[i])),
                std::iter::empty(),
            );
            let mut chart = time_chart(&areas[7], Some(TITLE_E), &ctx, y, "angle [°]", true)?;
            let mut lg = Legend::new();
            draw_context(&mut chart, &ctx, &mut lg)?;
            for k in 0..3 {
                draw_line(
                    &mut chart,
                    data.time,
                    &|i| truth[i][k],
                    ShapeStyle::from(light(k)).stroke_width(5),
                    &format!("{} truth", ANGLES[k]),
                    Some(180.0),
                    &mut lg,
                )?;
                draw_line(
                    &mut chart,
                    data.time,
                    &|i| data.attitude_deg[i][k],
                    ShapeStyle::from(darker(k)).stroke_width(1),
                    &format!("{} estimate", ANGLES[k]),
                    Some(180.0),
                    &mut lg,
                )?;
            }
            draw_legend(&areas[7], chart.plotting_area().get_pixel_range(), &lg)?;
        }
        // (f) error, one row per angle.
        for k in 0..3 {
            let err = |i: usize| wrap180(data.attitude_deg[i][k] - truth[i][k]);
            let std = |i: usize| data.attitude_std_deg[i][k];
            // The band is centred on zero: an honest σ keeps the error inside it.
            let y = y_range((0..n).map(err), (0..n).flat_map(|i| [-std(i), std(i)]));
            let mut chart = time_chart(
                &areas[8 + k],
                (k == 0).then_some(TITLE_F),
                &ctx,
                y,
                &format!("{} error [°]", ANGLES[k]),
                k == 2,
            )?;
            let mut lg = Legend::new();
            draw_context(&mut chart, &ctx, &mut lg)?;
            draw_band(
                &mut chart,
                data.time,
                &|_| 0.0,
                &std,
                dark(k),
                None,
                &mut lg,
            )?;
            draw_line(
                &mut chart,
                data.time,
                &err,
                ShapeStyle::from(dark(k)).stroke_width(1),
                &format!("{} error", ANGLES[k]),
                Some(180.0),
                &mut lg,
            )?;
            draw_legend(&areas[8 + k], chart.plotting_area().get_pixel_range(), &lg)?;
        }
    }
    Ok(())
}

fn draw_title(area: &Area, data: &ReportData, ctx: &TimeContext) -> DrawResult {
    let style = (FONT, 30.0)
        .into_font()
        .style(FontStyle::Bold)
        .color(&BLACK);
    area.draw(&Text::new(data.title.as_str(), (20, 14), style))?;
    let sub = format!(
        "{} samples, t = {:.2} … {:.2} s{}",
        data.time.len(),
        ctx.x.start,
        ctx.x.end,
        if data.truth_deg.is_some() {
            "; simulated truth known"
        } else {
            ""
        }
    );
    let style = (FONT, LABEL_PT)
        .into_font()
        .color(&GREY_800)
        .pos(Pos::new(HPos::Right, VPos::Top));
    area.draw(&Text::new(sub, (WIDTH as i32 - 20, 22), style))?;
    Ok(())
}

/// One line of a [`series_panel`].
struct Series<'a> {
    value: Box<dyn Fn(usize) -> f64 + 'a>,
    style: ShapeStyle,
    label: String,
}

/// A captioned time chart of several lines over the shared context and the `disturbed`
/// spans, with its legend.
fn series_panel(
    area: &Area,
    caption: &str,
    y_desc: &str,
    ctx: &TimeContext,
    time: &[f64],
    series: &[Series],
    disturbed: &[(f64, f64)],
) -> DrawResult {
    let y = y_range(
        series
            .iter()
            .flat_map(|s| (0..time.len()).map(|i| (s.value)(i))),
        std::iter::empty(),
    );
    let mut chart = time_chart(area, Some(caption), ctx, y, y_desc, true)?;
    let mut lg = Legend::new();
    draw_context(&mut chart, ctx, &mut lg)?;
    disturbances::draw(&mut chart, disturbed, &mut lg)?;
    for s in series {
        draw_line(
            &mut chart, time, &*s.value, s.style, &s.label, None, &mut lg,
        )?;
    }
    draw_legend(area, chart.plotting_area().get_pixel_range(), &lg)
}

fn time_chart<'c, 'b>(
    area: &'c Area<'b>,
    caption: Option<&str>,
    ctx: &TimeContext,
    y: Range<f64>,
    y_desc: &str,
    x_desc: bool,
) -> std::result::Result<Chart<'c, 'b>, DrawingAreaErrorKind<io::Error>> {
    let mut builder = ChartBuilder::on(area);
    builder
        .margin_left(10)
        .margin_top(6)
        .margin_right(LEGEND_W)
        .y_label_area_size(Y_LABEL_W)
        .x_label_area_size(if x_desc { 52 } else { 30 });
    if let Some(c) = caption {
        builder.caption(c, (FONT, CAPTION_PT).into_font().style(FontStyle::Bold));
    }
    let mut chart = builder.build_cartesian_2d(ctx.x.clone(), y)?;
    let mut mesh = chart.configure_mesh();
    mesh.x_labels(16)
        .y_labels(6)
        .label_style((FONT, LABEL_PT))
        .axis_desc_style((FONT, DESC_PT))
        .light_line_style(WHITE.mix(0.0))
        .bold_line_style(BLACK.mix(0.12))
        .y_desc(y_desc);
    if x_desc {
        mesh.x_desc("time [s]");
    }
    mesh.draw()?;
    Ok(chart)
}

/// Shades the static windows and draws the labelled phase boundaries.
fn draw_context<'b: 'c, 'c>(
    chart: &mut Chart<'c, 'b>,
    ctx: &TimeContext,
    legend: &mut Legend,
) -> DrawResult {
    let y = chart.y_range();
    if !ctx.windows.is_empty() {
        chart.draw_series(ctx.windows.iter().map(|&(a, b)| {
            Rectangle::new([(a, y.start), (b, y.end)], GREY_300.mix(0.6).filled())
        }))?;
        legend.push((LEGEND_STATIC.into(), Symbol::Fill(GREY_300.filled())));
    }
    if ctx.marks.is_empty() {
        return Ok(());
    }
    let line = ShapeStyle::from(GREY_800).stroke_width(1);
    chart.draw_series(
        ctx.marks
            .iter()
            .map(|(_, t)| DashedPathElement::new(vec![(*t, y.start), (*t, y.end)], 6, 4, line)),
    )?;
    legend.push((LEGEND_PHASE.into(), Symbol::Dashed(line)));
    // Labels at the top, staggered into rows where they would overlap.
    let em = LABEL_PT / 1.24;
    let mut row_end: Vec<i32> = Vec::new();
    for (name, t) in &ctx.marks {
        let (px, _) = chart.backend_coord(&(*t, y.end));
        let w = (name.chars().count() as f64 * em * 0.6).ceil() as i32 + 8;
        let row = match row_end.iter().position(|&end| end < px) {
            Some(r) => r,
            None => {
                row_end.push(i32::MIN);
                row_end.len() - 1
            }
        };
        row_end[row] = px + w;
        let dy = 3 + row as i32 * (em as i32 + 5);
        let style = (FONT, LABEL_PT)
            .into_font()
            .color(&GREY_800)
            .pos(Pos::new(HPos::Left, VPos::Top));
        let label = EmptyElement::at((*t, y.end))
            + Rectangle::new(
                [(2, dy - 1), (w, dy + em as i32 + 3)],
                WHITE.mix(0.8).filled(),
            )
            + Text::new(name.clone(), (4, dy), style);
        chart.plotting_area().draw(&label)?;
    }
    Ok(())
}

/// Pixel columns of the chart's plotting area.
fn columns(chart: &Chart) -> usize {
    chart.plotting_area().dim_in_pixel().0.max(1) as usize
}

fn clamp_to(y: &Range<f64>, v: f64) -> f64 {
    v.clamp(y.start, y.end)
}

fn draw_line<'b: 'c, 'c>(
    chart: &mut Chart<'c, 'b>,
    time: &[f64],
    y: &dyn Fn(usize) -> f64,
    style: ShapeStyle,
    label: &str,
    break_jumps: Option<f64>,
    legend: &mut Legend,
) -> DrawResult {
    let yr = chart.y_range();
    let segments = decimate(time, y, &chart.x_range(), columns(chart), break_jumps);
    chart.draw_series(segments.into_iter().map(|s| {
        let pts: Vec<(f64, f64)> = s.into_iter().map(|(x, v)| (x, clamp_to(&yr, v))).collect();
        PathElement::new(pts, style)
    }))?;
    legend.push((label.into(), Symbol::Line(style)));
    Ok(())
}

fn draw_band<'b: 'c, 'c>(
    chart: &mut Chart<'c, 'b>,
    time: &[f64],
    center: &dyn Fn(usize) -> f64,
    std: &dyn Fn(usize) -> f64,
    color: RGBColor,
    break_jumps: Option<f64>,
    legend: &mut Legend,
) -> DrawResult {
    let yr = chart.y_range();
    let polygons = band(
        time,
        center,
        std,
        &chart.x_range(),
        columns(chart),
        break_jumps,
    );
    let fill = color.mix(0.22).filled();
    chart.draw_series(polygons.into_iter().map(|p| {
        let pts: Vec<(f64, f64)> = p.into_iter().map(|(x, v)| (x, clamp_to(&yr, v))).collect();
        Polygon::new(pts, fill)
    }))?;
    legend.push((LEGEND_BAND.into(), Symbol::Fill(fill)));
    Ok(())
}

fn draw_markers<'b: 'c, 'c>(
    chart: &mut Chart<'c, 'b>,
    time: &[f64],
    y: &dyn Fn(usize) -> f64,
    color: RGBColor,
    legend: &mut Legend,
) -> DrawResult {
    let yr = chart.y_range();
    // One lowest and one highest marker per 3 pixel columns.
    let pts = markers(time, y, &chart.x_range(), columns(chart).div_ceil(3));
    let style = ShapeStyle::from(color).stroke_width(1);
    chart.draw_series(
        pts.into_iter()
            .filter(|(_, v)| yr.contains(v) || *v == yr.end)
            .map(|p| Circle::new(p, 2, style)),
    )?;
    legend.push((LEGEND_PSEUDO.into(), Symbol::Marker(style)));
    Ok(())
}

/// How a legend entry is drawn.
#[derive(Clone, Copy)]
enum Symbol {
    Line(ShapeStyle),
    Dashed(ShapeStyle),
    Fill(ShapeStyle),
    Marker(ShapeStyle),
}

type Legend = Vec<(String, Symbol)>;

/// Draws `entries` in the right margin of `area`, next to the chart whose plotting area
/// spans `plot` (backend pixels). Plotters' own legend is confined to the plotting area.
fn draw_legend(area: &Area, plot: (Range<i32>, Range<i32>), entries: &Legend) -> DrawResult {
    if entries.is_empty() {
        return Ok(());
    }
    // The data first, then the context (static windows, phase boundaries).
    let context =
        |l: &str| l == LEGEND_STATIC || l == LEGEND_PHASE || l == disturbances::LEGEND_DISTURBED;
    let entries: Vec<&(String, Symbol)> = entries
        .iter()
        .filter(|e| !context(&e.0))
        .chain(entries.iter().filter(|e| context(&e.0)))
        .collect();
    let (bx, by) = area.get_base_pixel();
    let x0 = plot.0.end - bx + 14;
    let y0 = plot.1.start - by;
    let row = 21;
    let w = LEGEND_W - 22;
    let h = row * entries.len() as i32 + 8;
    area.draw(&Rectangle::new(
        [(x0, y0), (x0 + w, y0 + h)],
        WHITE.filled(),
    ))?;
    area.draw(&Rectangle::new([(x0, y0), (x0 + w, y0 + h)], GREY_500))?;
    let text = (FONT, LABEL_PT)
        .into_font()
        .color(&BLACK)
        .pos(Pos::new(HPos::Left, VPos::Center));
    for (j, (label, symbol)) in entries.into_iter().enumerate() {
        let y = y0 + 4 + row * j as i32 + row / 2;
        let (a, b) = (x0 + 8, x0 + 34);
        match *symbol {
            Symbol::Line(s) => area.draw(&PathElement::new(
                vec![(a, y), (b, y)],
                s.stroke_width(s.stroke_width.clamp(2, 4)),
            ))?,
            Symbol::Dashed(s) => {
                area.draw(&DashedPathElement::new(vec![(a, y), (b, y)], 5, 3, s))?
            }
            Symbol::Fill(s) => area.draw(&Rectangle::new([(a, y - 6), (b, y + 6)], s))?,
            Symbol::Marker(s) => area.draw(&Circle::new(((a + b) / 2, y), 3, s))?,
        }
        area.draw(&Text::new(label.as_str(), (x0 + 42, y), text.clone()))?;
    }
    Ok(())
}

/// How a bar chart of panel (d) shows its σ.
#[derive(Clone, Copy, PartialEq)]
enum Sigmas {
    /// Absolute, degrees: the initial attitude.
    Degrees,
    /// Relative (given as fractions, drawn in percent): the sensor parameters.
    Relative,
}

impl Sigmas {
    fn caption(self) -> &'static str {
        match self {
            Sigmas::Degrees => TITLE_D,
            Sigmas::Relative => TITLE_D_SENSOR,
        }
    }
    fn axis(self) -> &'static str {
        match self {
            Sigmas::Degrees => "σ [°] (log)",
            Sigmas::Relative => "relative σ [%] (log)",
        }
    }
    fn legend(self) -> &'static str {
        match self {
            Sigmas::Degrees => LEGEND_STD_DEG,
            Sigmas::Relative => LEGEND_REL_STD,
        }
    }
    /// The drawn value of a given σ.
    fn scale(self) -> f64 {
        match self {
            Sigmas::Degrees => 1.0,
            Sigmas::Relative => 100.0,
        }
    }
    fn label(self, v: f64) -> String {
        match self {
            Sigmas::Degrees => fmt_significant(v, "°"),
            Sigmas::Relative => fmt_significant(v, "%"),
        }
    }
    /// Right margin: the sensor chart keeps the legend column of the time charts above it; the
    /// narrow attitude chart needs only room for its own short legend.
    fn margin_right(self) -> i32 {
        match self {
            Sigmas::Degrees => 150,
            Sigmas::Relative => LEGEND_W,
        }
    }
}

fn draw_sigmas(area: &Area, parameters: &[(String, Option<f64>)], kind: Sigmas) -> DrawResult {
    // The drawn values; `None` for no bound (also a non-finite or negative value).
    let values: Vec<Option<f64>> = parameters
        .iter()
        .map(|(_, r)| {
            r.filter(|v| v.is_finite() && *v >= 0.0)
                .map(|v| kind.scale() * v)
        })
        .collect();
    let (lo, hi) = log_range(values.iter().flatten().copied());
    let n = parameters.len().max(1) as u32;
    let mut chart = ChartBuilder::on(area)
        .margin_left(10)
        .margin_top(6)
        .margin_right(kind.margin_right())
        .y_label_area_size(Y_LABEL_W)
        .x_label_area_size(44)
        .caption(
            kind.caption(),
            (FONT, CAPTION_PT).into_font().style(FontStyle::Bold),
        )
        .build_cartesian_2d((0u32..n - 1).into_segmented(), (lo..hi).log_scale())?;
    let names = |v: &SegmentValue<u32>| match v {
        SegmentValue::CenterOf(i) => parameters
            .get(*i as usize)
            .map(|p| p.0.clone())
            .unwrap_or_default(),
        _ => String::new(),
    };
    // Shrink the names if they would not fit under their bar.
    let seg_px = chart.plotting_area().dim_in_pixel().0 as f64 / n as f64;
    let longest = parameters
        .iter()
        .map(|p| p.0.chars().count())
        .max()
        .unwrap_or(1)
        .max(1) as f64;
    let name_pt = (seg_px / (0.62 * longest) * 1.24).clamp(9.0, LABEL_PT);
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(n as usize + 1)
        .x_label_formatter(&names)
        .y_label_formatter(&|v| kind.label(*v))
        .x_label_style((FONT, name_pt))
        .y_label_style((FONT, LABEL_PT))
        .axis_desc_style((FONT, DESC_PT))
        .light_line_style(WHITE.mix(0.0))
        .bold_line_style(BLACK.mix(0.12))
        .y_desc(kind.axis())
        .draw()?;
    if parameters.is_empty() {
        let style = (FONT, DESC_PT)
            .into_font()
            .color(&GREY_800)
            .pos(Pos::new(HPos::Center, VPos::Center));
        chart.plotting_area().draw(&Text::new(
            "no parameters",
            (SegmentValue::CenterOf(0), (lo * hi).sqrt()),
            style,
        ))?;
        return Ok(());
    }
    let value_style = (FONT, LABEL_PT)
        .into_font()
        .color(&BLACK)
        .pos(Pos::new(HPos::Center, VPos::Bottom));
    let bar = BLUE_800.mix(0.8).filled();
    let bars = values.iter().enumerate().filter_map(|(i, v)| {
        v.map(|v| {
            let i = i as u32;
            let mut r = Rectangle::new(
                [
                    (SegmentValue::Exact(i), lo),
                    (SegmentValue::Exact(i + 1), v.clamp(lo, hi)),
                ],
                bar,
            );
            r.set_margin(0, 0, 14, 14);
            r
        })
    });
    chart.draw_series(bars)?;
    let mut lg: Legend = vec![(kind.legend().into(), Symbol::Fill(bar))];
    let labels: Vec<_> = values
        .iter()
        .enumerate()
        .filter_map(|(i, v)| v.map(|v| (i as u32, v)))
        .map(|(i, v)| {
            EmptyElement::at((SegmentValue::CenterOf(i), v.clamp(lo, hi)))
                + Text::new(kind.label(v), (0, -3), value_style.clone())
        })
        .collect();
    for l in &labels {
        chart.plotting_area().draw(l)?;
    }
    if values.iter().any(Option::is_none) {
        let unbounded = GREY_300.filled();
        let unbounded_bars =
            values
                .iter()
                .enumerate()
                .filter(|(_, v)| v.is_none())
                .map(|(i, _)| {
                    let i = i as u32;
                    let mut r = Rectangle::new(
                        [
                            (SegmentValue::Exact(i), lo),
                            (SegmentValue::Exact(i + 1), hi),
                        ],
                        unbounded,
                    );
                    r.set_margin(0, 0, 14, 14);
                    r
                });
        chart.draw_series(unbounded_bars)?;
        lg.push((LEGEND_NO_BOUND.into(), Symbol::Fill(unbounded)));
        let note_style = (FONT, LABEL_PT)
            .into_font()
            .color(&GREY_800)
            .pos(Pos::new(HPos::Center, VPos::Center));
        for (i, _) in values.iter().enumerate().filter(|(_, v)| v.is_none()) {
            chart.plotting_area().draw(&Text::new(
                "no bound",
                (SegmentValue::CenterOf(i as u32), (lo * hi).sqrt()),
                note_style.clone(),
            ))?;
        }
    }
    draw_legend(area, chart.plotting_area().get_pixel_range(), &lg)
}

// ---------------------------------------------------------------------------------------------
// Data reduction (pure, tested)

fn wrap180(d: f64) -> f64 {
    (d + 180.0).rem_euclid(360.0) - 180.0
}

fn finite_min_max(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .filter(|v| v.is_finite())
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

/// The y range of a chart: the finite `values`, widened to include the finite `band` but by
/// at most three times the values' span on each side (so a huge σ does not flatten the estimate), padded.
fn y_range(values: impl Iterator<Item = f64>, band: impl Iterator<Item = f64>) -> Range<f64> {
    let Some((mut lo, mut hi)) = finite_min_max(values) else {
        return -1.0..1.0;
    };
    let span = (hi - lo).max(1e-9 * lo.abs().max(hi.abs())).max(1e-12);
    if let Some((blo, bhi)) = finite_min_max(band) {
        lo = lo.min(blo.max(lo - 3.0 * span));
        hi = hi.max(bhi.min(hi + 3.0 * span));
    }
    if hi - lo < 1e-12 {
        let half = if lo.abs() > 0.0 { 0.1 * lo.abs() } else { 1.0 };
        return lo - half..hi + half;
    }
    let pad = 0.06 * (hi - lo);
    lo - pad..hi + pad
}

/// The log axis range of a bar chart: whole decades around the finite positive values, with
/// room above the highest bar for its label.
fn log_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let Some((lo, hi)) = finite_min_max(values.filter(|v| *v > 0.0)) else {
        return (0.01, 100.0);
    };
    // At least a third of a decade below the lowest bar, so it stays visible.
    let lo = 10f64.powf((lo.log10() - 0.3).floor()).max(1e-6);
    let mut hi = 10f64.powf(hi.log10().ceil()).min(1e6);
    if hi <= lo * 10.0 {
        hi = lo * 100.0;
    }
    (lo, hi.max(lo * 10.0) * 2.0)
}

/// A value with two significant digits and its unit (`%` or `°`).
fn fmt_significant(v: f64, unit: &str) -> String {
    if v <= 0.0 || !v.is_finite() {
        return format!("{v}{unit}");
    }
    let decimals = (1 - v.log10().floor() as i32).clamp(0, 8) as usize;
    format!("{v:.decimals$}{unit}")
}

/// Pixel column of `t` in `x` divided into `columns`.
fn column(t: f64, x: &Range<f64>, columns: usize) -> usize {
    let span = x.end - x.start;
    if span <= 0.0 {
        return 0;
    }
    let c = ((t - x.start) / span * columns as f64).floor();
    c.clamp(0.0, (columns - 1) as f64) as usize
}

/// The finite runs of `(time[i], y(i))`, broken at NaN and (with `break_jumps`) where two
/// consecutive values differ by more than that (an angle wrapping at ±180°), each reduced to
/// the first, lowest, highest and last sample of every pixel column, in time order.
fn decimate(
    time: &[f64],
    y: &dyn Fn(usize) -> f64,
    x: &Range<f64>,
    columns: usize,
    break_jumps: Option<f64>,
) -> Vec<Vec<(f64, f64)>> {
    struct Col {
        col: usize,
        picks: [(usize, f64, f64); 4], // first, min, max, last: (index, t, v)
    }
    fn flush(c: Option<Col>, seg: &mut Vec<(f64, f64)>) {
        if let Some(c) = c {
            let mut p = c.picks;
            p.sort_by_key(|q| q.0);
            let mut last = usize::MAX;
            for (i, t, v) in p {
                if i != last {
                    seg.push((t, v));
                    last = i;
                }
            }
        }
    }
    let columns = columns.max(1);
    let mut out = Vec::new();
    let mut seg = Vec::new();
    let mut cur: Option<Col> = None;
    let mut prev: Option<f64> = None;
    for (i, &t) in time.iter().enumerate() {
        let v = y(i);
        let jump = matches!((prev, break_jumps), (Some(p), Some(j)) if (v - p).abs() > j);
        if !t.is_finite() || !v.is_finite() || jump {
            flush(cur.take(), &mut seg);
            if !seg.is_empty() {
                out.push(std::mem::take(&mut seg));
            }
            prev = None;
            if !t.is_finite() || !v.is_finite() {
                continue;
            }
        }
        prev = Some(v);
        let col = column(t, x, columns);
        match &mut cur {
            Some(c) if c.col == col => {
                if v < c.picks[1].2 {
                    c.picks[1] = (i, t, v);
                }
                if v > c.picks[2].2 {
                    c.picks[2] = (i, t, v);
                }
                c.picks[3] = (i, t, v);
            }
            _ => {
                flush(cur.take(), &mut seg);
                cur = Some(Col {
                    col,
                    picks: [(i, t, v); 4],
                });
            }
        }
    }
    flush(cur, &mut seg);
    if !seg.is_empty() {
        out.push(seg);
    }
    out
}

/// The ±σ band around `center` as closed polygons, one per finite run (broken like
/// [`decimate`]), with per pixel column the highest upper and the lowest lower edge.
fn band(
    time: &[f64],
    center: &dyn Fn(usize) -> f64,
    std: &dyn Fn(usize) -> f64,
    x: &Range<f64>,
    columns: usize,
    break_jumps: Option<f64>,
) -> Vec<Vec<(f64, f64)>> {
    // Per column: (col, t_first, t_last, lowest lower, highest upper).
    type Col = (usize, f64, f64, f64, f64);
    fn close(cols: &mut Vec<Col>, out: &mut Vec<Vec<(f64, f64)>>) {
        if cols.is_empty() {
            return;
        }
        let mut p: Vec<(f64, f64)> = Vec::with_capacity(4 * cols.len());
        for &(_, a, b, _, hi) in cols.iter() {
            p.push((a, hi));
            if b > a {
                p.push((b, hi));
            }
        }
        for &(_, a, b, lo, _) in cols.iter().rev() {
            if b > a {
                p.push((b, lo));
            }
            p.push((a, lo));
        }
        out.push(p);
        cols.clear();
    }
    let columns = columns.max(1);
    let mut out = Vec::new();
    let mut cols: Vec<Col> = Vec::new();
    let mut prev: Option<f64> = None;
    for (i, &t) in time.iter().enumerate() {
        let (c, s) = (center(i), std(i));
        let ok = t.is_finite() && c.is_finite() && s.is_finite();
        let jump = matches!((prev, break_jumps), (Some(p), Some(j)) if (c - p).abs() > j);
        if !ok || jump {
            close(&mut cols, &mut out);
            prev = None;
            if !ok {
                continue;
            }
        }
        prev = Some(c);
        let s = s.abs();
        let col = column(t, x, columns);
        match cols.last_mut() {
            Some(last) if last.0 == col => {
                last.2 = t;
                last.3 = last.3.min(c - s);
                last.4 = last.4.max(c + s);
            }
            _ => cols.push((col, t, t, c - s, c + s)),
        }
    }
    close(&mut cols, &mut out);
    out
}

/// The finite `(time[i], y(i))` reduced to the lowest and highest of every one of `buckets`.
fn markers(
    time: &[f64],
    y: &dyn Fn(usize) -> f64,
    x: &Range<f64>,
    buckets: usize,
) -> Vec<(f64, f64)> {
    let buckets = buckets.max(1);
    let mut best: Vec<Option<[(f64, f64); 2]>> = vec![None; buckets];
    for (i, &t) in time.iter().enumerate() {
        let v = y(i);
        if !t.is_finite() || !v.is_finite() {
            continue;
        }
        let b = &mut best[column(t, x, buckets)];
        match b {
            None => *b = Some([(t, v); 2]),
            Some([lo, hi]) => {
                if v < lo.1 {
                    *lo = (t, v);
                }
                if v > hi.1 {
                    *hi = (t, v);
                }
            }
        }
    }
    best.into_iter()
        .flatten()
        .flat_map(|[lo, hi]| if lo == hi { vec![lo] } else { vec![lo, hi] })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formats::testutil;

    /// Owned synthetic inputs from closed-form signals: a 10 s-scale "jump" with an in-run
    /// pseudo measurement window, two static windows and four phase marks.
    pub(super) struct Synthetic {
        pub(super) time: Vec<f64>,
        attitude: Vec<[f64; 3]>,
        std: Vec<[f64; 3]>,
        pseudo: Vec<[f64; 3]>,
        marks: Vec<(&'static str, f64)>,
        windows: Vec<[f64; 2]>,
        mag_measured: Vec<[f64; 3]>,
        mag_estimated: Vec<[f64; 3]>,
        gyro: Vec<[f64; 3]>,
        initial_attitude: Vec<(String, Option<f64>)>,
        parameters: Vec<(String, Option<f64>)>,
        truth: Vec<[f64; 3]>,
    }

    /// Deterministic noise in [-0.5, 0.5).
    fn noise(i: usize, k: usize) -> f64 {
        let x = ((i * 3 + k) as f64 * 12.9898).sin() * 43758.5453;
        x - x.floor() - 0.5
    }

    impl Synthetic {
        pub(super) fn new(n: usize) -> Self {
            let dt = 0.01;
            let total = n as f64 * dt;
            let time: Vec<f64> = (0..n).map(|i| i as f64 * dt).collect();
            let takeoff = 0.55 * total;
            let attitude: Vec<[f64; 3]> = time
                .iter()
                .map(|&t| {
                    [
                        2.0 * (0.7 * t).sin(),
                        -35.0 + 25.0 * (1.0 + ((t - takeoff) * 2.0).tanh()),
                        5.0 * (0.3 * t).sin(),
                    ]
                })
                .collect();
            let std = time
                .iter()
                .map(|&t| {
                    let s = 0.3 + 0.7 * t / total;
                    [s, 0.8 * s, 1.5 * s]
                })
                .collect();
            let pseudo = (0..n)
                .map(|i| {
                    let t = time[i];
                    if (0.3 * total..0.5 * total).contains(&t) {
                        std::array::from_fn(|k| attitude[i][k] + noise(i, k))
                    } else {
                        [f64::NAN; 3]
                    }
                })
                .collect();
            let mag_estimated: Vec<[f64; 3]> = time
                .iter()
                .map(|&t| {
                    [
                        20.0 * (0.3 * t).cos(),
                        20.0 * (0.3 * t).sin(),
                        44.0 - 3.0 * (0.2 * t).sin(),
                    ]
                })
                .collect();
            let mag_measured = (0..n)
                .map(|i| std::array::from_fn(|k| mag_estimated[i][k] + 2.0 * noise(i, k)))
                .collect();
            let gyro = (0..n)
                .map(|i| {
                    std::array::from_fn(|k| {
                        0.3 * (time[i] * (k + 1) as f64).sin() + 0.05 * noise(i, k)
                    })
                })
                .collect();
            let truth = (0..n)
                .map(|i| {
                    std::array::from_fn(|k| {
                        attitude[i][k] - 0.4 * (time[i] + k as f64).sin() - 0.1 * noise(i, k)
                    })
                })
                .collect();
            let names = crate::formats::output::PARAMETERS.map(|(name, _)| name.to_string());
            let mut initial_attitude: Vec<(String, Option<f64>)> = names[..3]
                .iter()
                .enumerate()
                .map(|(i, name)| (name.clone(), Some(0.05 * (i + 1) as f64)))
                .collect();
            initial_attitude[2].1 = None; // yaw0 unbounded
            let mut parameters: Vec<(String, Option<f64>)> = names[3..]
                .iter()
                .enumerate()
                .map(|(i, name)| (name.clone(), Some(0.002 * (i + 1) as f64)))
                .collect();
            parameters[2].1 = Some(2.0); // 200 %
            parameters[5].1 = Some(1e-6);
            Synthetic {
                time,
                attitude,
                std,
                pseudo,
                marks: vec![
                    ("in-run", 0.3 * total),
                    ("transition", 0.5 * total),
                    ("table", 0.52 * total),
                    ("take-off", takeoff),
                ],
                windows: vec![[0.0, 0.2 * total], [0.9 * total, total]],
                mag_measured,
                mag_estimated,
                gyro,
                initial_attitude,
                parameters,
                truth,
            }
        }

        pub(super) fn data(&self, truth: bool) -> ReportData<'_> {
            ReportData {
                title: "camp-1 / a1-j2-left".into(),
                time: &self.time,
                attitude_deg: &self.attitude,
                attitude_std_deg: &self.std,
                pseudo_deg: &self.pseudo,
                phase_marks: &self.marks,
                static_windows: &self.windows,
                magnetic_disturbances: &[],
                mag_measured: &self.mag_measured,
                mag_estimated: &self.mag_estimated,
                gyro_corrected: &self.gyro,
                initial_attitude_std_deg: &self.initial_attitude,
                parameters: &self.parameters,
                truth_deg: truth.then_some(self.truth.as_slice()),
            }
        }
    }

    /// A small XML well-formedness check: balanced tags, quoted attributes, escaped text,
    /// a single `<svg>` root.
    fn assert_well_formed(svg: &str) {
        fn check_text(text: &str) {
            for (i, _) in text.match_indices('&') {
                let rest = &text[i..];
                assert!(
                    ["&amp;", "&lt;", "&gt;", "&quot;", "&apos;", "&#"]
                        .iter()
                        .any(|e| rest.starts_with(e)),
                    "unescaped & in {:?}",
                    &rest[..rest.len().min(30)]
                );
            }
            assert!(!text.contains('>'), "stray > in {text:?}");
        }
        let mut stack: Vec<&str> = Vec::new();
        let mut roots = 0;
        let mut rest = svg;
        while let Some(i) = rest.find('<') {
            let text = &rest[..i];
            check_text(text);
            if stack.is_empty() {
                assert!(text.trim().is_empty(), "text outside the root: {text:?}");
            }
            rest = &rest[i..];
            if let Some(r) = rest.strip_prefix("<?") {
                rest = &r[r.find("?>").expect("unterminated <?") + 2..];
                continue;
            }
            if let Some(r) = rest.strip_prefix("<!--") {
                rest = &r[r.find("-->").expect("unterminated comment") + 3..];
                continue;
            }
            // The end of the tag, outside quotes.
            let mut quoted = false;
            let end = rest
                .char_indices()
                .find(|&(_, c)| {
                    if c == '"' {
                        quoted = !quoted;
                    }
                    c == '>' && !quoted
                })
                .expect("unterminated tag")
                .0;
            let tag = &rest[1..end];
            assert!(!tag.contains('<'), "< inside tag {tag:?}");
            if let Some(name) = tag.strip_prefix('/') {
                assert_eq!(stack.pop(), Some(name.trim()), "mismatched </{name}>");
            } else {
                assert_eq!(
                    tag.matches('"').count() % 2,
                    0,
                    "unbalanced quotes: {tag:?}"
                );
                let name = tag.split_whitespace().next().expect("empty tag");
                let name = name.trim_end_matches('/');
                if stack.is_empty() {
                    roots += 1;
                    assert_eq!(name, "svg", "root element");
                }
                if !tag.ends_with('/') {
                    stack.push(name);
                }
            }
            rest = &rest[end + 1..];
        }
        assert!(rest.trim().is_empty(), "trailing text {rest:?}");
        assert!(stack.is_empty(), "unclosed {stack:?}");
        assert_eq!(roots, 1);
    }

    fn legend_labels(truth: bool) -> Vec<String> {
        let mut l: Vec<String> = ANGLES.iter().map(|a| format!("{a} estimate")).collect();
        l.extend([LEGEND_BAND, LEGEND_PSEUDO, LEGEND_STATIC, LEGEND_PHASE].map(String::from));
        for a in AXES {
            l.push(format!("{a} measured"));
            l.push(format!("{a} estimated"));
            l.push(format!("ω_{a} − bias"));
        }
        l.extend([LEGEND_STD_DEG, LEGEND_REL_STD, LEGEND_NO_BOUND].map(String::from));
        if truth {
            for a in ANGLES {
                l.push(format!("{a} truth"));
                l.push(format!("{a} error"));
            }
        }
        l
    }

    /// Whether the SVG has a text element reading exactly `text`.
    pub(super) fn has_text(svg: &str, text: &str) -> bool {
        svg.contains(&format!(">\n{text}\n</text>"))
    }

    fn tmp_leftovers(dir: &Path) -> Vec<String> {
        std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".tmp"))
            .collect()
    }

    #[test]
    fn renders_every_panel_title_and_legend_label() {
        let s = Synthetic::new(3000);
        let dir = testutil::dir();
        let path = dir.path().join("out/report.svg");
        write_report(&path, &s.data(true)).unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        assert_well_formed(&svg);
        for title in [
            TITLE_A,
            TITLE_B,
            TITLE_C,
            TITLE_D,
            TITLE_D_SENSOR,
            TITLE_E,
            TITLE_F,
        ] {
            assert!(has_text(&svg, title), "missing panel {title:?}");
        }
        for label in legend_labels(true) {
            assert!(has_text(&svg, &label), "missing legend {label:?}");
        }
        for (mark, _) in &s.marks {
            assert!(has_text(&svg, mark), "missing phase label {mark:?}");
        }
        for (name, _) in s.initial_attitude.iter().chain(&s.parameters) {
            assert!(has_text(&svg, name), "missing parameter {name:?}");
        }
        // The initial attitude's σ in degrees, the sensor parameters' relative σ in percent.
        assert!(has_text(&svg, "0.10°"), "pitch0's σ label");
        assert!(has_text(&svg, "200%"), "gyro_bias_z's relative σ label");
        for axis in [
            "time [s]",
            "roll [°]",
            "magnetic field [µT]",
            "angular rate [°/s]",
            "relative σ [%] (log)",
            "σ [°] (log)",
            "roll error [°]",
        ] {
            assert!(has_text(&svg, axis), "missing axis label {axis:?}");
        }
        assert!(svg.contains("camp-1 / a1-j2-left"));
        assert!(has_text(&svg, "no bound"));
        assert!(
            !svg.contains("NaN") && !svg.contains("inf"),
            "a non-finite value was drawn"
        );
        assert!(tmp_leftovers(path.parent().unwrap()).is_empty());
    }

    #[test]
    fn without_truth_the_truth_panels_are_absent() {
        let s = Synthetic::new(2000);
        let with = render_report(&s.data(true)).unwrap();
        let without = render_report(&s.data(false)).unwrap();
        assert_well_formed(&without);
        for title in [TITLE_A, TITLE_B, TITLE_C, TITLE_D, TITLE_D_SENSOR] {
            assert!(has_text(&without, title), "missing panel {title:?}");
        }
        for title in [TITLE_E, TITLE_F] {
            assert!(
                !without.contains(title),
                "truth panel {title:?} drawn without truth"
            );
        }
        assert!(!without.contains("truth"));
        for label in legend_labels(false) {
            assert!(has_text(&without, &label), "missing legend {label:?}");
        }
        let height = |svg: &str| -> u32 {
            let h = svg.split("height=\"").nth(1).unwrap();
            h[..h.find('"').unwrap()].parse().unwrap()
        };
        assert_eq!(height(&without), Layout::new(false).height());
        assert!(height(&with) > height(&without) + 500);
    }

    #[test]
    fn a_ten_minute_recording_stays_small() {
        let s = Synthetic::new(60_000);
        let svg = render_report(&s.data(true)).unwrap();
        assert_well_formed(&svg);
        let short = render_report(&Synthetic::new(6_000).data(true)).unwrap();
        eprintln!(
            "report.svg: {} bytes for 60 000 samples, {} for 6 000",
            svg.len(),
            short.len()
        );
        assert!(svg.len() < 2_000_000, "{} bytes", svg.len());
        // Drawing cost is per pixel column, not per sample.
        assert!(
            svg.len() < 2 * short.len(),
            "{} vs {}",
            svg.len(),
            short.len()
        );
    }

    #[test]
    fn mismatched_lengths_are_an_error_naming_the_field() {
        let s = Synthetic::new(100);
        let dir = testutil::dir();
        let path = dir.path().join("report.svg");
        let short = &s.attitude[..99];
        type Cut = for<'x> fn(&mut ReportData<'x>, &'x [[f64; 3]]);
        let cases: [(&str, Cut); 7] = [
            ("attitude_deg", |d, v| d.attitude_deg = v),
            ("attitude_std_deg", |d, v| d.attitude_std_deg = v),
            ("pseudo_deg", |d, v| d.pseudo_deg = v),
            ("mag_measured", |d, v| d.mag_measured = v),
            ("mag_estimated", |d, v| d.mag_estimated = v),
            ("gyro_corrected", |d, v| d.gyro_corrected = v),
            ("truth_deg", |d, v| d.truth_deg = Some(v)),
        ];
        for (field, cut) in cases {
            let mut d = s.data(true);
            cut(&mut d, short);
            let e = write_report(&path, &d).unwrap_err().to_string();
            assert!(e.contains(&format!("`{field}`")), "{field}: {e}");
            assert!(e.contains("99") && e.contains("100"), "{e}");
            assert!(!path.exists(), "{field}: a file was written");
        }
        let mut d = s.data(false);
        d.time = &[];
        let e = render_report(&d).unwrap_err().to_string();
        assert!(e.contains("`time`"), "{e}");
        assert!(tmp_leftovers(dir.path()).is_empty());
    }

    #[test]
    fn an_interrupted_or_failed_write_leaves_no_file() {
        let s = Synthetic::new(500);
        let svg = render_report(&s.data(true)).unwrap();
        let dir = testutil::dir();

        // Interrupted halfway: nothing at the destination, no temporary file.
        let path = dir.path().join("a/report.svg");
        let e = persist(&path, &svg, Some(svg.len() / 2)).unwrap_err();
        assert!(format!("{e:#}").contains("interrupted"), "{e:#}");
        assert!(!path.exists());
        assert!(tmp_leftovers(path.parent().unwrap()).is_empty());

        // Interrupted over an old report: the old one stays whole.
        let old = dir.path().join("report.svg");
        std::fs::write(&old, "old report").unwrap();
        assert!(persist(&old, &svg, Some(1000)).is_err());
        assert_eq!(std::fs::read_to_string(&old).unwrap(), "old report");
        assert!(tmp_leftovers(dir.path()).is_empty());

        // The destination cannot be replaced (it is a folder): an error, no temporary file.
        let folder = dir.path().join("taken");
        std::fs::create_dir(&folder).unwrap();
        std::fs::write(folder.join("x"), "x").unwrap();
        let e = write_report(&folder, &s.data(false)).unwrap_err();
        assert!(format!("{e:#}").contains("taken"), "{e:#}");
        assert!(folder.is_dir());
        assert!(tmp_leftovers(dir.path()).is_empty());

        // And a complete write replaces the old file whole.
        write_report(&old, &s.data(true)).unwrap();
        assert_eq!(
            std::fs::read_to_string(&old).unwrap(),
            svg.replace("\r", "")
        );
    }

    #[test]
    fn degenerate_inputs_still_render() {
        // One sample, constant values, no marks, windows, pseudo measurements or parameters,
        // a phase mark outside the recording, and a title that needs escaping.
        let time = [3.0];
        let one = [[1.0, -35.0, 0.0]];
        let zero = [[0.0; 3]];
        let nan = [[f64::NAN; 3]];
        let marks = [("take-off", 99.0)];
        let d = ReportData {
            title: "camp <1> & \"co\"".into(),
            time: &time,
            attitude_deg: &one,
            attitude_std_deg: &zero,
            pseudo_deg: &nan,
            phase_marks: &marks,
            static_windows: &[[5.0, 4.0]],
            magnetic_disturbances: &[[2.0, 1.0]],
            mag_measured: &one,
            mag_estimated: &one,
            gyro_corrected: &zero,
            initial_attitude_std_deg: &[],
            parameters: &[],
            truth_deg: Some(&one),
        };
        let svg = render_report(&d).unwrap();
        assert_well_formed(&svg);
        assert!(svg.contains("camp &lt;1&gt; &amp;"));
        assert!(has_text(&svg, "no parameters"));
        assert!(
            !svg.contains("take-off"),
            "a mark outside the recording was drawn"
        );
        assert!(!has_text(&svg, LEGEND_STATIC), "an empty window was drawn");
        assert!(
            !has_text(&svg, disturbances::LEGEND_DISTURBED),
            "an empty disturbance was drawn"
        );
        assert!(!svg.contains("NaN") && !svg.contains("inf"));
    }

    #[test]
    fn nan_is_a_gap_not_a_zero() {
        let time: Vec<f64> = (0..10).map(f64::from).collect();
        let v = [
            50.0,
            51.0,
            f64::NAN,
            52.0,
            53.0,
            f64::NAN,
            f64::NAN,
            54.0,
            55.0,
            56.0,
        ];
        let segs = decimate(&time, &|i| v[i], &(0.0..9.0), 100, None);
        assert_eq!(
            segs,
            vec![
                vec![(0.0, 50.0), (1.0, 51.0)],
                vec![(3.0, 52.0), (4.0, 53.0)],
                vec![(7.0, 54.0), (8.0, 55.0), (9.0, 56.0)],
            ]
        );
        let r = y_range(v.iter().copied(), std::iter::once(f64::NAN));
        assert!(r.start > 45.0 && r.end < 61.0, "{r:?}");
        assert_eq!(
            y_range(std::iter::repeat_n(f64::NAN, 3), std::iter::empty()),
            -1.0..1.0
        );
        // A NaN time is a gap too; markers skip NaN.
        let t2 = [0.0, f64::NAN, 2.0];
        assert_eq!(decimate(&t2, &|_| 1.0, &(0.0..2.0), 10, None).len(), 2);
        assert_eq!(markers(&time, &|i| v[i], &(0.0..9.0), 100).len(), 7);
        let polys = band(&time, &|i| v[i], &|_| 1.0, &(0.0..9.0), 100, None);
        assert_eq!(polys.len(), 3);
        assert!(polys.iter().flatten().all(|p| p.1 > 48.0));

        // A whole report with NaN holes everywhere renders, without NaN in the SVG.
        let mut s = Synthetic::new(1000);
        for i in (0..1000).step_by(7) {
            s.attitude[i][1] = f64::NAN;
            s.std[i][0] = f64::NAN;
            s.mag_measured[i][2] = f64::NAN;
            s.gyro[i] = [f64::NAN; 3];
            s.truth[i][2] = f64::NAN;
        }
        s.pseudo = vec![[f64::NAN; 3]; 1000];
        s.initial_attitude[0].1 = Some(f64::NAN);
        s.parameters[1].1 = Some(f64::INFINITY);
        let svg = render_report(&s.data(true)).unwrap();
        assert_well_formed(&svg);
        assert!(!svg.contains("NaN") && !svg.contains("inf"));
    }

    #[test]
    fn decimation_keeps_the_extremes_of_every_column() {
        let n = 60_000;
        let time: Vec<f64> = (0..n).map(|i| i as f64 * 0.01).collect();
        let y = |i: usize| (i as f64 * 0.37).sin() * (1.0 + (i % 1000) as f64);
        let x = 0.0..time[n - 1];
        let segs = decimate(&time, &y, &x, 1200, None);
        assert_eq!(segs.len(), 1);
        let pts = &segs[0];
        assert!(pts.len() <= 4 * 1200, "{}", pts.len());
        let all: Vec<f64> = (0..n).map(y).collect();
        let (lo, hi) = finite_min_max(all.iter().copied()).unwrap();
        let (plo, phi) = finite_min_max(pts.iter().map(|p| p.1)).unwrap();
        assert_eq!((lo, hi), (plo, phi));
        assert!(pts.windows(2).all(|w| w[0].0 <= w[1].0), "time order");
        assert_eq!(pts[0], (0.0, y(0)));
        assert_eq!(*pts.last().unwrap(), (time[n - 1], y(n - 1)));
        assert!(markers(&time, &y, &x, 400).len() <= 800);
        let polys = band(&time, &y, &|_| 0.5, &x, 1200, None);
        assert_eq!(polys.len(), 1);
        assert!(polys[0].len() <= 4 * 1200);
    }

    #[test]
    fn angles_wrap_at_180_and_lines_break_there() {
        assert_eq!(wrap180(190.0), -170.0);
        assert_eq!(wrap180(-190.0), 170.0);
        assert_eq!(wrap180(359.5 - 0.5), -1.0);
        assert_eq!(wrap180(0.25), 0.25);
        let time = [0.0, 1.0, 2.0, 3.0];
        let yaw = [178.0, 179.5, -179.5, -178.0];
        let segs = decimate(&time, &|i| yaw[i], &(0.0..3.0), 100, Some(180.0));
        assert_eq!(segs.len(), 2);
        assert_eq!(
            band(&time, &|i| yaw[i], &|_| 1.0, &(0.0..3.0), 100, Some(180.0)).len(),
            2
        );
    }

    #[test]
    fn percent_labels_and_log_range() {
        assert_eq!(fmt_significant(0.42, "%"), "0.42%");
        assert_eq!(fmt_significant(5.25, "%"), "5.2%");
        assert_eq!(fmt_significant(42.0, "%"), "42%");
        assert_eq!(fmt_significant(0.0001, "%"), "0.00010%");
        assert_eq!(fmt_significant(0.123, "°"), "0.12°");
        let (lo, hi) = log_range([0.2, 1.0, 200.0].into_iter());
        assert_eq!(lo, 0.1);
        assert!(hi >= 1000.0);
        assert_eq!(log_range(std::iter::empty()), (0.01, 100.0));
        // A value on a whole decade still gets a visible bar.
        assert_eq!(log_range([1e-4].into_iter()).0, 1e-5);
    }

    /// Writes an example report where `TELEMARK_REPORT_EXAMPLE` points (to look at it).
    #[test]
    fn example_report_for_inspection() {
        let Some(path) = std::env::var_os("TELEMARK_REPORT_EXAMPLE") else {
            return;
        };
        let s = Synthetic::new(6000);
        write_report(Path::new(&path), &s.data(true)).unwrap();
        let mut p = std::path::PathBuf::from(&path);
        p.set_extension("long.svg");
        write_report(&p, &Synthetic::new(60_000).data(true)).unwrap();
    }
}
