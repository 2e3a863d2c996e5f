//! The time charts: a chart over the recording's time axis with its context (static windows,
//! phase boundaries), and the lines, bands and markers drawn on it.

use std::io;
use std::ops::Range;

use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::full_palette::{GREY_300, GREY_800};
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::ReportData;
use super::layout::{Area, Chart, DrawResult};
use super::legend::{Legend, Symbol, draw_legend};
use super::reduce::{band, decimate, finite_min_max, markers, y_range};
use super::strip::{Strip, draw_strips, reserve};
use super::style::{
    CAPTION_PT, DESC_PT, FONT, LABEL_PT, LEGEND_BAND, LEGEND_PHASE, LEGEND_PSEUDO, LEGEND_STATIC,
    LEGEND_W, Y_LABEL_W,
};

/// What every time chart shares: the time range, the static windows, the phase marks and the
/// strips.
pub(super) struct TimeContext {
    pub(super) x: Range<f64>,
    windows: Vec<(f64, f64)>,
    /// The magnetic disturbances, shaded in the magnetometer's panel.
    pub(super) disturbed: Vec<(f64, f64)>,
    marks: Vec<(String, f64)>,
    strips: Vec<Strip>,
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
    pub(super) fn new(data: &ReportData) -> Self {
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
        let strips = data.strips.iter().map(|s| s.clipped(&x)).collect();
        TimeContext {
            x,
            windows,
            disturbed,
            marks,
            strips,
        }
    }
}

/// One line of a [`series_panel`].
pub(super) struct Series<'a> {
    pub(super) value: Box<dyn Fn(usize) -> f64 + 'a>,
    pub(super) style: ShapeStyle,
    pub(super) label: String,
}

/// A captioned time chart of several lines over the shared context, with its legend.
pub(super) fn series_panel(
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
    super::disturbances::draw(&mut chart, disturbed, &mut lg)?;
    for s in series {
        draw_line(
            &mut chart, time, &*s.value, s.style, &s.label, None, &mut lg,
        )?;
    }
    draw_legend(area, chart.plotting_area().get_pixel_range(), &lg)
}

/// Top margin of a time chart, px.
const MARGIN_TOP: u32 = 6;

/// A chart over the recording's time span with its axes, `x_desc` the bottom one's "time [s]";
/// `y` is widened downwards to make room for the strips.
pub(super) fn time_chart<'c, 'b>(
    area: &'c Area<'b>,
    caption: Option<&str>,
    ctx: &TimeContext,
    y: Range<f64>,
    y_desc: &str,
    x_desc: bool,
) -> std::result::Result<Chart<'c, 'b>, DrawingAreaErrorKind<io::Error>> {
    let x_label = if x_desc { 52 } else { 30 };
    let mut builder = ChartBuilder::on(area);
    builder
        .margin_left(10)
        .margin_top(MARGIN_TOP)
        .margin_right(LEGEND_W)
        .y_label_area_size(Y_LABEL_W)
        .x_label_area_size(x_label);
    if let Some(c) = caption {
        builder.caption(c, caption_font());
    }
    let y = reserve(y, ctx.strips.len(), plot_height(area, caption, x_label)?);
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

fn caption_font() -> FontDesc<'static> {
    (FONT, CAPTION_PT).into_font().style(FontStyle::Bold)
}

/// The height of the plotting area that [`time_chart`] gets on `area`: what plotters leaves of
/// it after the top margin, the caption (its text height with up to 5 px above and below) and
/// the x label area.
fn plot_height(
    area: &Area,
    caption: Option<&str>,
    x_label: u32,
) -> std::result::Result<f64, DrawingAreaErrorKind<io::Error>> {
    let mut h = area.dim_in_pixel().1 as i64 - (MARGIN_TOP + x_label) as i64;
    if let Some(c) = caption {
        let (_, text_h) = area.estimate_text_size(c, &caption_font().into())?;
        h -= text_h as i64 + 2 * (text_h as i64 / 2).min(5);
    }
    Ok(h.max(1) as f64)
}

/// Shades the static windows, draws the strips and the labelled phase boundaries.
pub(super) fn draw_context<'b: 'c, 'c>(
    chart: &mut Chart<'c, 'b>,
    ctx: &TimeContext,
    legend: &mut Legend,
) -> DrawResult {
    let y = chart.y_range();
    if !ctx.windows.is_empty() {
        chart.draw_series(ctx.windows.iter().map(|&(a, b)| {
            Rectangle::new([(a, y.start), (b, y.end)], GREY_300.mix(0.6).filled())
        }))?;
        legend.push_context(LEGEND_STATIC, Symbol::Fill(GREY_300.filled()));
    }
    draw_strips(chart, &ctx.strips)?;
    if !ctx.marks.is_empty() {
        draw_marks(chart, &ctx.marks, legend)?;
    }
    for strip in &ctx.strips {
        legend.push_context(&strip.name, Symbol::Palette(strip.categories.len()));
    }
    Ok(())
}

