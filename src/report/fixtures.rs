//! Test inputs of the report: closed-form synthetic data and checks of the SVG text.

use std::path::Path;

use plotters::prelude::*;

use super::layout::{Area, DrawResult};
use super::style::{
    ANGLES, AXES, LEGEND_BAND, LEGEND_NO_BOUND, LEGEND_PHASE, LEGEND_PSEUDO, LEGEND_REL_STD,
    LEGEND_STATIC, LEGEND_STD_DEG, TITLE_CONSISTENCY, TITLE_ERROR, TITLE_GYRO, TITLE_MAG,
    TITLE_NOISE_ESTIMATED, TITLE_SIGMA, TITLE_SIGMA_SENSOR, TITLE_TRUTH, angles_caption, lettered,
};
use super::{Consistency, ConsistencyEntry, NoiseReport, NoiseSigma, ReportData, Strip};

/// Owned synthetic inputs from closed-form signals: a 10 s-scale "jump" with an in-run
/// pseudo measurement window, two static windows and four phase marks; with the noise, the
/// noise classes as a strip, estimated noise σ and a consistency check whose class `ground` is
/// above its band.
pub(super) struct Synthetic {
    pub(super) time: Vec<f64>,
    pub(super) attitude: Vec<[f64; 3]>,
    pub(super) std: Vec<[f64; 3]>,
    pub(super) pseudo: Vec<[f64; 3]>,
    pub(super) marks: Vec<(&'static str, f64)>,
    pub(super) windows: Vec<[f64; 2]>,
    pub(super) mag_measured: Vec<[f64; 3]>,
    pub(super) mag_estimated: Vec<[f64; 3]>,
    pub(super) gyro: Vec<[f64; 3]>,
    pub(super) initial_attitude: Vec<(String, Option<f64>)>,
    pub(super) parameters: Vec<(String, Option<f64>)>,
    pub(super) truth: Vec<[f64; 3]>,
    pub(super) strips: Vec<Strip>,
    pub(super) noise: NoiseReport,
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
                std::array::from_fn(|k| 0.3 * (time[i] * (k + 1) as f64).sin() + 0.05 * noise(i, k))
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
        let time_for_strip = time.clone();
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
            strips: vec![noise_classes(&time_for_strip, total)],
            noise: noise_report(),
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
            strips: &[],
            noise: None,
        }
    }

    /// [`Synthetic::data`] with the noise classes and the noise row.
    pub(super) fn data_with_noise(&self, truth: bool) -> ReportData<'_> {
        ReportData {
            strips: &self.strips,
            noise: Some(&self.noise),
            ..self.data(truth)
        }
    }
}

/// The noise classes of [`Synthetic`]: `still` in the static windows, `track` from the in-run
/// start to the take-off, `flight` to a landing at 62 %, `ground` elsewhere.
fn noise_classes(time: &[f64], total: f64) -> Strip {
    let class: Vec<usize> = time
        .iter()
        .map(|&t| {
            let f = t / total;
            if f <= 0.2 || f >= 0.9 {
                0
            } else if (0.3..0.55).contains(&f) {
                1
            } else if (0.55..0.62).contains(&f) {
                2
            } else {
                3
            }
        })
        .collect();
    let names = NOISE_CLASSES.map(String::from).to_vec();
    Strip::from_samples("noise class", names, time, &class)
}

pub(super) const NOISE_CLASSES: [&str; 4] = ["still", "track", "flight", "ground"];

pub(super) fn consistency_entry(
    label: &str,
    mean: f64,
    band: (f64, f64),
    dof: usize,
) -> ConsistencyEntry {
    ConsistencyEntry {
        label: label.into(),
        mean,
        lower: band.0,
        upper: band.1,
        degrees_of_freedom: dof,
    }
}

/// Estimated noise σ as a real jump gives them, and a check with `ground` above its band.
fn noise_report() -> NoiseReport {
    let sigma = |name: &str, unit: &str, value: f64, std: Option<f64>| NoiseSigma {
        name: name.into(),
        unit: unit.into(),
        value,
        std,
        at_bound: std.is_none(),
    };
    NoiseReport {
        fixed: None,
        sigmas: vec![
            sigma("gyro_noise@still", "rad/s", 0.049918857, Some(0.000623218)),
            sigma("gyro_noise@track", "rad/s", 0.049574178, Some(0.001141147)),
            sigma("gyro_noise@flight", "rad/s", 0.050564258, Some(0.001588001)),
            sigma("gyro_noise@ground", "rad/s", 0.050360253, Some(0.000678505)),
            sigma("mag_x_noise", "µT", 1.00729526, Some(0.0102332)),
            sigma("mag_y_noise", "µT", 1.00910334, Some(0.0102320)),
            sigma("mag_z_noise", "µT", 0.99462666, Some(0.0100457)),
            sigma("pseudo_attitude_noise", "°", 1.0, None),
        ],
        consistency: Consistency {
            band: 0.999,
            classes: vec![
                consistency_entry("still", 0.983, (0.943, 1.059), 6417),
                consistency_entry("track", 0.967, (0.896, 1.111), 1875),
                consistency_entry("flight", 1.033, (0.861, 1.151), 1032),
                consistency_entry("ground", 1.31, (0.938, 1.064), 5493),
            ],
            pseudo: Some(consistency_entry(
                "pseudo attitude",
                0.0138,
                (0.907, 1.099),
                2356,
            )),
            readings: None,
        },
    }
}

/// The panel captions in order, lettered.
pub(super) fn captions(noise: bool, truth: bool) -> Vec<String> {
    // The fixtures have pseudo measurements, phases and static windows.
    let angles = angles_caption(true, true, true);
    let mut titles = vec![angles.as_str(), TITLE_MAG, TITLE_GYRO, TITLE_SIGMA];
    if noise {
        titles.extend([TITLE_NOISE_ESTIMATED, TITLE_CONSISTENCY]);
    }
    if truth {
        titles.extend([TITLE_TRUTH, TITLE_ERROR]);
    }
    let mut c: Vec<String> = titles
        .iter()
        .zip('a'..)
        .map(|(t, letter)| lettered(letter, t))
        .collect();
    c.push(TITLE_SIGMA_SENSOR.to_owned());
    c
}

/// A small XML well-formedness check: balanced tags, quoted attributes, escaped text,
/// a single `<svg>` root.
pub(super) fn assert_well_formed(svg: &str) {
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

pub(super) fn legend_labels(truth: bool) -> Vec<String> {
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

pub(super) fn tmp_leftovers(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".tmp"))
        .collect()
}

/// The opening tags of the SVG's text elements that read exactly `text` (their style).
pub(super) fn text_tags<'s>(svg: &'s str, text: &str) -> Vec<&'s str> {
    let body = format!(">\n{text}\n</text>");
    svg.match_indices(&body)
        .map(|(i, _)| {
            let open = svg[..i].rfind("<text").expect("a text element");
            &svg[open..=i]
        })
        .collect()
}

/// The SVG of what `draw` draws on a white area of `width × height` pixels.
pub(super) fn render_on(width: u32, height: u32, draw: impl FnOnce(&Area) -> DrawResult) -> String {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (width, height)).into_drawing_area();
        root.fill(&WHITE).unwrap();
        draw(&root).unwrap();
        root.present().unwrap();
    }
    svg
}
