//! Automatic phase detection (issue #6): the in-run start, transition start, table start,
//! take-off, landing and static windows of a raw, uncalibrated ski IMU recording, with a
//! consistency check that refuses doubtful recordings instead of guessing.
//!
//! # Input conventions
//! The sensor axes are the ski's (x to the tip, y right, z down; paper, Conventions), time in s,
//! gyro in rad/s, accelerometer specific force in m/s² (−g on z when level at rest), magnetometer
//! in any unit (only its variation and the shape of its change are used). Nothing is calibrated: the gyro bias (up to tens of
//! °/s), the magnetometer errors and the noise levels are unknown and are never needed.
//!
//! # Method
//! 1. **Noise floors** ([`Confidence::gyro_noise`]). For every axis of the three sensors, the
//!    standard deviation over a sliding window ([`DetectSettings::quiet_window`]); the floor is
//!    the level of the quietest cluster of windows (the median of the windows up to twice the
//!    2 % quantile). It is a property of the recording, not a constant.
//! 2. **Static windows.** A window is quiet when every axis of gyro, accelerometer and
//!    magnetometer varies by at most [`DetectSettings::quiet_factor`] × its floor, and the
//!    mean specific force has the magnitude of gravity within
//!    [`DetectSettings::gravity_tolerance`] (rejects the straight in-run ramp, whose rates may
//!    be zero but whose specific force is only g·cos γ). A sample is static when the whole window
//!    centred on it is quiet (this erodes each window by half a window at a motion edge, so a
//!    detected window lies inside the true one even when the motion fades out below the noise);
//!    stretches of at least [`DetectSettings::min_static`] are kept.
//! 3. **Flight candidates**: at least [`DetectSettings::min_free_fall`] with specific force below
//!    [`DetectSettings::free_fall`] · g (right after take-off the jumper is near free fall; no
//!    phase on the ground comes close).
//! 4. **Take-off**: the maximum-likelihood change point of the accelerometer (each segment its
//!    own mean and variance per axis) around the candidate's start — the table's load and
//!    vibration end at the sample the skis leave the snow.
//! 5. **Landing**: the first impact spike above [`DetectSettings::impact`] · g after the
//!    take-off, refined by the same change point between flight and ground before it.
//! 6. **Transition and table**: the pitch-rate hump in gyro y before the take-off (modules
//!    `profile`, `transition`, `refine`). The rate through a curve is its curvature times the
//!    speed, so each end of the hump is kinked (the curvature jumps, as at a circular arc's ends
//!    or a clothoid's sharp end), or eases in linearly (a clothoid's start, a cubic slope) or
//!    quadratically (a C² easement such as a minimum-jerk profile). Nine end combinations, each
//!    with a constant or a bounded linear factor (the speed gain), are fitted with local bias in
//!    closed form on a coarse-to-fine grid of start and duration. The minimum-jerk profile is
//!    kept unless another fits clearly better ([`DetectSettings::min_shape_evidence`]): being
//!    rigid, it times even its eased ends from the whole hump's shape. Otherwise an end is kinked
//!    where a profile with a significant jump there ([`DetectSettings::min_kink_significance`])
//!    fits better than every eased one; a kink is sharp and the fit locates it. An eased end's
//!    time is not in the data to a few hundredths of a second (its rate stays below the gyro
//!    noise for the first 0.1-0.3 s), so it is placed at the outermost time any eased profile
//!    fitting within [`DetectSettings::eased_end_level`] σ² of the best allows: early at the
//!    start and late at the table, the harmless side (a pseudo pitch dropped, not put on a
//!    curved sample). Fitted ends are then refined jointly with the magnetometer (the field
//!    direction in the ski frame follows the same pitch profile from −γ to −α, with free scale and
//!    offset per axis) and the accelerometer's normal force on the first 80 % of the curve
//!    (g cos θ plus the centripetal v θ̇), each channel weighted by its own residual variance, Δ
//!    held near γ − α by a prior of [`DetectSettings::gyro_scale_prior`]. Transition start =
//!    hump start, table start = hump end; [`Confidence::transition_ends`] says which shape was
//!    fitted and [`Confidence::outer_bounds`] which boundaries are outer bounds.
//! 7. **In-run start**: the change point between the last static window before the transition
//!    (the skis resting in the track) and the sliding in-run; without such a window it is not
//!    observed and is set to the start of the stretch the fit checked to be straight ramp, with a
//!    warning.
//!
//! Take-off, landing and in-run start are reported midway between the last sample before the
//! change and the first after it (the unbiased choice; error at most half a sample interval).
//!
//! # Consistency check
//! A candidate with a landing and a positive pitch hump of at least half of γ − α, significant at
//! [`DetectSettings::min_significance`] standard errors, is a jump; it is accepted only if also
//! the pitch change matches γ − α within [`DetectSettings::pitch_tolerance`] (relative) or
//! [`DetectSettings::pitch_tolerance_abs`], the roll and yaw rotation during the transition are
//! at most [`DetectSettings::max_cross_rotation`] × (γ − α) (the skis are in the track), and the
//! table and flight durations are plausible (the transition's is bounded by the search itself). Otherwise the detection is
//! [`DetectError::Doubtful`], with every failed check in the message and a request for a phases
//! file. Candidates that are clearly no jump are reported as [`DetectWarning::NotAJump`].

