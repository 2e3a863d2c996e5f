//! The consistency panel: per noise class the mean normalised innovation squared of the
//! sensors, a dot on its 99.9 % χ² band, and the pseudo attitude and a definition's pseudo
//! readings as entries of their own below. At a fit whose noise model is right each dot lies in
//! its band; one outside is drawn and written in red.

use std::ops::Range;

use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::full_palette::{
    BLUE_100, BLUE_800, GREY_200, GREY_500, GREY_700, GREY_800, RED_100, RED_800,
};
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::layout::{Area, Chart, DrawResult};
use super::numbers::{decimals, fmt_count, fmt_value};
use super::style::{CAPTION_PT, DESC_PT, FONT, LABEL_PT, TITLE_CONSISTENCY, lettered};

/// The check of every noise class, and of the pseudo attitude.
#[derive(Debug, Clone, PartialEq)]
pub struct Consistency {
    /// Central probability of the bands (0.999).
    pub band: f64,
    /// The sensors' innovations, per noise class.
    pub classes: Vec<ConsistencyEntry>,
    /// The pseudo attitude's, all its samples together. Its σ is a conservative bound, so it
    /// normally lies below its band; only above it is it a finding.
    pub pseudo: Option<ConsistencyEntry>,
    /// A definition's pseudo readings (`imu_9d_nav`'s position), all together: their σ, too, is
    /// a declared bound.
    pub readings: Option<ConsistencyEntry>,
}

impl Consistency {
    /// The entries whose σ is a bound, drawn apart below the classes.
    fn bounded(&self) -> impl Iterator<Item = &ConsistencyEntry> {
        self.pseudo.iter().chain(&self.readings)
    }
}

/// One entry: `Σ ν_kᵀ S_k⁻¹ ν_k / Σ m_k` and its band, per degree of freedom.
#[derive(Debug, Clone, PartialEq)]
pub struct ConsistencyEntry {
    /// The noise class (`still`, `track`, …) or `pseudo attitude`.
    pub label: String,
    pub mean: f64,
    pub lower: f64,
    pub upper: f64,
    pub degrees_of_freedom: usize,
}

/// Where an entry lies against its band.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Verdict {
    Within,
    Above,
    Below,
    /// A pseudo entry below its band: its σ is pessimistic, as it is meant to be.
    BelowAsBounded,
}

impl Verdict {
    fn of(e: &ConsistencyEntry, pseudo: bool) -> Verdict {
        if e.mean > e.upper {
            Verdict::Above
        } else if e.mean >= e.lower {
            Verdict::Within
        } else if pseudo {
            Verdict::BelowAsBounded
        } else {
            Verdict::Below
        }
    }

    fn outside(self) -> bool {
        matches!(self, Verdict::Above | Verdict::Below)
    }

    fn words(self) -> &'static str {
        match self {
            Verdict::Within => "within",
            Verdict::Above => "ABOVE",
            Verdict::Below => "BELOW",
            Verdict::BelowAsBounded => "below (see note)",
        }
    }

    /// Colours of the dot and the band.
    fn colours(self) -> (RGBColor, RGBColor) {
        match self {
            Verdict::Within => (BLUE_800, BLUE_100),
            Verdict::Above | Verdict::Below => (RED_800, RED_100),
            Verdict::BelowAsBounded => (GREY_700, GREY_200),
        }
    }
}

/// An entry placed on the chart: its row's centre in chart units.
struct Placed<'a> {
    entry: &'a ConsistencyEntry,
    y: f64,
    verdict: Verdict,
}

/// The entries top to bottom (the classes, then the pseudo entries a little apart), and the
/// chart's height in rows.
fn place(c: &Consistency) -> (Vec<Placed<'_>>, f64) {
    let bounded = c.bounded().count();
    let gap = if bounded > 0 {
        bounded as f64 + 0.4
    } else {
        0.0
    };
    let height = c.classes.len() as f64 + gap;
    let mut rows: Vec<Placed> = c
        .classes
        .iter()
        .enumerate()
        .map(|(i, entry)| Placed {
            entry,
            y: height - 0.5 - i as f64,
            verdict: Verdict::of(entry, false),
        })
        .collect();
    for (i, entry) in c.bounded().enumerate() {
        rows.push(Placed {
            entry,
            y: bounded as f64 - 0.5 - i as f64,
            verdict: Verdict::of(entry, true),
        });
    }
    (rows, height.max(1.0))
}

