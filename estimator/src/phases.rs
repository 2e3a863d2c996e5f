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