mod candidate;
mod profile;
mod refine;
mod stats;
#[cfg(test)]
mod tests;
mod transition;

use std::fmt;
use std::ops::Range;

pub use crate::estimate::HillGeometry;
use crate::phases::PhaseTimes;

use candidate::Candidate;
pub use profile::TransitionEnd;
use stats::{Prefix, changepoint, noise_floor, rolling_std, window};

/// Thresholds of the detector. Each is a physical bound or a statistical factor, not a value of
/// a particular recording; the defaults are documented with their reasoning.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectSettings {
    /// Gravity, m/s² (the accelerometer's reading at rest).
    pub gravity: f64,
    /// Length of the sliding window for noise floors and static windows, s. 0.5 s holds ~50
    /// samples at 100 Hz, so a pure-noise window's std scatters by only ~10 %.
    pub quiet_window: f64,
    /// A window is quiet when each axis' std is at most this times its floor. With ≥ 50 samples
    /// noise alone exceeds 1.5 σ with probability < 10⁻⁶ (χ²₄₉ > 110).
    pub quiet_factor: f64,
    /// |mean specific force| must equal g within this fraction at rest: covers an uncalibrated
    /// accelerometer's scale and offset errors of a few percent, and rejects sliding on any slope
    /// steeper than ~20° (|f| = g·cos γ ≤ 0.94 g).
    pub gravity_tolerance: f64,
    /// Shortest static window reported, s (shorter rests give a poor bias guess).
    pub min_static: f64,
    /// Flight candidates: specific force below this fraction of g. Just after take-off only
    /// aerodynamic forces act, far below the jumper's weight; on the ground |f| ≳ g·cos(slope).
    pub free_fall: f64,
    /// Flight candidates last at least this long below `free_fall`, s.
    pub min_free_fall: f64,
    /// Landing impact: specific force above this many g (landings load the skis with 2-5 g).
    pub impact: f64,
    /// Plausible flight duration, s: from the smallest hills with γ ≥ 30° to ski flying.
    pub min_flight: f64,
    pub max_flight: f64,
    /// Plausible transition duration, s (transition curves of ~20-120 m at 18-28 m/s).
    pub min_transition: f64,
    pub max_transition: f64,
    /// Plausible table duration, s: FIS tables are ~0.25·v₀ m long, i.e. ~0.25 s at any speed;
    /// the bounds leave a wide margin either way.
    pub min_table: f64,
    pub max_table: f64,
    /// Straight ramp needed before the transition for the local bias, s.
    pub ramp_flank: f64,
    /// Longest straight ramp from the start stillness to the transition, s.
    pub max_ramp: f64,
    /// Accepted relative deviation of the fitted pitch change from γ − α: uncalibrated MEMS
    /// gyros have scale errors up to ~10 %, skis flex, sensors sit a little askew.
    pub pitch_tolerance: f64,
    /// … or this absolute deviation, rad, whichever is larger.
    pub pitch_tolerance_abs: f64,
    /// Roll and yaw rotation allowed during the transition, as a fraction of γ − α.
    pub max_cross_rotation: f64,
    /// Prior standard deviation of the gyro's scale error, for the pitch change in the timing
    /// refinement (uncalibrated MEMS gyros: a few percent).
    pub gyro_scale_prior: f64,
    /// The pitch hump must exceed this many standard errors of its fit.
    pub min_significance: f64,
    /// A transition end is fitted as a kink only when the pitch rate's jump there exceeds this
    /// many standard errors. The fit places the jump wherever it fits best, so under no kink its
    /// largest z over the hundreds of places tried is a scan statistic, which exceeds 4-5 only
    /// rarely; a kink accepted where the track eases in would put the boundary where the rate
    /// becomes visible, late at the start and early at the table.
    pub min_kink_significance: f64,
    /// The minimum-jerk profile (rigid, so it times even its eased ends from the whole hump's
    /// shape) is kept unless another profile of the family lowers the gyro fit's residual sum of
    /// squares by more than this many σ². The others have up to one more linear parameter and a
    /// choice among nine end combinations: under a minimum-jerk track the best of them gains a
    /// few σ² by fitting noise (χ² with 1-3 degrees of freedom is above 16 with probability
    /// ≲ 10⁻³).
    pub min_shape_evidence: f64,
    /// An eased transition end is placed at the outermost time of any eased profile whose
    /// residual sum of squares lies within this many σ² of the best fit: χ²₁ at 0.1 %, so the
    /// reported boundary is hardly ever inside the true one (where a pseudo pitch would be put on
    /// a curved sample), at the price of being early at the start and late at the table by what
    /// the data cannot resolve.
    pub eased_end_level: f64,
}