/// The x axis, from 0: room for every band and for 1, 2 at least; a mean beyond 5 (a fit
/// that went wrong: tens or hundreds) is drawn at the right edge rather than squeezing the
/// bands into a few pixels.
fn x_range(c: &Consistency) -> Range<f64> {
    let entries = || c.classes.iter().chain(c.bounded());
    let finite_max =
        |v: &mut dyn Iterator<Item = f64>| v.filter(|x| x.is_finite()).fold(0.0f64, f64::max);
    let upper = finite_max(&mut entries().map(|e| e.upper));
    let mean = finite_max(&mut entries().map(|e| e.mean));
    0.0..(1.1 * upper).max((1.1 * mean).min(5.0)).max(2.0)
}

/// Draws the panel, its caption lettered `letter`.
pub(super) fn draw_consistency(area: &Area, letter: char, c: &Consistency) -> DrawResult {
    let (rows, height) = place(c);
    let x = x_range(c);
    let note = note_lines(c);
    let mut chart = ChartBuilder::on(area)
        .margin_left(10)
        .margin_top(6)
        .margin_right(430)
        .margin_bottom(if note.is_empty() {
            6
        } else {
            4 + 20 * note.len() as u32
        })
        .y_label_area_size(140)
        .x_label_area_size(48)
        .caption(
            lettered(letter, TITLE_CONSISTENCY),
            (FONT, CAPTION_PT).into_font().style(FontStyle::Bold),
        )
        .build_cartesian_2d(x.clone(), 0.0..height)?;
    chart
        .configure_mesh()
        .disable_y_mesh()
        .y_labels(0)
        .x_labels(8)
        .x_label_formatter(&|v| format!("{v:.1}"))
        .label_style((FONT, LABEL_PT))
        .axis_desc_style((FONT, DESC_PT))
        .light_line_style(WHITE.mix(0.0))
        .bold_line_style(BLACK.mix(0.12))
        .x_desc("normalised innovation squared per degree of freedom (1: as predicted)")
        .draw()?;
    if rows.is_empty() {
        let style = (FONT, DESC_PT)
            .into_font()
            .color(&GREY_800)
            .pos(Pos::new(HPos::Center, VPos::Center));
        let at = ((x.start + x.end) / 2.0, height / 2.0);
        return chart
            .plotting_area()
            .draw(&Text::new("no measurements to check", at, style));
    }
    let one = vec![(1.0, 0.0), (1.0, height)];
    chart.draw_series([DashedPathElement::new(one, 6, 4, GREY_500.stroke_width(1))])?;
    for row in &rows {
        draw_entry(&mut chart, row, x.end)?;
    }
    draw_words(area, &chart, &rows, c.band)?;
    draw_note(area, &note)
}

/// An entry's band, and its dot (at the right edge, with its value, if beyond the axis).
fn draw_entry<'b: 'c, 'c>(chart: &mut Chart<'c, 'b>, row: &Placed, x_end: f64) -> DrawResult {
    let e = row.entry;
    let (dot, band) = row.verdict.colours();
    let half = 0.2;
    let (lo, hi) = (e.lower.clamp(0.0, x_end), e.upper.clamp(0.0, x_end));
    let span = [(lo, row.y - half), (hi, row.y + half)];
    chart.draw_series([Rectangle::new(span, band.filled())])?;
    chart.draw_series([Rectangle::new(span, dot.stroke_width(1))])?;
    if !e.mean.is_finite() {
        return Ok(());
    }
    let at = (e.mean.clamp(0.0, x_end), row.y);
    chart.draw_series([Circle::new(at, 6, dot.filled())])?;
    if e.mean > x_end {
        let style = (FONT, LABEL_PT)
            .into_font()
            .color(&dot)
            .pos(Pos::new(HPos::Right, VPos::Center));
        let label =
            EmptyElement::at(at) + Text::new(format!("{} →", fmt_value(e.mean)), (-10, 0), style);
        chart.plotting_area().draw(&label)?;
    }
    Ok(())
}

