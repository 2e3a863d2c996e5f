//! What an estimation is given besides its model: the hill's geometry, the phases of the
//! jump on the recording's time axis (or their absence), and the recording's named channels.

use crate::phases::PhaseTimes;
use crate::sim::SimulatedJump;

/// Hill geometry from the hill certificate, rad.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HillGeometry {
    /// Gradient γ of the straight in-run ramp.
    pub gamma: f64,
    /// Gradient α of the take-off table.
    pub alpha: f64,
}

impl From<&crate::sim::Hill> for HillGeometry {
    fn from(h: &crate::sim::Hill) -> Self {
        Self {
            gamma: h.gamma,
            alpha: h.alpha,
        }
    }
}

/// Phase boundaries on the recording's time axis, s.
#[derive(Debug, Clone, PartialEq)]
pub struct Phases {
    /// From here the skis are in the in-run track on the straight ramp (pitch −γ).
    pub inrun_start: f64,
    /// Start of the transition curve (end of the straight ramp).
    pub transition_start: f64,
    /// Start of the straight take-off table (pitch −α).
    pub table_start: f64,
    /// Take-off: end of the table and of all pseudo measurements.
    pub takeoff: f64,
    /// Landing: end of the `flight` noise class; without it `flight` and `ground` are one class.
    pub landing: Option<f64>,
    /// Intervals `[start, end]` in which the sensor is at rest (for the gyro-bias guess, §3.4).
    pub static_windows: Vec<(f64, f64)>,
}

/// Which static window [`Phases::from_times`] takes as the skis' rest in the in-run track before
/// they start sliding. The simulator's and the detector's windows are made differently, so each
/// has its rule; both give the rest's start when there is such a rest, else the in-run start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TrackRest {
    /// The simulator's windows (the rule of [`Phases::from_simulated`]): its skis rest in the track
    /// at −γ from the first sample on when the first static window runs from `recording_start`
    /// (or earlier) to the in-run start (or later); `inrun_start` is then `recording_start`.
    FirstWindowFromRecordingStart { recording_start: f64 },
    /// Detected windows: they end up to half a quiet window before the motion starts, so a window
    /// ending less than 1 s before (or at) the in-run start is the rest in the track;
    /// `inrun_start` is then that window's start.
    WindowEndingAtInrun,
}

impl Phases {
    /// The phases as the estimator takes them, from the physical phase times. `inrun_start` is
    /// where the skis are first in the in-run track at the ramp's gradient: when they rest in the
    /// track before sliding (the window `rest` picks), the start of that rest; otherwise
    /// `times.inrun_start`, where they start sliding. The other boundaries and the static windows
    /// are taken as they are.
    pub fn from_times(times: &PhaseTimes, rest: TrackRest) -> Self {
        let inrun = times.inrun_start;
        let rest_start = match rest {
            TrackRest::FirstWindowFromRecordingStart { recording_start } => times
                .static_windows
                .first()
                .is_some_and(|&(a, b)| a <= recording_start && b >= inrun)
                .then_some(recording_start),
            TrackRest::WindowEndingAtInrun => times
                .static_windows
                .iter()
                .find(|w| w.1 <= inrun && inrun - w.1 < 1.0)
                .map(|w| w.0),
        };
        Self {
            inrun_start: rest_start.unwrap_or(inrun),
            transition_start: times.transition_start,
            table_start: times.table_start,
            takeoff: times.takeoff,
            landing: Some(times.landing),
            static_windows: times.static_windows.clone(),
        }
    }

    /// The phases of a recording without a jump (no hill, no pseudo attitude): only its rest
    /// windows; the jump's times are never reached (+∞), so every other sample is of the
    /// `motion` noise class.
    pub fn without_jump(static_windows: Vec<(f64, f64)>) -> Self {
        Self {
            inrun_start: f64::INFINITY,
            transition_start: f64::INFINITY,
            table_start: f64::INFINITY,
            takeoff: f64::INFINITY,
            landing: None,
            static_windows,
        }
    }

    /// Whether these are the phases of a jump (not [`Phases::without_jump`]).
    pub fn has_jump(&self) -> bool {
        self.takeoff.is_finite()
    }

    /// The phases of a simulated jump: [`Phases::from_times`] with
    /// [`TrackRest::FirstWindowFromRecordingStart`] from the first sample, so `inrun_start` is the
    /// recording's start whenever the simulator's first static window exists, otherwise the
    /// simulator's `inrun_start`.
    pub fn from_simulated(jump: &SimulatedJump) -> Self {
        let recording_start = jump.time.first().copied().unwrap_or(0.0);
        Self::from_times(
            &jump.phases,
            TrackRest::FirstWindowFromRecordingStart { recording_start },
        )
    }
}

