//! The panels of the figure, top to bottom: the title, (a) the Euler angles, (b) the
//! magnetometer, (c) the gyroscope, (d) the σ of the parameters, with the noise (e) its σ and
//! (f) the consistency check, and with the truth the angles against it and the error.

use plotters::prelude::*;
use plotters::style::full_palette::{BLUE_800, GREY_800, ORANGE_800};
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::ReportData;
use super::consistency::draw_consistency;
use super::layout::{Area, DrawResult, Layout};
use super::legend::{Legend, draw_legend};
use super::noise::draw_noise_table;
use super::reduce::{wrap180, y_range};
use super::sigma::{Sigmas, draw_sigmas};
use super::style::{
    ANGLES, ATTITUDE_SIGMA_SHARE, AXES, FONT, LABEL_PT, NOISE_TABLE_SHARE, TITLE_ERROR, TITLE_GYRO,
    TITLE_MAG, TITLE_SIGMA, TITLE_SIGMA_SENSOR, TITLE_TRUTH, WIDTH, angles_caption, dark, darker,
    lettered, light,
};
use super::time_chart::{
    Series, TimeContext, draw_band, draw_context, draw_line, draw_markers, series_panel, time_chart,
};

/// Draws every panel of `data` into the rows of `layout`, lettered in order.
pub(super) fn draw(root: &Area, data: &ReportData, layout: &Layout) -> DrawResult {
    root.fill(&WHITE)?;
    let rows = layout.split(root);
    let ctx = TimeContext::new(data);
    let mut letters = 'a'..;
    let mut letter = || letters.next().expect("letters enough");
    draw_title(&rows.title, data, &ctx)?;
    draw_angles(&rows.angles, letter(), data, &ctx)?;
    draw_sensors(&rows.mag, &rows.gyro, [letter(), letter()], data, &ctx)?;
    draw_sigma_row(&rows.sigma, letter(), data)?;
    if let (Some(area), Some(noise)) = (&rows.noise, data.noise) {
        let (left, right) = area.split_horizontally((WIDTH as f64 * NOISE_TABLE_SHARE) as u32);
        draw_noise_table(&left, letter(), noise)?;
        draw_consistency(&right, letter(), &noise.consistency)?;
    }
    if let (Some((against, errors)), Some(truth)) = (&rows.truth, data.truth_deg) {
        draw_against_truth(against, letter(), data, truth, &ctx)?;
        draw_errors(errors, letter(), data, truth, &ctx)?;
    }
    Ok(())
}

/// A row of (a) or of the error panel: a line with its ±σ band, and perhaps markers.
struct BandRow<'r> {
    y: std::ops::Range<f64>,
    y_desc: String,
    line: &'r dyn Fn(usize) -> f64,
    line_style: ShapeStyle,
    label: String,
    centre: &'r dyn Fn(usize) -> f64,
    std: &'r dyn Fn(usize) -> f64,
    band_colour: RGBColor,
    /// Where the band breaks (an angle wrapping at ±180°); the line always breaks there.
    band_breaks: Option<f64>,
    markers: Option<&'r dyn Fn(usize) -> f64>,
}

/// Draws `row` over the context: the band, the line, the markers, the legend. The first row
/// of a panel has its `caption`, the last its time axis (`x_desc`).
fn draw_band_row(
    area: &Area,
    caption: Option<&str>,
    x_desc: bool,
    data: &ReportData,
    ctx: &TimeContext,
    row: BandRow,
) -> DrawResult {
    let mut chart = time_chart(area, caption, ctx, row.y, &row.y_desc, x_desc)?;
    let mut lg = Legend::new();
    draw_context(&mut chart, ctx, &mut lg)?;
    let (time, colour) = (data.time, row.band_colour);
    draw_band(
        &mut chart,
        time,
        row.centre,
        row.std,
        colour,
        row.band_breaks,
        &mut lg,
    )?;
    let style = row.line_style;
    draw_line(
        &mut chart,
        time,
        row.line,
        style,
        &row.label,
        Some(180.0),
        &mut lg,
    )?;
    if let Some(markers) = row.markers {
        draw_markers(&mut chart, time, markers, ORANGE_800, &mut lg)?;
    }
    draw_legend(area, chart.plotting_area().get_pixel_range(), &lg)
}