/// The phase boundaries as dashed lines, labelled at the top.
fn draw_marks<'b: 'c, 'c>(
    chart: &mut Chart<'c, 'b>,
    marks: &[(String, f64)],
    legend: &mut Legend,
) -> DrawResult {
    let y = chart.y_range();
    let line = ShapeStyle::from(GREY_800).stroke_width(1);
    chart.draw_series(
        marks
            .iter()
            .map(|(_, t)| DashedPathElement::new(vec![(*t, y.start), (*t, y.end)], 6, 4, line)),
    )?;
    legend.push_context(LEGEND_PHASE, Symbol::Dashed(line));
    // Labels at the top, staggered into rows where they would overlap.
    let em = LABEL_PT / 1.24;
    let mut row_end: Vec<i32> = Vec::new();
    for (name, t) in marks {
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
pub(super) fn columns(chart: &Chart) -> usize {
    chart.plotting_area().dim_in_pixel().0.max(1) as usize
}

pub(super) fn clamp_to(y: &Range<f64>, v: f64) -> f64 {
    v.clamp(y.start, y.end)
}

/// A line through the reduced samples of `y`, broken at NaN (and at jumps over
/// `break_jumps`), clamped to the chart.
pub(super) fn draw_line<'b: 'c, 'c>(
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
    legend.push(label, Symbol::Line(style));
    Ok(())
}

/// The ±σ band around `center`, broken like [`draw_line`].
pub(super) fn draw_band<'b: 'c, 'c>(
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
    legend.push(LEGEND_BAND, Symbol::Fill(fill));
    Ok(())
}

/// The pseudo measurements as small circles.
pub(super) fn draw_markers<'b: 'c, 'c>(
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
    legend.push(LEGEND_PSEUDO, Symbol::Marker(style));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::fixtures::{Synthetic, has_text, render_on, text_tags};
    use crate::report::style::{STRIP_H, STRIP_LABEL_PT};

    #[test]
    fn the_plot_height_is_the_one_plotters_gives_and_the_strip_lies_below_the_data() {
        let s = Synthetic::new(3000);
        let data = s.data_with_noise(false);
        let ctx = TimeContext::new(&data);
        for (caption, x_desc, height) in [
            (None, false, 215),
            (Some("(a) Euler angles"), false, 249),
            (None, true, 215),
            (Some("(b) Magnetometer"), true, 320),
        ] {
            render_on(1600, height, |area| {
                let x_label = if x_desc { 52 } else { 30 };
                let expected = plot_height(area, caption, x_label)?;
                let chart = time_chart(area, caption, &ctx, 0.0..1.0, "y", x_desc)?;
                let (_, h) = chart.plotting_area().dim_in_pixel();
                assert_eq!(expected, h as f64, "{caption:?}, {x_desc}");
                // The lowest data value sits above the strip, within a pixel or two.
                let bottom = chart.plotting_area().get_pixel_range().1.end - 1;
                let (_, y0) = chart.backend_coord(&(0.0, 0.0));
                let clearance = bottom - STRIP_H as i32 - y0;
                assert!((0..=3).contains(&clearance), "{clearance} px");
                Ok(())
            });
        }
    }

    #[test]
    fn every_time_chart_labels_the_noise_classes_and_has_them_in_its_legend() {
        let s = Synthetic::new(3000);
        let data = s.data_with_noise(false);
        let ctx = TimeContext::new(&data);
        let svg = render_on(1600, 215, |area| {
            let mut chart = time_chart(area, None, &ctx, 0.0..1.0, "y", false)?;
            let mut legend = Legend::new();
            draw_context(&mut chart, &ctx, &mut legend)?;
            draw_legend(area, chart.plotting_area().get_pixel_range(), &legend)
        });
        let size = format!("font-size=\"{}\"", STRIP_LABEL_PT / 1.24);
        let labels = |name: &str| {
            text_tags(&svg, name)
                .iter()
                .filter(|t| t.contains(&size))
                .count()
        };
        // still twice (both static windows), ground twice (before the in-run and after the
        // landing), track and flight once.
        assert_eq!(
            ["still", "track", "flight", "ground"].map(labels),
            [2, 1, 1, 2]
        );
        assert!(has_text(&svg, "noise class"), "the legend entry");
    }
}
