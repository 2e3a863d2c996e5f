//! The report's dimensions, fonts, captions, legend labels and colours.

use plotters::style::RGBColor;
use plotters::style::full_palette::{
    BLUE_200, BLUE_800, BLUE_900, BROWN_200, GREEN_200, GREEN_800, GREEN_900, GREY_300,
    LIGHTBLUE_200, LIME_200, ORANGE_200, PURPLE_100, RED_200, RED_800, RED_900,
};

pub(super) const WIDTH: u32 = 1600;
pub(super) const TITLE_H: u32 = 60;
pub(super) const ANGLE_ROW_H: u32 = 215;
pub(super) const PANEL_H: u32 = 320;
pub(super) const ERROR_ROW_H: u32 = 190;
/// The row of the noise σ and the consistency check.
pub(super) const NOISE_ROW_H: u32 = 330;
/// Height of one strip along the bottom of a time chart, and its labels' font size.
pub(super) const STRIP_H: u32 = 17;
pub(super) const STRIP_LABEL_PT: f64 = 14.0;
/// Extra height of the first row of a panel, for its caption.
pub(super) const CAPTION_H: u32 = 34;
/// Right margin of every chart, where its legend goes.
pub(super) const LEGEND_W: i32 = 250;
pub(super) const Y_LABEL_W: u32 = 95;
pub(super) const FONT: &str = "sans-serif";
/// Font sizes as plotters takes them (the SVG backend writes size / 1.24 px).
pub(super) const CAPTION_PT: f64 = 22.0;
pub(super) const LABEL_PT: f64 = 17.0;
pub(super) const DESC_PT: f64 = 19.0;

pub(super) const ANGLES: [&str; 3] = ["roll", "pitch", "yaw"];
pub(super) const AXES: [&str; 3] = ["x", "y", "z"];

/// Panel (a)'s caption: the estimate, then what else the panel shows of this recording (one
/// without a hill has neither pseudo attitude measurements nor phases).
pub(super) fn angles_caption(pseudo: bool, phases: bool, static_windows: bool) -> String {
    let shown: Vec<&str> = [
        (true, "estimate ± 1σ"),
        (pseudo, "pseudo attitude measurements"),
        (phases, "phases"),
        (static_windows, "static windows"),
    ]
    .into_iter()
    .filter_map(|(on, part)| on.then_some(part))
    .collect();
    format!("Euler angles: {}", shown.join(", "))
}

/// Panel captions; [`lettered`] puts the panel's letter in front.
pub(super) const TITLE_MAG: &str = "Magnetometer: estimated vs measured";
pub(super) const TITLE_GYRO: &str = "Gyroscope corrected by the estimated bias";
pub(super) const TITLE_SIGMA: &str = "σ of the initial attitude";
/// The right half of the σ panel, which has no letter of its own.
pub(super) const TITLE_SIGMA_SENSOR: &str =
    "Relative σ of the sensor parameters (Cramér-Rao bounds)";
/// Share of the σ panel's width for the initial attitude's three bars.
pub(super) const ATTITUDE_SIGMA_SHARE: f64 = 0.3;
pub(super) const TITLE_NOISE_ESTIMATED: &str = "Noise σ, estimated ± Cramér-Rao σ";
pub(super) const TITLE_NOISE_FIXED: &str = "Noise σ used (not estimated)";
/// Share of the noise row's width for the table of the noise σ.
pub(super) const NOISE_TABLE_SHARE: f64 = 0.42;
pub(super) const TITLE_CONSISTENCY: &str = "Consistency of the noise, per class";
pub(super) const TITLE_TRUTH: &str = "Estimated vs true Euler angles";
pub(super) const TITLE_ERROR: &str =
    "Attitude error (estimate − truth, wrapped to ±180°) and the ±1σ band around zero";

/// `(e) title`.
pub(super) fn lettered(letter: char, title: &str) -> String {
    format!("({letter}) {title}")
}

pub(super) const LEGEND_BAND: &str = "±1σ";
pub(super) const LEGEND_PSEUDO: &str = "pseudo measurement";
pub(super) const LEGEND_STATIC: &str = "static window";
pub(super) const LEGEND_PHASE: &str = "phase boundary";
pub(super) const LEGEND_REL_STD: &str = "relative σ";
pub(super) const LEGEND_STD_DEG: &str = "σ [°]";
pub(super) const LEGEND_NO_BOUND: &str = "no bound (singular)";

/// Colours of the axes x, y, z (and of the angles roll, pitch, yaw): dark for lines, darker
/// for lines over a light one, light for what lies behind.
pub(super) fn dark(k: usize) -> RGBColor {
    [RED_800, GREEN_800, BLUE_800][k]
}
pub(super) fn darker(k: usize) -> RGBColor {
    [RED_900, GREEN_900, BLUE_900][k]
}
pub(super) fn light(k: usize) -> RGBColor {
    [RED_200, GREEN_200, BLUE_200][k]
}

/// Colour of category `k` of a strip: light enough for black labels, and the first grey like
/// the static windows (the noise class `still` is exactly the static windows).
pub(super) fn strip_colour(k: usize) -> RGBColor {
    const PALETTE: [RGBColor; 6] = [
        GREY_300,
        ORANGE_200,
        LIGHTBLUE_200,
        BROWN_200,
        LIME_200,
        PURPLE_100,
    ];
    PALETTE[k % PALETTE.len()]
}