/// (a) one row per angle: the estimate with its ±1σ band and the pseudo measurements.
fn draw_angles(rows: &[Area], letter: char, data: &ReportData, ctx: &TimeContext) -> DrawResult {
    let has_pseudo = data.pseudo_deg.iter().flatten().any(|v| v.is_finite());
    let caption = lettered(
        letter,
        &angles_caption(
            has_pseudo,
            !data.phase_marks.is_empty(),
            !data.static_windows.is_empty(),
        ),
    );
    let n = data.time.len();
    for k in 0..3 {
        let est = |i: usize| data.attitude_deg[i][k];
        let std = |i: usize| data.attitude_std_deg[i][k];
        let pseudo = |i: usize| data.pseudo_deg[i][k];
        let row = BandRow {
            y: y_range(
                (0..n).flat_map(|i| [est(i), pseudo(i)]),
                (0..n).flat_map(|i| [est(i) - std(i), est(i) + std(i)]),
            ),
            y_desc: format!("{} [°]", ANGLES[k]),
            line: &est,
            line_style: ShapeStyle::from(BLUE_800).stroke_width(2),
            label: format!("{} estimate", ANGLES[k]),
            centre: &est,
            std: &std,
            band_colour: BLUE_800,
            band_breaks: Some(180.0),
            markers: has_pseudo.then_some(&pseudo),
        };
        let caption = (k == 0).then_some(caption.as_str());
        draw_band_row(&rows[k], caption, k == 2, data, ctx, row)?;
    }
    Ok(())
}

/// (b) the magnetometer, estimated vs measured, and (c) the gyroscope corrected by the bias.
fn draw_sensors(
    mag_area: &Area,
    gyro_area: &Area,
    [mag_letter, gyro_letter]: [char; 2],
    data: &ReportData,
    ctx: &TimeContext,
) -> DrawResult {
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
        mag_area,
        &lettered(mag_letter, TITLE_MAG),
        "magnetic field [µT]",
        ctx,
        data.time,
        &mag,
        &ctx.disturbed,
    )?;

    let gyro: Vec<Series> = (0..3)
        .map(|k| Series {
            value: Box::new(move |i| data.gyro_corrected[i][k].to_degrees()),
            style: ShapeStyle::from(dark(k).mix(0.85)).stroke_width(1),
            label: format!("ω_{} − bias", AXES[k]),
        })
        .collect();
    series_panel(
        gyro_area,
        &lettered(gyro_letter, TITLE_GYRO),
        "angular rate [°/s]",
        ctx,
        data.time,
        &gyro,
        &[],
    )
}

/// (d) σ: the initial attitude in degrees, the sensor parameters relative.
fn draw_sigma_row(area: &Area, letter: char, data: &ReportData) -> DrawResult {
    let (left, right) = area.split_horizontally((WIDTH as f64 * ATTITUDE_SIGMA_SHARE) as u32);
    let caption = lettered(letter, TITLE_SIGMA);
    draw_sigmas(
        &left,
        &caption,
        data.initial_attitude_std_deg,
        Sigmas::Degrees,
    )?;
    draw_sigmas(
        &right,
        TITLE_SIGMA_SENSOR,
        data.parameters,
        Sigmas::Relative,
    )
}

/// The estimated angles against the truth.
fn draw_against_truth(
    area: &Area,
    letter: char,
    data: &ReportData,
    truth: &[[f64; 3]],
    ctx: &TimeContext,
) -> DrawResult {
    let n = data.time.len();
    let y = y_range(
        (0..n).flat_map(|i| data.attitude_deg[i].into_iter().chain(truth[i])),
        std::iter::empty(),
    );
    let mut chart = time_chart(
        area,
        Some(&lettered(letter, TITLE_TRUTH)),
        ctx,
        y,
        "angle [°]",
        true,
    )?;
    let mut lg = Legend::new();
    draw_context(&mut chart, ctx, &mut lg)?;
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
    draw_legend(area, chart.plotting_area().get_pixel_range(), &lg)
}

/// The error, one row per angle, with the ±1σ band around zero.
fn draw_errors(
    rows: &[Area],
    letter: char,
    data: &ReportData,
    truth: &[[f64; 3]],
    ctx: &TimeContext,
) -> DrawResult {
    let n = data.time.len();
    let caption = lettered(letter, TITLE_ERROR);
    for k in 0..3 {
        let err = |i: usize| wrap180(data.attitude_deg[i][k] - truth[i][k]);
        let std = |i: usize| data.attitude_std_deg[i][k];
        let row = BandRow {
            // The band is centred on zero: an honest σ keeps the error inside it.
            y: y_range((0..n).map(err), (0..n).flat_map(|i| [-std(i), std(i)])),
            y_desc: format!("{} error [°]", ANGLES[k]),
            line: &err,
            line_style: ShapeStyle::from(dark(k)).stroke_width(1),
            label: format!("{} error", ANGLES[k]),
            centre: &|_| 0.0,
            std: &std,
            band_colour: dark(k),
            band_breaks: None,
            markers: None,
        };
        let caption = (k == 0).then_some(caption.as_str());
        draw_band_row(&rows[k], caption, k == 2, data, ctx, row)?;
    }
    Ok(())
}

/// The recording's name, and how many samples over which time span.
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