impl Default for DetectSettings {
    fn default() -> Self {
        Self {
            gravity: crate::sim::GRAVITY,
            quiet_window: 0.5,
            quiet_factor: 1.5,
            gravity_tolerance: 0.06,
            min_static: 1.0,
            free_fall: 0.5,
            min_free_fall: 0.3,
            impact: 1.5,
            min_flight: 1.0,
            max_flight: 10.0,
            min_transition: 0.4,
            max_transition: 3.5,
            min_table: 0.08,
            max_table: 1.0,
            ramp_flank: 0.5,
            max_ramp: 15.0,
            pitch_tolerance: 0.2,
            pitch_tolerance_abs: 2f64.to_radians(),
            max_cross_rotation: 0.25,
            gyro_scale_prior: 0.03,
            min_significance: 8.0,
            min_kink_significance: 5.0,
            min_shape_evidence: 16.0,
            eased_end_level: 10.83,
        }
    }
}

/// The figures the consistency check was made on.
#[derive(Debug, Clone, PartialEq)]
pub struct Confidence {
    /// Pitch change over the fitted transition, rad, and its standard error.
    pub pitch_change: f64,
    pub pitch_change_sd: f64,
    /// γ − α, rad.
    pub expected_pitch_change: f64,
    /// Largest |roll or yaw rotation| during the transition, rad.
    pub cross_rotation: f64,
    pub transition_duration: f64,
    pub table_duration: f64,
    pub flight_duration: f64,
    /// Noise floors of the gyro axes, rad/s.
    pub gyro_noise: [f64; 3],
    /// RMS residual of the transition fit, rad/s (≈ the gyro-y noise floor on a clean ramp).
    pub fit_rms: f64,
    /// Local gyro-y bias found by the transition fit, rad/s.
    pub ramp_gyro_bias: f64,
    /// Total duration of the static windows, s.
    pub static_duration: f64,
    /// How the fitted pitch-rate profile starts (at the ramp) and ends (at the table).
    pub transition_ends: [TransitionEnd; 2],
    /// Whether the transition start and the table start are outer bounds rather than fitted
    /// times: eased ends of a profile other than the minimum-jerk one, placed at the earliest
    /// start and the latest end the data allow.
    pub outer_bounds: [bool; 2],
}

/// Something the caller should know; the detection is still usable.
#[derive(Debug, Clone, PartialEq)]
pub enum DetectWarning {
    /// No static window: the gyro-bias guess of §3.4 will be 0.
    NoStaticWindow,
    /// The recording has no start stillness before the in-run; `inrun_start` is the start of the
    /// stretch verified to be straight ramp.
    InrunStartNotObserved { assumed: f64 },
    /// A low-force interval that is not a jump (for example skis dropped or thrown).
    NotAJump { time: f64, reason: String },
}

