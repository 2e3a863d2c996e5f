//! Which estimates are the two skis of one jump, and how their clocks relate.
//!
//! The manifest's `athlete`, `jump` and `ski` pair a left and a right recording (a jump of a
//! session recording by its position in the session). The two sensors run on clocks of their
//! own, started by hand seconds apart, so the right ski's attitude is found on the left's time
//! axis from the jump itself: both skis follow the in-run track, so their pitch through the
//! transition curve, the table and the take-off is the same curve, shifted by the clocks'
//! offset. The offset is the shift that best overlays the two pitch curves over the 4 s before
//! and 0.5 s after the take-off, less a constant (an estimate's pitch error is nearly constant
//! over seconds, and must not move the alignment): a search on the sample grid around the
//! difference of the two take-off times, then a golden-section refinement between samples.
//!
//! A clock drift (tens of ppm) changes the offset by 50 µs per second at 50 ppm: over the
//! 5 s from the transition to the landing it moves it by 0.25 ms, far below what the
//! alignment resolves, so the offset is found at the jump and held constant through it; the
//! drift itself cannot be measured from one jump (see README).

use super::inputs::{Attitude, Estimate};

/// Left or right ski.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Ski {
    Left,
    Right,
}

impl Ski {
    /// `left`/`l` or `right`/`r`, in any case.
    pub fn parse(text: &str) -> Option<Ski> {
        match text.trim().to_lowercase().as_str() {
            "left" | "l" => Some(Ski::Left),
            "right" | "r" => Some(Ski::Right),
            _ => None,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Ski::Left => "left",
            Ski::Right => "right",
        }
    }
}

/// The estimates of one jump: at most one per ski, with what kept a partner away.
#[derive(Debug, Clone)]
pub struct JumpGroup {
    pub athlete: String,
    /// `j07` for the manifest's jump 7; `s02` for the second jump of a session recording
    /// (`j07-s02` with both).
    pub jump: String,
    /// `athlete-1-j07`: the folder under `OUT/jumps/`.
    pub folder: String,
    pub left: Option<Estimate>,
    pub right: Option<Estimate>,
    pub notes: Vec<String>,
}

/// The jump label of an estimate, if the manifest says which jump it is.
fn jump_label(e: &Estimate) -> Option<String> {
    match (e.entry.jump, e.jump_in_recording) {
        (Some(j), None) => Some(format!("j{j:02}")),
        (Some(j), Some(s)) => Some(format!("j{j:02}-s{s:02}")),
        (None, Some(s)) => Some(format!("s{s:02}")),
        (None, None) => None,
    }
}

/// Lower case, letters and digits kept, every other run of characters one `-`.
fn slug(text: &str) -> String {
    let mut s = String::new();
    for c in text.chars() {
        if c.is_alphanumeric() {
            s.extend(c.to_lowercase());
        } else if !s.ends_with('-') {
            s.push('-');
        }
    }
    let s = s.trim_matches('-').to_owned();
    if s.is_empty() {
        "unnamed".to_owned()
    } else {
        s
    }
}

