//! Panel (b)'s shading of the magnetic disturbances (issue 15): the stretches whose
//! magnetometer readings the estimate flagged and left out, so that a reader sees where the
//! measured field departs from the estimated one on purpose.

use plotters::prelude::*;
use plotters::style::full_palette::PURPLE_200;

use super::layout::{Chart, DrawResult};
use super::legend::{Legend, Symbol};

pub(super) const LEGEND_DISTURBED: &str = "disturbed, left out";

fn fill() -> ShapeStyle {
    PURPLE_200.mix(0.45).filled()
}

/// Shades `spans` (s, already clipped to the chart's time range) over the chart's height.
pub(super) fn draw<'b: 'c, 'c>(
    chart: &mut Chart<'c, 'b>,
    spans: &[(f64, f64)],
    legend: &mut Legend,
) -> DrawResult {
    if spans.is_empty() {
        return Ok(());
    }
    let y = chart.y_range();
    chart.draw_series(
        spans
            .iter()
            .map(|&(a, b)| Rectangle::new([(a, y.start), (b, y.end)], fill())),
    )?;
    legend.push(LEGEND_DISTURBED, Symbol::Fill(fill()));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::fixtures::{Synthetic, has_text};
    use super::super::render_report;
    use super::super::style::{TITLE_MAG, lettered};
    use super::*;

    /// The fill of a shaded span as the SVG backend writes it.
    fn shaded(svg: &str) -> usize {
        let RGBColor(r, g, b) = PURPLE_200;
        svg.matches(&format!("fill=\"#{r:02X}{g:02X}{b:02X}\""))
            .count()
    }

    #[test]
    fn disturbances_are_shaded_in_the_magnetometer_panel_with_a_legend() {
        let s = Synthetic::new(2000);
        let end = s.time[s.time.len() - 1];
        let clean = render_report(&s.data(true)).unwrap();
        assert!(has_text(&clean, &lettered('b', TITLE_MAG)));
        assert!(!has_text(&clean, LEGEND_DISTURBED));
        assert_eq!(shaded(&clean), 0);

        // Two spans inside, one reaching past the end (clipped), and three that cannot be
        // drawn: inverted, outside the recording, not finite.
        let spans = [
            [0.1 * end, 0.15 * end],
            [0.6 * end, 0.62 * end],
            [0.95 * end, 2.0 * end],
            [0.5 * end, 0.4 * end],
            [2.0 * end, 3.0 * end],
            [f64::NAN, 0.3 * end],
        ];
        let mut data = s.data(true);
        data.magnetic_disturbances = &spans;
        let svg = render_report(&data).unwrap();
        assert!(has_text(&svg, LEGEND_DISTURBED));
        // Once per drawable span in panel (b) and once in its legend: not in other panels.
        assert_eq!(shaded(&svg), 3 + 1);
        assert!(!svg.contains("NaN") && !svg.contains("inf"));
    }
}