impl fmt::Display for DetectWarning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NoStaticWindow => write!(
                f,
                "no static window (skis at rest for ≥ the minimum): the gyro-bias guess will be 0"
            ),
            Self::InrunStartNotObserved { assumed } => write!(
                f,
                "the recording has no rest before the in-run; in-run start set to {assumed:.2} s, \
                 the start of the stretch checked to be straight ramp"
            ),
            Self::NotAJump { time, reason } => {
                write!(
                    f,
                    "low-force interval at {time:.2} s is not a jump: {reason}"
                )
            }
        }
    }
}

/// One jump's detection.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    pub phases: PhaseTimes,
    pub confidence: Confidence,
    pub warnings: Vec<DetectWarning>,
}

/// One jump of a longer recording: its samples and its detection.
#[derive(Debug, Clone, PartialEq)]
pub struct JumpSegment {
    /// Sample indices of the jump in the recording (from its start stillness, or its in-run, to
    /// the next jump's).
    pub samples: Range<usize>,
    pub detection: Detection,
}

/// Why no phases are returned. Every message ends by asking for a phases file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DetectError {
    #[error("invalid recording: {0}")]
    InvalidInput(String),
    #[error(
        "no ski jump found: {0}; give the phases in a phases file (with it, a sensor turned on \
         the ski is recognised and the axes that read it are named)"
    )]
    NoJump(String),
    #[error(
        "phase detection is doubtful for the jump taking off at {takeoff:.2} s: {}; check the \
         recording and hill, or give the phases in a phases file",
        reasons.join("; ")
    )]
    Doubtful { takeoff: f64, reasons: Vec<String> },
    #[error(
        "the recording holds {} jumps (take-offs at {}); split it with `split_jumps` or give the \
         phases in a phases file",
        takeoffs.len(),
        takeoffs.iter().map(|t| format!("{t:.2} s")).collect::<Vec<_>>().join(", ")
    )]
    SeveralJumps { takeoffs: Vec<f64> },
}

/// Detects the phases of a recording of one jump.
///
/// # Errors
/// [`DetectError::InvalidInput`] for inconsistent series, [`DetectError::NoJump`] when there is no
/// jump, [`DetectError::Doubtful`] when a jump fails the consistency check,
/// [`DetectError::SeveralJumps`] when there is more than one jump.
pub fn detect(
    time: &[f64],
    gyro: &[[f64; 3]],
    accel: &[[f64; 3]],
    mag: &[[f64; 3]],
    hill: HillGeometry,
    settings: &DetectSettings,
) -> Result<Detection, DetectError> {
    let mut jumps = split_jumps(time, gyro, accel, mag, hill, settings)?;
    if jumps.len() > 1 {
        return Err(DetectError::SeveralJumps {
            takeoffs: jumps.iter().map(|j| j.detection.phases.takeoff).collect(),
        });
    }
    // The only segment spans the whole recording, so it holds every static window.
    let jump = jumps.remove(0).detection;
    Ok(jump)
}