/// Groups the estimates into jumps, in the order of their first estimate in the manifest. An
/// estimate without athlete, jump or a known ski, or a second one for the same ski of a jump,
/// becomes a jump of its own with a note saying why it has no partner.
pub fn group(estimates: Vec<Estimate>) -> Vec<JumpGroup> {
    let mut groups: Vec<JumpGroup> = Vec::new();
    let mut folders: std::collections::HashMap<String, (String, String)> = Default::default();
    for e in estimates {
        let ski = e.entry.ski.as_deref().and_then(Ski::parse);
        let (Some(athlete), Some(jump), Some(ski)) = (e.entry.athlete.clone(), jump_label(&e), ski)
        else {
            let missing = [
                e.entry.athlete.is_none().then_some("athlete"),
                jump_label(&e).is_none().then_some("jump"),
                ski.is_none().then_some("ski (left or right)"),
            ];
            let missing: Vec<&str> = missing.into_iter().flatten().collect();
            let note = format!(
                "{}: the manifest gives no {}, so it has no partner",
                e.id,
                missing.join(", ")
            );
            let (athlete, folder, jump) = (
                e.entry
                    .athlete
                    .clone()
                    .unwrap_or_else(|| "(no athlete)".into()),
                slug(&e.id),
                e.id.clone(),
            );
            let (left, right) = match ski {
                Some(Ski::Right) => (None, Some(e)),
                _ => (Some(e), None),
            };
            groups.push(JumpGroup {
                athlete,
                jump,
                folder,
                left,
                right,
                notes: vec![note],
            });
            continue;
        };
        let mut folder = format!("{}-{jump}", slug(&athlete));
        // Two athletes whose names give one folder name keep apart.
        while folders
            .get(&folder)
            .is_some_and(|owner| owner != &(athlete.clone(), jump.clone()))
        {
            folder.push('+');
        }
        folders.insert(folder.clone(), (athlete.clone(), jump.clone()));
        let found = groups
            .iter_mut()
            .find(|g| g.athlete == athlete && g.jump == jump && g.folder == folder);
        let group = match found {
            Some(g) => g,
            None => {
                groups.push(JumpGroup {
                    athlete: athlete.clone(),
                    jump: jump.clone(),
                    folder,
                    left: None,
                    right: None,
                    notes: Vec::new(),
                });
                groups.last_mut().expect("just pushed")
            }
        };
        let slot = match ski {
            Ski::Left => &mut group.left,
            Ski::Right => &mut group.right,
        };
        match slot {
            None => *slot = Some(e),
            Some(first) => group.notes.push(format!(
                "{}: a second {} ski for {athlete}, {jump} (after {}); left out",
                e.id,
                ski.name(),
                first.id
            )),
        }
    }
    for g in &mut groups {
        for (ski, slot, other) in [
            (Ski::Left, &g.left, &g.right),
            (Ski::Right, &g.right, &g.left),
        ] {
            if slot.is_none() && other.is_some() && g.notes.is_empty() {
                g.notes.push(format!(
                    "no {} ski in the manifest for this jump",
                    ski.name()
                ));
            }
        }
    }
    groups
}

/// The offset between the two skis' clocks found on the jump.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClockFit {
    /// The right ski's clock minus the left's at the take-off, s, and its σ: the take-offs'
    /// difference, or the pitch curves' shift where the two disagree.
    pub offset_s: f64,
    pub offset_std_s: f64,
    /// The right take-off minus the left, s.
    pub takeoff_offset_s: f64,
    /// The shift that best overlays the pitch curves, s, and its σ (from the overlay's
    /// residuals: a lower bound, see [`pitch_shift_std`]).
    pub pitch_offset_s: f64,
    pub pitch_offset_std_s: f64,
    /// RMS of the overlaid pitch curves' difference (less its mean), degrees.
    pub residual_deg: f64,
    /// Left-ski samples the fit used.
    pub samples: usize,
    /// The best shift lay at the edge of the searched range: the take-off times disagree.
    pub at_edge: bool,
    /// The take-offs' difference and the pitch curves' shift agree within 3 (σ₁ + σ₂); when
    /// they do not, a take-off is taken to be wrong and the offset is the pitch curves' alone.
    pub agree: bool,
}

/// Seconds before and after the left take-off over which the pitch curves are overlaid.
pub const ALIGN_BEFORE_S: f64 = 4.0;
pub const ALIGN_AFTER_S: f64 = 0.5;
/// How far from the take-offs' difference the offset is searched, s.
pub const SEARCH_S: f64 = 1.0;
/// σ of one ski's take-off time, s: the phase detector's error on simulated jumps (README,
/// "Phase detection": at most 5 ms, 2.3 ms on average), and never below what a sample grid
/// resolves (`interval / √12`); a phases file is trusted as much.
pub const TAKEOFF_STD_S: f64 = 0.003;
/// The residuals' autocorrelation is summed over this many seconds of lags.
pub const RESIDUAL_LAGS_S: f64 = 0.5;

