//! Tests of the whole report: every panel and label drawn, the size of a long recording,
//! validation, atomic writes, degenerate inputs, and byte-identical output of fixed inputs.

use std::path::Path;

use super::fixtures::{
    Synthetic, assert_well_formed, captions, has_text, legend_labels, text_tags, tmp_leftovers,
};
use super::layout::Layout;
use super::style::{LEGEND_STATIC, STRIP_LABEL_PT, TITLE_ERROR, TITLE_TRUTH};

/// The SVG's height in pixels.
fn height(svg: &str) -> u32 {
    let h = svg.split("height=\"").nth(1).unwrap();
    h[..h.find('"').unwrap()].parse().unwrap()
}
use super::{ReportData, persist, render_report, write_report};
use crate::formats::testutil;

#[test]
fn renders_every_panel_title_and_legend_label() {
    let s = Synthetic::new(3000);
    let dir = testutil::dir();
    let path = dir.path().join("out/report.svg");
    write_report(&path, &s.data(true)).unwrap();
    let svg = std::fs::read_to_string(&path).unwrap();
    assert_well_formed(&svg);
    for title in captions(false, true) {
        assert!(has_text(&svg, &title), "missing panel {title:?}");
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
    for title in captions(false, false) {
        assert!(has_text(&without, &title), "missing panel {title:?}");
    }
    for title in [TITLE_TRUTH, TITLE_ERROR] {
        assert!(
            !without.contains(title),
            "truth panel {title:?} drawn without truth"
        );
    }
    assert!(!without.contains("truth"));
    for label in legend_labels(false) {
        assert!(has_text(&without, &label), "missing legend {label:?}");
    }
    assert_eq!(height(&without), Layout::new(false, false).height());
    assert!(height(&with) > height(&without) + 500);
}

#[test]
fn the_noise_row_comes_after_the_sigma_and_the_noise_classes_run_along_every_time_panel() {
    let s = Synthetic::new(3000);
    let svg = render_report(&s.data_with_noise(true)).unwrap();
    assert_well_formed(&svg);
    for title in captions(true, true) {
        assert!(has_text(&svg, &title), "missing panel {title:?}");
    }
    for label in legend_labels(true) {
        assert!(has_text(&svg, &label), "missing legend {label:?}");
    }
    assert_eq!(height(&svg), Layout::new(true, true).height());
    // Nine time panels: three angles, magnetometer, gyroscope, against the truth, three errors.
    let strip_font = format!("font-size=\"{}\"", STRIP_LABEL_PT / 1.24);
    let in_strips = |name: &str| {
        text_tags(&svg, name)
            .iter()
            .filter(|t| t.contains(&strip_font))
            .count()
    };
    assert_eq!(in_strips("track"), 9);
    assert_eq!(in_strips("flight"), 9);
    assert_eq!(
        text_tags(&svg, "noise class").len(),
        9,
        "a legend entry per panel"
    );
    assert!(has_text(&svg, "ABOVE"), "the class outside its band");
    assert!(has_text(&svg, "± 0.00062 rad/s"), "the noise σ");
    assert!(!svg.contains("NaN") && !svg.contains("inf"));
}

#[test]
fn a_strip_with_an_unknown_category_is_an_error_naming_it() {
    let mut s = Synthetic::new(100);
    s.strips[0].intervals[1].category = 7;
    let e = render_report(&s.data_with_noise(false))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("`noise class`") && e.contains("category 7") && e.contains("4 categories"),
        "{e}"
    );
}

#[test]
fn a_ten_minute_recording_stays_small() {
    let s = Synthetic::new(60_000);
    let svg = render_report(&s.data_with_noise(true)).unwrap();
    assert_well_formed(&svg);
    let short = render_report(&Synthetic::new(6_000).data_with_noise(true)).unwrap();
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
        magnetic_disturbances: &[],
        mag_measured: &one,
        mag_estimated: &one,
        gyro_corrected: &zero,
        initial_attitude_std_deg: &[],
        parameters: &[],
        truth_deg: Some(&one),
        strips: &[],
        noise: None,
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
    assert!(!svg.contains("NaN") && !svg.contains("inf"));
}

/// SHA-256 of the reports of fixed inputs, recorded from the single-file `report.rs` before it
/// was split into modules: the split (and anything after it that leaves these inputs alone)
/// must render them byte for byte as before. (The inputs come from `sin`, so another
/// platform's libm could move a pixel and the hashes with it; CI runs on this one.)
#[test]
fn fixed_inputs_render_byte_identical_to_the_recorded_reports() {
    let s = Synthetic::new(3000);
    let mut holes = Synthetic::new(1000);
    for i in (0..1000).step_by(7) {
        holes.attitude[i][1] = f64::NAN;
        holes.mag_measured[i][2] = f64::NAN;
        holes.gyro[i] = [f64::NAN; 3];
    }
    holes.parameters[1].1 = None;
    let cases = [
        ("with truth", s.data(true), RECORDED[0]),
        ("without truth", s.data(false), RECORDED[1]),
        ("with gaps", holes.data(true), RECORDED[2]),
    ];
    let mut wrong = Vec::new();
    for (name, data, recorded) in cases {
        let hash = crate::formats::provenance::sha256_hex(render_report(&data).unwrap().as_bytes());
        if hash != recorded {
            wrong.push(format!("{name}: {hash}"));
        }
    }
    assert!(wrong.is_empty(), "changed reports: {wrong:?}");
}

const RECORDED: [&str; 3] = [
    "ce535f1f2fa4c0dcbd1a5890958aef8b1dee515d202a97c39ea492498d92cd4d",
    "2fcdbb66d7077269206f88082b6dcb807a0ae6ca1e0131686131988abf7debd9",
    "aa3089ba13a2f9200545c1affb0033605025fa3ce297eb3a87b90990cca0a2d4",
];

/// Writes an example report where `TELEMARK_REPORT_EXAMPLE` points (to look at it).
#[test]
fn example_report_for_inspection() {
    let Some(path) = std::env::var_os("TELEMARK_REPORT_EXAMPLE") else {
        return;
    };
    let s = Synthetic::new(6000);
    write_report(Path::new(&path), &s.data_with_noise(true)).unwrap();
    let mut p = std::path::PathBuf::from(&path);
    p.set_extension("long.svg");
    write_report(&p, &Synthetic::new(60_000).data_with_noise(true)).unwrap();
}

#[test]
fn a_report_with_nan_holes_renders_without_nan() {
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