/// Splits a recording (for example the sensor left running through a training session) into its
/// jumps, each with its own phases and sample range. Segment `i` runs from the start of jump
/// `i`'s start stillness (or its in-run) to the start of jump `i + 1`'s, so the static windows
/// after a landing belong to that jump.
///
/// Low-force intervals that are clearly no jump are skipped and noted as
/// [`DetectWarning::NotAJump`] in the segment they fall in; a jump that fails the consistency
/// check fails the whole split ([`DetectError::Doubtful`] names its take-off), since every later
/// boundary would depend on it.
///
/// # Errors
/// As [`detect`], except that several jumps are the point.
pub fn split_jumps(
    time: &[f64],
    gyro: &[[f64; 3]],
    accel: &[[f64; 3]],
    mag: &[[f64; 3]],
    hill: HillGeometry,
    settings: &DetectSettings,
) -> Result<Vec<JumpSegment>, DetectError> {
    let expected = hill.gamma - hill.alpha;
    if !(expected > 0.0 && hill.gamma.is_finite()) {
        return Err(DetectError::InvalidInput(format!(
            "hill γ = {:.2}° must exceed α = {:.2}°",
            hill.gamma.to_degrees(),
            hill.alpha.to_degrees()
        )));
    }
    let s = Signals::new(time, gyro, accel, mag, settings)?;
    let statics = s.static_windows(settings);
    let mut found: Vec<(PhaseTimes, Confidence, Vec<DetectWarning>)> = Vec::new();
    let mut notes: Vec<DetectWarning> = Vec::new();
    let mut busy_until = f64::NEG_INFINITY;
    for start in s.free_fall_starts(settings) {
        if time[start] < busy_until {
            continue;
        }
        match s.candidate(start, hill, &statics, settings) {
            Candidate::Jump(phases, confidence, warnings) => {
                busy_until = phases.landing + s.quiet_window;
                found.push((*phases, *confidence, warnings));
            }
            Candidate::NotAJump { time, reason } => {
                notes.push(DetectWarning::NotAJump { time, reason })
            }
            Candidate::Doubtful { takeoff, reasons } => {
                return Err(DetectError::Doubtful { takeoff, reasons });
            }
        }
    }
    if found.is_empty() {
        let reason = if notes.is_empty() {
            format!(
                "no take-off (no {:.1} s with specific force below {:.2} g)",
                settings.min_free_fall, settings.free_fall
            )
        } else {
            notes
                .iter()
                .map(ToString::to_string)
                .collect::<Vec<_>>()
                .join("; ")
        };
        return Err(DetectError::NoJump(reason));
    }
    // Segment boundaries: where each jump's own recording starts.
    let starts: Vec<usize> = found
        .iter()
        .enumerate()
        .map(|(i, (p, _, _))| {
            if i == 0 {
                return 0;
            }
            let previous_landing = found[i - 1].0.landing;
            let from = statics
                .iter()
                .filter(|w| w.0 > previous_landing && (w.1 - p.inrun_start).abs() < s.quiet_window)
                .map(|w| w.0)
                .next_back()
                .unwrap_or(p.inrun_start);
            time.partition_point(|&t| t < from)
        })
        .collect();
    let n = time.len();
    Ok(found
        .into_iter()
        .enumerate()
        .map(|(i, (mut phases, mut confidence, mut warnings))| {
            let samples = starts[i]..starts.get(i + 1).copied().unwrap_or(n);
            let (t0, t1) = (time[samples.start], time[samples.end - 1]);
            phases.static_windows = statics
                .iter()
                .filter(|w| w.0 >= t0 && w.1 <= t1)
                .copied()
                .collect();
            confidence.static_duration = total(&phases.static_windows);
            if phases.static_windows.is_empty() {
                warnings.push(DetectWarning::NoStaticWindow);
            }
            warnings.extend(
                notes
                    .iter()
                    .filter(|w| matches!(w, DetectWarning::NotAJump { time, .. } if (t0..=t1).contains(time)))
                    .cloned(),
            );
            JumpSegment {
                samples,
                detection: Detection {
                    phases,
                    confidence,
                    warnings,
                },
            }
        })
        .collect())
}

fn total(windows: &[(f64, f64)]) -> f64 {
    windows.iter().map(|w| w.1 - w.0).sum()
}

/// The recording and what is derived from it once.
struct Signals<'a> {
    time: &'a [f64],
    gyro: &'a [[f64; 3]],
    accel: &'a [[f64; 3]],
    /// Median sample interval, s.
    dt: f64,
    quiet_window: f64,
    /// `quiet[k]`: the window centred on sample k is quiet.
    quiet: Vec<bool>,
    /// |specific force| averaged over ±50 ms.
    force: Vec<f64>,
    gyro_noise: [f64; 3],
    accel_noise: f64,
    mag: &'a [[f64; 3]],
}