/// The clock offset of `right` against `left` (its time = left's + offset) from the two
/// take-off times, checked against the shift that best overlays the pitch curves around them
/// (searched within [`SEARCH_S`] of `takeoff_right - takeoff_left`).
///
/// The take-offs are the sharper mark: on 20 simulated jumps at 100 Hz their difference was
/// 4.6 ms RMS from the truth (9 ms at worst), the pitch curves' shift 6.4 ms (14.5 ms), limited
/// by the estimates' pitch errors varying by ~0.1° through the transition. So the pitch curves
/// do not move the offset; they catch a take-off detected at the wrong place, and replace it.
///
/// # Errors
/// Too few samples around the take-off to overlay.
pub fn align(
    left: &Attitude,
    right: &Attitude,
    takeoff_left: f64,
    takeoff_right: f64,
) -> Result<ClockFit, String> {
    let window: Vec<(f64, f64)> = left
        .time
        .iter()
        .zip(&left.angles)
        .filter(|(t, _)| {
            (takeoff_left - ALIGN_BEFORE_S..=takeoff_left + ALIGN_AFTER_S).contains(*t)
        })
        .map(|(&t, a)| (t, a[1]))
        .collect();
    if window.len() < 20 {
        return Err(format!(
            "only {} samples of the left ski within {ALIGN_BEFORE_S} s before and {ALIGN_AFTER_S} s after its take-off",
            window.len()
        ));
    }
    let misfit = |offset: f64| -> Option<f64> {
        let mut d = Vec::with_capacity(window.len());
        for &(t, pitch) in &window {
            d.push(pitch - right.at(t + offset)?.angles[1]);
        }
        let mean = d.iter().sum::<f64>() / d.len() as f64;
        Some(d.iter().map(|x| (x - mean).powi(2)).sum())
    };
    let takeoff_offset = takeoff_right - takeoff_left;
    let step = left.sample_interval().min(right.sample_interval());
    if step.is_nan() || step <= 0.0 {
        return Err("the recordings have no sample interval".into());
    }
    let n = (SEARCH_S / step).ceil() as i64;
    let (best_k, _) = (-n..=n)
        .filter_map(|k| misfit(takeoff_offset + k as f64 * step).map(|m| (k, m)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .ok_or("the right ski's recording does not cover the left's take-off")?;
    let best = takeoff_offset + best_k as f64 * step;
    let pitch_offset = golden_section(
        |x| misfit(x).unwrap_or(f64::INFINITY),
        best - step,
        best + step,
        1e-6,
    );
    let sse = misfit(pitch_offset).unwrap_or(f64::NAN);
    let pitch_offset_std = pitch_shift_std(&window, right, pitch_offset, step);
    let takeoff_std = TAKEOFF_STD_S.max(step / 12f64.sqrt()) * 2f64.sqrt();
    let agree = (pitch_offset - takeoff_offset).abs() <= 3.0 * (pitch_offset_std + takeoff_std);
    let (offset_s, offset_std_s) = if agree {
        (takeoff_offset, takeoff_std)
    } else {
        (pitch_offset, pitch_offset_std)
    };
    Ok(ClockFit {
        offset_s,
        offset_std_s,
        takeoff_offset_s: takeoff_offset,
        pitch_offset_s: pitch_offset,
        pitch_offset_std_s: pitch_offset_std,
        residual_deg: (sse / window.len() as f64).sqrt(),
        samples: window.len(),
        at_edge: best_k.abs() == n,
        agree,
    })
}

/// The σ of the pitch curves' best shift from the overlay's residuals `r_k`: the shift moves by
/// `Σ w_k r_k`, `w_k = q_k / Σ q²` with `q` the right ski's pitch rate (less its mean) at the
/// aligned times, and its variance is summed with the residuals' autocovariance over
/// [`RESIDUAL_LAGS_S`] (Bartlett weights: an estimate's pitch error is smooth). A lower bound:
/// the part of a pitch error shaped like the pitch rate is absorbed into the shift and left out
/// of the residuals (3.4× too small on simulated jumps).
fn pitch_shift_std(window: &[(f64, f64)], right: &Attitude, offset: f64, step: f64) -> f64 {
    let h = 0.5 * step;
    let pairs: Vec<(f64, f64)> = window
        .iter()
        .filter_map(|&(t, left_pitch)| {
            let a = right.at(t + offset - h)?.angles[1];
            let b = right.at(t + offset + h)?.angles[1];
            let d = left_pitch - right.at(t + offset)?.angles[1];
            Some(((b - a) / (2.0 * h), d))
        })
        .collect();
    let n = pairs.len() as f64;
    let centred = |pick: fn(&(f64, f64)) -> f64| -> Vec<f64> {
        let mean = pairs.iter().map(pick).sum::<f64>() / n;
        pairs.iter().map(|p| pick(p) - mean).collect()
    };
    let (rate, residual) = (centred(|p| p.0), centred(|p| p.1));
    let information: f64 = rate.iter().map(|q| q * q).sum();
    let u: Vec<f64> = rate
        .iter()
        .zip(&residual)
        .map(|(q, r)| q * r / information)
        .collect();
    let lags = (RESIDUAL_LAGS_S / step).round() as usize;
    let mut variance: f64 = u.iter().map(|x| x * x).sum();
    for k in 1..=lags.min(u.len().saturating_sub(1)) {
        let weight = 1.0 - k as f64 / (lags + 1) as f64;
        variance += 2.0 * weight * u[k..].iter().zip(&u).map(|(a, b)| a * b).sum::<f64>();
    }
    // Floored at the golden-section tolerance: exactly overlaid curves still pin the shift
    // only that far.
    variance.max(0.0).sqrt().max(1e-6)
}

/// The minimum of a unimodal `f` on `[a, b]`, to within `tolerance`.
fn golden_section(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64, tolerance: f64) -> f64 {
    let ratio = (5f64.sqrt() - 1.0) / 2.0;
    let mut c = b - ratio * (b - a);
    let mut d = a + ratio * (b - a);
    let (mut fc, mut fd) = (f(c), f(d));
    while b - a > tolerance {
        if fc < fd {
            b = d;
            d = c;
            fd = fc;
            c = b - ratio * (b - a);
            fc = f(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + ratio * (b - a);
            fd = f(d);
        }
    }
    0.5 * (a + b)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A pitch curve like the in-run's: −35° on the ramp, a minimum-jerk blend to −10.5° over
    /// the transition, the table, then a rise after the take-off at 10 s.
    fn pitch(t: f64) -> f64 {
        let blend = |s: f64| {
            let s = s.clamp(0.0, 1.0);
            s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)
        };
        -35.0 + 24.5 * blend((t - 7.6) / 1.6) + 8.0 * blend((t - 10.0) / 0.8)
    }

    fn series(offset: f64, bias: f64, rate: f64) -> Attitude {
        let n = (20.0 * rate) as usize;
        let time: Vec<f64> = (0..n).map(|k| offset + k as f64 / rate).collect();
        Attitude {
            angles: time
                .iter()
                .map(|t| [0.0, pitch(t - offset) + bias, 0.0])
                .collect(),
            std: vec![[0.5; 3]; n],
            time,
        }
    }

    #[test]
    fn finds_a_known_offset_between_samples_despite_a_pitch_bias() {
        let left = series(0.0, 0.0, 100.0);
        for offset in [-4.2373, 0.0, 0.004, 3.91234] {
            let right = series(offset, 0.7, 100.0);
            // The take-offs 30 ms off, a take-off detected at the wrong place: outside 3 σ of
            // both, so the pitch curves replace them.
            let fit = align(&left, &right, 10.0, 10.03 + offset).unwrap();
            assert!(!fit.agree);
            assert!(
                (fit.offset_s - offset).abs() < 2e-4,
                "offset {offset}: found {}",
                fit.offset_s
            );
            assert!(!fit.at_edge);
            assert!(fit.residual_deg < 0.01, "{}", fit.residual_deg);
            assert!(
                (fit.pitch_offset_s - offset).abs() < 2e-4,
                "pitch offset {offset}: found {}",
                fit.pitch_offset_s
            );
        }
    }

    #[test]
    fn agreeing_take_offs_give_the_offset() {
        let left = series(0.0, 0.0, 100.0);
        let right = series(1.5, 0.3, 100.0);
        let fit = align(&left, &right, 10.0, 11.504).unwrap();
        assert!(fit.agree);
        assert!((fit.offset_s - 1.504).abs() < 1e-12);
        assert!((fit.offset_std_s - TAKEOFF_STD_S * 2f64.sqrt()).abs() < 1e-12);
        assert!((fit.pitch_offset_s - 1.5).abs() < 2e-4);
    }

    #[test]
    fn flags_a_best_shift_at_the_edge_of_the_search() {
        let left = series(0.0, 0.0, 100.0);
        let right = series(2.5, 0.0, 100.0);
        let fit = align(&left, &right, 10.0, 10.0).unwrap();
        assert!(fit.at_edge);
    }

    #[test]
    fn golden_section_finds_a_parabola_minimum() {
        let x = golden_section(|x| (x - 0.123).powi(2), -1.0, 1.0, 1e-9);
        assert!((x - 0.123).abs() < 1e-8);
    }

    #[test]
    fn parses_skis_and_slugs_names() {
        assert_eq!(Ski::parse(" Left"), Some(Ski::Left));
        assert_eq!(Ski::parse("R"), Some(Ski::Right));
        assert_eq!(Ski::parse("middle"), None);
        assert_eq!(slug("Athlete 1 (Jürgen)"), "athlete-1-jürgen");
        assert_eq!(slug("--"), "unnamed");
    }
}