/// Offsets of the columns right of the chart, px: the mean's and the band's right edges, the
/// degrees of freedom's right edge, the verdict's left edge.
const COLUMNS: [i32; 4] = [56, 190, 262, 280];

/// The entries' names left of the chart, and right of it what the dots say in numbers.
fn draw_words(area: &Area, chart: &Chart, rows: &[Placed], band: f64) -> DrawResult {
    let (base_x, base_y) = area.get_base_pixel();
    let (plot_x, plot_y) = chart.plotting_area().get_pixel_range();
    let px = |y: f64| chart.backend_coord(&(0.0, y)).1 - base_y;
    let (name_x, words_x) = (plot_x.start - base_x - 14, plot_x.end - base_x + 18);
    let header_y = plot_y.start - base_y - 14;
    let band = format!("{} % band", fmt_value(100.0 * band));
    let header = ["mean", band.as_str(), "dof", ""];
    draw_columns(area, words_x, header_y, header, GREY_800, false)?;
    for row in rows {
        let e = row.entry;
        let (colour, bold) = if row.verdict.outside() {
            (RED_800, true)
        } else {
            (BLACK, false)
        };
        let y = px(row.y);
        let name = text_style(colour, bold, HPos::Right);
        area.draw(&Text::new(e.label.as_str(), (name_x, y), name))?;
        // The band's ends and the mean to the decimal that tells them apart.
        let d = decimals(e.upper - e.lower, 2);
        let mean = if e.mean.is_finite() {
            format!("{:.*}", d.max(decimals(e.mean, 2)), e.mean)
        } else {
            "—".to_owned()
        };
        let band = format!("{:.d$}–{:.d$}", e.lower, e.upper);
        let dof = fmt_count(e.degrees_of_freedom);
        let cells = [
            mean.as_str(),
            band.as_str(),
            dof.as_str(),
            row.verdict.words(),
        ];
        draw_columns(area, words_x, y, cells, colour, bold)?;
    }
    Ok(())
}

fn text_style(colour: RGBColor, bold: bool, h: HPos) -> TextStyle<'static> {
    let f = (FONT, LABEL_PT).into_font();
    let f = if bold { f.style(FontStyle::Bold) } else { f };
    f.color(&colour).pos(Pos::new(h, VPos::Center))
}

/// One line of the columns right of the chart, from `x`; only the verdict in bold.
fn draw_columns(
    area: &Area,
    x: i32,
    y: i32,
    cells: [&str; 4],
    colour: RGBColor,
    bold: bool,
) -> DrawResult {
    for (k, cell) in cells.into_iter().enumerate() {
        let last = k == cells.len() - 1;
        let h = if last { HPos::Left } else { HPos::Right };
        let style = text_style(colour, bold && last, h);
        area.draw(&Text::new(cell, (x + COLUMNS[k], y), style))?;
    }
    Ok(())
}

/// What the pseudo entries mean, for the note under the chart.
fn note_lines(c: &Consistency) -> Vec<&'static str> {
    let mut lines = Vec::new();
    if c.pseudo.is_some() {
        lines.extend([
            "Note: the pseudo attitude's σ is a conservative bound, so it normally lies below its band;",
            "above it, the skis did not follow the hill's geometry as the hill and the phases say.",
        ]);
    }
    if c.readings.is_some() {
        lines.extend([
            "Note: the pseudo readings' σ is the model definition's bound, so they normally lie below",
            "their band; above it, the state they bound strayed further than the definition allows.",
        ]);
    }
    lines
}