impl<'a> Signals<'a> {
    fn new(
        time: &'a [f64],
        gyro: &'a [[f64; 3]],
        accel: &'a [[f64; 3]],
        mag: &'a [[f64; 3]],
        settings: &DetectSettings,
    ) -> Result<Self, DetectError> {
        let n = time.len();
        if gyro.len() != n || accel.len() != n || mag.len() != n {
            return Err(DetectError::InvalidInput(format!(
                "{n} times but {} gyro, {} accelerometer and {} magnetometer samples",
                gyro.len(),
                accel.len(),
                mag.len()
            )));
        }
        if n < 100 {
            return Err(DetectError::InvalidInput(format!("only {n} samples")));
        }
        if let Some(k) = time
            .windows(2)
            .position(|w| w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater))
        {
            return Err(DetectError::InvalidInput(format!(
                "time is not strictly increasing at sample {}",
                k + 1
            )));
        }
        let finite = |rows: &[[f64; 3]]| rows.iter().flatten().all(|v| v.is_finite());
        if !(time.iter().all(|t| t.is_finite()) && finite(gyro) && finite(accel) && finite(mag)) {
            return Err(DetectError::InvalidInput("non-finite sample".into()));
        }
        let mut steps: Vec<f64> = time.windows(2).map(|w| w[1] - w[0]).collect();
        steps.sort_by(f64::total_cmp);
        let dt = steps[steps.len() / 2];
        let h = ((settings.quiet_window / dt / 2.0).round() as usize).max(2);
        let axes = [gyro, accel, mag];
        let prefixes: Vec<Prefix> = axes
            .iter()
            .flat_map(|rows| (0..3).map(move |i| Prefix::new(rows.iter().map(move |r| r[i]))))
            .collect();
        let stds: Vec<Vec<f64>> = prefixes.iter().map(|p| rolling_std(p, n, h)).collect();
        let floors: Vec<f64> = stds.iter().map(|s| noise_floor(s)).collect();
        let g = settings.gravity;
        let quiet = (0..n)
            .map(|k| {
                let (a, b) = window(k, h, n);
                let still = (0..9).all(|c| {
                    stds[c][k] <= settings.quiet_factor * floors[c] + 1e-9 * (1.0 + floors[c])
                });
                // Mean specific force over the window (prefix means are relative to sample 0).
                let mean: f64 = (0..3)
                    .map(|i| (prefixes[3 + i].mean_var(a, b).0 + accel[0][i]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                still && (mean - g).abs() <= settings.gravity_tolerance * g
            })
            .collect();
        let norm = Prefix::new(
            accel
                .iter()
                .map(|a| (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()),
        );
        let norm0 = {
            let a = accel[0];
            (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
        };
        let hs = ((0.05 / dt).round() as usize).max(1);
        let force = (0..n)
            .map(|k| {
                let (a, b) = window(k, hs, n);
                norm.mean_var(a, b).0 + norm0
            })
            .collect();
        Ok(Self {
            time,
            gyro,
            accel,
            dt,
            quiet_window: settings.quiet_window,
            quiet,
            force,
            gyro_noise: [floors[0], floors[1], floors[2]],
            mag,
            accel_noise: floors[3..6].iter().copied().fold(0.0, f64::max),
        })
    }

    fn index(&self, t: f64) -> usize {
        self.time
            .partition_point(|&x| x < t)
            .min(self.time.len() - 1)
    }

    /// The time of a change first seen at sample `k`: it happened after sample `k − 1`, so the
    /// midpoint is the unbiased estimate (error at most half a sample interval).
    fn boundary(&self, k: usize) -> f64 {
        if k == 0 {
            self.time[0]
        } else {
            0.5 * (self.time[k - 1] + self.time[k])
        }
    }

    fn samples(&self, seconds: f64) -> usize {
        (seconds / self.dt).round() as usize
    }

    /// Runs of static samples of at least `min_static`, as `[first, last]` sample times.
    fn static_windows(&self, settings: &DetectSettings) -> Vec<(f64, f64)> {
        let mut out = Vec::new();
        let mut k = 0;
        let n = self.quiet.len();
        while k < n {
            if !self.quiet[k] {
                k += 1;
                continue;
            }
            let a = k;
            while k < n && self.quiet[k] {
                k += 1;
            }
            let (t0, t1) = (self.time[a], self.time[k - 1]);
            if t1 - t0 >= settings.min_static {
                out.push((t0, t1));
            }
        }
        out
    }

    /// First samples of the flight candidates.
    fn free_fall_starts(&self, settings: &DetectSettings) -> Vec<usize> {
        let limit = settings.free_fall * settings.gravity;
        let need = self.samples(settings.min_free_fall).max(1);
        let mut out = Vec::new();
        let mut k = 0;
        let n = self.force.len();
        while k < n {
            if self.force[k] >= limit {
                k += 1;
                continue;
            }
            let a = k;
            while k < n && self.force[k] < limit {
                k += 1;
            }
            if k - a >= need {
                out.push(a);
            }
        }
        out
    }

    fn var_floor(&self) -> f64 {
        (0.1 * self.accel_noise).powi(2).max(1e-12)
    }

    /// Change point of the accelerometer in samples `a..b`, as an absolute index.
    fn accel_change(&self, a: usize, b: usize) -> Option<usize> {
        changepoint(&self.accel[a..b], 3, self.var_floor()).map(|k| a + k)
    }
}
