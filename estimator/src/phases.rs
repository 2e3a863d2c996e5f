//! The physical phase times of one jump, as the simulator knows them ([`crate::sim`]) and as
//! the detector finds them ([`crate::detect`]). The estimator takes its own
//! [`crate::estimate::Phases`], made from these by [`crate::estimate::Phases::from_times`].

use std::fmt;

/// Phase boundaries of one jump on the recording's time axis, s.
#[derive(Debug, Clone, PartialEq)]
pub struct PhaseTimes {
    /// The skis start sliding down the ramp (end of the start stillness, in which they rest in
    /// the track at pitch −γ).
    pub inrun_start: f64,
    /// End of the straight ramp (pitch −γ, roll = yaw = 0 up to here).
    pub transition_start: f64,
    /// Start of the straight take-off table (pitch −α, roll = yaw = 0 from here to `takeoff`).
    pub table_start: f64,
    pub takeoff: f64,
    pub landing: f64,
    /// Intervals `[start, end]` in which the skis are at rest (gyro-bias guess, §3.4). The
    /// simulator's are the rest at the start and the lying on the ground at the end (each only
    /// if its duration is positive; the last may run past the last sample).
    pub static_windows: Vec<(f64, f64)>,
}

impl fmt::Display for PhaseTimes {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "in-run {:.2} s, transition {:.2} s, table {:.2} s, take-off {:.2} s, landing {:.2} s, \
             {} static window(s)",
            self.inrun_start,
            self.transition_start,
            self.table_start,
            self.takeoff,
            self.landing,
            self.static_windows.len()
        )
    }
}

/// A part of the recording with its own gyro noise.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum NoiseClass {
    Still,
    Track,
    Flight,
    Ground,
    /// Of a recording without a jump: everything but the rest.
    Motion,
}

impl NoiseClass {
    pub const ALL: [NoiseClass; 5] = [
        Self::Still,
        Self::Track,
        Self::Flight,
        Self::Ground,
        Self::Motion,
    ];
    /// The classes of a ski jump.
    pub const JUMP: [NoiseClass; 4] = [Self::Still, Self::Track, Self::Flight, Self::Ground];

    pub fn name(self) -> &'static str {
        match self {
            Self::Still => "still",
            Self::Track => "track",
            Self::Flight => "flight",
            Self::Ground => "ground",
            Self::Motion => "motion",
        }
    }

    pub fn index(self) -> usize {
        self as usize
    }

    pub fn parse(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.name() == name)
    }

    /// Where a class too short for a parameter of its own borrows one, in order of preference:
    /// the neighbour in time whose vibration is most alike.
    pub(crate) fn neighbours(self) -> [NoiseClass; 3] {
        match self {
            Self::Still => [Self::Track, Self::Ground, Self::Flight],
            Self::Track => [Self::Ground, Self::Flight, Self::Still],
            Self::Flight => [Self::Ground, Self::Track, Self::Still],
            Self::Ground => [Self::Track, Self::Flight, Self::Still],
            Self::Motion => [Self::Still, Self::Ground, Self::Track],
        }
    }
}

impl fmt::Display for NoiseClass {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The noise class at time `t` of a jump with these phases: `still` inside a static window,
/// else `track` from the in-run start to the take-off, `flight` from the take-off to the
/// landing (if known), else `ground`; without a jump (no finite take-off) everything but the
/// rest is `motion`.
pub fn noise_class(
    t: f64,
    static_windows: &[(f64, f64)],
    inrun_start: f64,
    takeoff: f64,
    landing: Option<f64>,
) -> NoiseClass {
    if static_windows.iter().any(|&(a, b)| t >= a && t <= b) {
        NoiseClass::Still
    } else if !takeoff.is_finite() {
        NoiseClass::Motion
    } else if t >= inrun_start && t < takeoff {
        NoiseClass::Track
    } else if landing.is_some_and(|l| t >= takeoff && t < l) {
        NoiseClass::Flight
    } else {
        NoiseClass::Ground
    }
}

impl PhaseTimes {
    /// [`noise_class`] at `t`.
    pub fn noise_class(&self, t: f64) -> NoiseClass {
        noise_class(
            t,
            &self.static_windows,
            self.inrun_start,
            self.takeoff,
            Some(self.landing),
        )
    }
}