/// The note under the chart, its lines in order down to the panel's bottom edge.
fn draw_note(area: &Area, lines: &[&str]) -> DrawResult {
    let (_, h) = area.dim_in_pixel();
    let style = (FONT, LABEL_PT)
        .into_font()
        .color(&GREY_800)
        .pos(Pos::new(HPos::Left, VPos::Bottom));
    for (k, line) in lines.iter().enumerate() {
        let y = h as i32 - 6 - 20 * (lines.len() - 1 - k) as i32;
        area.draw(&Text::new(*line, (20, y), style.clone()))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::fixtures::{consistency_entry, has_text, render_on, text_tags};

    /// `#C62828`: [`RED_800`], what an entry outside its band is written in.
    const RED: &str = "fill=\"#C62828\"";

    fn check(classes: Vec<ConsistencyEntry>) -> Consistency {
        Consistency {
            band: 0.999,
            classes,
            pseudo: Some(consistency_entry(
                "pseudo attitude",
                0.0138,
                (0.907, 1.099),
                2356,
            )),
            readings: None,
        }
    }

    fn render(c: &Consistency) -> String {
        render_on(930, 330, |area| draw_consistency(area, 'f', c))
    }

    #[test]
    fn a_class_outside_its_band_is_drawn_and_written_in_red() {
        let c = check(vec![
            consistency_entry("still", 0.983, (0.943, 1.059), 6417),
            consistency_entry("track", 0.967, (0.896, 1.111), 1875),
            consistency_entry("ground", 1.31, (0.938, 1.064), 5493),
        ]);
        let svg = render(&c);
        assert!(has_text(&svg, "(f) Consistency of the noise, per class"));
        let ground = text_tags(&svg, "ground");
        assert_eq!(ground.len(), 1);
        assert!(
            ground[0].contains(RED) && ground[0].contains("bold"),
            "{}",
            ground[0]
        );
        let above = text_tags(&svg, "ABOVE");
        assert_eq!(above.len(), 1);
        assert!(above[0].contains(RED) && above[0].contains("bold"));
        for name in ["still", "track"] {
            assert!(
                !text_tags(&svg, name)[0].contains(RED),
                "{name} is within its band"
            );
        }
        assert_eq!(text_tags(&svg, "within").len(), 2);
        // Rounded to what tells the mean from its band: 0.94–1.06 is 0.12 wide.
        assert!(has_text(&svg, "1.31") && has_text(&svg, "0.94–1.06"));
        assert!(has_text(&svg, "5\u{2009}493"), "degrees of freedom");
        // The pseudo attitude below its band is not a finding, and the note says why.
        assert!(!text_tags(&svg, "pseudo attitude")[0].contains(RED));
        assert!(has_text(&svg, "below (see note)") && has_text(&svg, "0.014"));
        assert!(svg.contains("conservative bound"));
        assert!(has_text(&svg, "99.9 % band"));
    }

    #[test]
    fn below_its_band_and_off_the_axis_are_marked_too() {
        let mut c = check(vec![
            consistency_entry("flight", 0.5, (0.861, 1.151), 1032),
            consistency_entry("ground", 32.7, (0.938, 1.064), 5493),
        ]);
        c.pseudo = Some(consistency_entry(
            "pseudo attitude",
            1.8,
            (0.907, 1.099),
            2356,
        ));
        let svg = render(&c);
        assert!(text_tags(&svg, "BELOW")[0].contains(RED));
        assert_eq!(
            text_tags(&svg, "ABOVE").len(),
            2,
            "ground and the pseudo attitude"
        );
        assert!(text_tags(&svg, "pseudo attitude")[0].contains(RED));
        // Beyond the axis (0 to 5): drawn at its edge with its value.
        assert!(has_text(&svg, "32.7 →"), "the off-scale mean");
    }

    #[test]
    fn nothing_to_check_says_so() {
        let c = Consistency {
            band: 0.999,
            classes: Vec::new(),
            pseudo: None,
            readings: None,
        };
        let svg = render(&c);
        assert!(has_text(&svg, "no measurements to check"));
        assert!(!svg.contains("conservative bound"));
    }

    fn entry(label: &str, mean: f64, lower: f64, upper: f64) -> ConsistencyEntry {
        consistency_entry(label, mean, (lower, upper), 1875)
    }

    #[test]
    fn verdicts_against_the_band() {
        let e = |mean| entry("track", mean, 0.9, 1.1);
        assert_eq!(Verdict::of(&e(1.0), false), Verdict::Within);
        assert_eq!(Verdict::of(&e(0.9), false), Verdict::Within);
        assert_eq!(Verdict::of(&e(1.1), false), Verdict::Within);
        assert_eq!(Verdict::of(&e(1.3), false), Verdict::Above);
        assert_eq!(Verdict::of(&e(0.5), false), Verdict::Below);
        assert_eq!(Verdict::of(&e(1.3), true), Verdict::Above);
        assert_eq!(Verdict::of(&e(0.01), true), Verdict::BelowAsBounded);
        assert!(Verdict::Above.outside() && Verdict::Below.outside());
        assert!(!Verdict::BelowAsBounded.outside() && !Verdict::Within.outside());
    }

    #[test]
    fn the_axis_holds_every_band_but_not_a_runaway_mean() {
        let c = |classes| Consistency {
            band: 0.999,
            classes,
            pseudo: Some(entry("pseudo attitude", 0.014, 0.9, 1.1)),
            readings: None,
        };
        assert_eq!(
            x_range(&c(vec![entry("still", 0.98, 0.94, 1.06)])),
            0.0..2.0
        );
        let wide = x_range(&c(vec![entry("flight", 1.0, 0.3, 2.6)]));
        assert!((wide.end - 2.86).abs() < 1e-9, "{wide:?}");
        let runaway = x_range(&c(vec![entry("ground", 32.7, 0.94, 1.06)]));
        assert_eq!(runaway.end, 5.0);
    }

    #[test]
    fn classes_on_top_and_the_pseudo_attitude_apart_below() {
        let c = Consistency {
            band: 0.999,
            classes: vec![entry("still", 1.0, 0.9, 1.1), entry("track", 1.0, 0.9, 1.1)],
            pseudo: Some(entry("pseudo attitude", 0.014, 0.9, 1.1)),
            readings: None,
        };
        let (rows, height) = place(&c);
        let ys: Vec<f64> = rows.iter().map(|r| r.y).collect();
        assert_eq!(height, 3.4);
        assert_eq!(ys, vec![2.9, 1.9, 0.5]);
        assert_eq!(rows[2].verdict, Verdict::BelowAsBounded);
    }

    /// A recording without a hill: no pseudo attitude, the definition's pseudo readings apart
    /// below the classes, with their own note, and red only above their band.
    #[test]
    fn a_definitions_pseudo_readings_are_an_entry_with_their_note() {
        let mut c = Consistency {
            band: 0.999,
            classes: vec![
                entry("still", 1.0, 0.9, 1.1),
                entry("motion", 1.0, 0.9, 1.1),
            ],
            pseudo: None,
            readings: Some(entry("pseudo readings", 0.3, 0.85, 1.17)),
        };
        let (rows, height) = place(&c);
        let ys: Vec<f64> = rows.iter().map(|r| r.y).collect();
        assert_eq!((height, ys), (3.4, vec![2.9, 1.9, 0.5]));
        let svg = render(&c);
        assert!(!text_tags(&svg, "pseudo readings")[0].contains(RED));
        assert!(has_text(&svg, "below (see note)"));
        assert!(svg.contains("bound, so they normally lie below"));
        assert!(
            !svg.contains("hill's geometry"),
            "no pseudo attitude, no note on it"
        );
        c.readings = Some(entry("pseudo readings", 1.6, 0.85, 1.17));
        let svg = render(&c);
        assert!(text_tags(&svg, "pseudo readings")[0].contains(RED));
        c.pseudo = Some(entry("pseudo attitude", 0.014, 0.9, 1.1));
        let (rows, height) = place(&c);
        assert!((height - 4.4).abs() < 1e-9, "{height}");
        let ys: Vec<f64> = rows.iter().map(|r| r.y).collect();
        let want = [3.9, 2.9, 1.5, 0.5];
        assert!(
            ys.iter().zip(want).all(|(y, w)| (y - w).abs() < 1e-9),
            "{ys:?}"
        );
    }
}