/// One named channel of a recording.
#[derive(Debug, Clone, PartialEq)]
pub struct Channel {
    pub name: String,
    /// One value per sample; `NaN` marks a missing measurement (inputs must be complete).
    pub values: Vec<f64>,
    /// Per sample, whether the reading is saturated (clipped at the sensor's range), for an
    /// input: its value is then unknown beyond the clipped reading (see [`super::bridge`]). Empty:
    /// none.
    pub saturated: Vec<bool>,
    /// Per sample, whether the value is no new reading: a repeat of the one before (a logger
    /// that holds a slower sensor's last value) or, after bridging, an input's prediction. An
    /// input takes it as it is, a measurement leaves it out. Empty: none.
    pub held: Vec<bool>,
}

/// A recording: sample times and named channels (inputs and measured outputs).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Recording {
    /// s, strictly increasing.
    pub time: Vec<f64>,
    pub channels: Vec<Channel>,
}

impl Recording {
    pub fn new(time: Vec<f64>) -> Self {
        Self {
            time,
            channels: Vec::new(),
        }
    }

    /// Adds (or replaces) a channel.
    pub fn with_channel(mut self, name: &str, values: Vec<f64>) -> Self {
        self.channels.retain(|c| c.name != name);
        self.channels.push(Channel {
            name: name.to_owned(),
            values,
            saturated: Vec::new(),
            held: Vec::new(),
        });
        self
    }

    /// Marks the held samples of a channel (one flag per sample); no-op for a channel the
    /// recording does not have.
    pub fn with_held(mut self, name: &str, held: Vec<bool>) -> Self {
        if let Some(c) = self.channels.iter_mut().find(|c| c.name == name) {
            c.held = held;
        }
        self
    }

    /// Marks the saturated samples of a channel (one flag per sample); no-op for a channel the
    /// recording does not have.
    pub fn with_saturated(mut self, name: &str, saturated: Vec<bool>) -> Self {
        if let Some(c) = self.channels.iter_mut().find(|c| c.name == name) {
            c.saturated = saturated;
        }
        self
    }

    pub fn channel(&self, name: &str) -> Option<&[f64]> {
        self.channels
            .iter()
            .find(|c| c.name == name)
            .map(|c| c.values.as_slice())
    }

    pub fn len(&self) -> usize {
        self.time.len()
    }

    pub fn is_empty(&self) -> bool {
        self.time.is_empty()
    }

    /// The simulator's gyro (`gyro_x`, `gyro_y`, `gyro_z`), magnetometer (`mag_x`, `mag_y`,
    /// `mag_z`) and accelerometer (`acc_x`, `acc_y`, `acc_z`) as channels, named as in the
    /// shipped models.
    pub fn from_simulated(jump: &SimulatedJump) -> Self {
        let mut r = Self::new(jump.time.clone());
        for (series, sensor) in [
            (&jump.gyro, "gyro"),
            (&jump.mag, "mag"),
            (&jump.accel, "acc"),
        ] {
            for (i, axis) in ["x", "y", "z"].iter().enumerate() {
                r = r.with_channel(
                    &format!("{sensor}_{axis}"),
                    series.iter().map(|v| v[i]).collect(),
                );
            }
        }
        r
    }
}

impl Recording {
    /// A flawed simulated recording ([`crate::sim::with_flaws`]) as [`Recording::from_simulated`]
    /// gives its kept samples, the clipped gyro readings marked saturated.
    pub fn from_flawed(flawed: &crate::sim::FlawedJump) -> Self {
        let mut r = Self::from_simulated(&flawed.recording);
        for (i, axis) in ["x", "y", "z"].iter().enumerate() {
            let saturated: Vec<bool> = flawed.clipped.iter().map(|c| c[i]).collect();
            if saturated.contains(&true) {
                r = r.with_saturated(&format!("gyro_{axis}"), saturated);
            }
        }
        r
    }
}

/// The reference field of a simulated jump in the hill frame, as the constants `mag_ref_x`,
/// `mag_ref_y`, `mag_ref_z` of the shipped models.
pub fn simulated_constants(jump: &SimulatedJump) -> Vec<(&'static str, f64)> {
    let f =
        crate::sim::m_in(jump.config.hill.azimuth) * nalgebra::Vector3::from(jump.config.field_ned);
    vec![
        ("mag_ref_x", f[0]),
        ("mag_ref_y", f[1]),
        ("mag_ref_z", f[2]),
    ]
}
