//! One flight candidate examined: its take-off and landing from the accelerometer's change
//! points, the transition fitted and refined before the take-off, and the consistency check
//! that makes it a jump, no jump or a doubtful one. The rest of the detector only finds the
//! candidates and splits the recording at the jumps.

use super::refine::{MagSeries, refine};
use super::transition::{Boundary, HumpSearch, ShapeTests, fit};
use super::{Confidence, DetectSettings, DetectWarning, HillGeometry, Signals};
use crate::phases::PhaseTimes;

pub(super) enum Candidate {
    Jump(Box<PhaseTimes>, Box<Confidence>, Vec<DetectWarning>),
    NotAJump { time: f64, reason: String },
    Doubtful { takeoff: f64, reasons: Vec<String> },
}

impl Signals<'_> {
    /// Examines the flight candidate starting at sample `start`.
    pub(super) fn candidate(
        &self,
        start: usize,
        hill: HillGeometry,
        statics: &[(f64, f64)],
        settings: &DetectSettings,
    ) -> Candidate {
        let n = self.time.len();
        let expected = hill.gamma - hill.alpha;
        let t_free = self.time[start];
        let not_a_jump = |reason: String| Candidate::NotAJump {
            time: t_free,
            reason,
        };
        // Take-off: the change point between the table and the flight.
        let a = start.saturating_sub(self.samples(0.5));
        let b = (start + self.samples(0.25)).min(n);
        let Some(k_off) = self.accel_change(a, b) else {
            return not_a_jump("too close to the recording's edge".into());
        };
        let takeoff = self.boundary(k_off);
        // Landing: first impact after the free fall, refined by the change point in the 0.4 s before
        // it (long enough for the impact's rise, short enough that the flight's slowly changing
        // aerodynamic force looks constant).
        let impact = settings.impact * settings.gravity;
        let last = self.index(takeoff + settings.max_flight + 1.0);
        let Some(k_hit) = (start..=last).find(|&k| self.force[k] > impact) else {
            return not_a_jump(format!(
                "no landing impact (specific force > {:.1} g) within {:.0} s",
                settings.impact, settings.max_flight
            ));
        };
        let a = self
            .index(takeoff + 0.3)
            .max(k_hit.saturating_sub(self.samples(0.4)));
        let b = (k_hit + self.samples(0.05) + 4).min(n);
        let k_land = if a + 8 < b {
            self.accel_change(a, b)
        } else {
            None
        };
        let landing = k_land.map_or(self.time[k_hit], |k| self.boundary(k));
        // Transition: the pitch hump in gyro y before the take-off.
        let lookback = settings.ramp_flank + settings.max_transition + settings.max_table;
        let w0 = self.index(takeoff - lookback);
        let wt = &self.time[w0..k_off];
        let wy: Vec<f64> = self.gyro[w0..k_off].iter().map(|r| r[1]).collect();
        let search = HumpSearch {
            earliest_start: self.time[w0] + settings.ramp_flank,
            latest_end: takeoff - settings.min_table,
            min_duration: settings.min_transition,
            max_duration: settings.max_transition,
        };
        let tests = ShapeTests {
            min_kink_significance: settings.min_kink_significance,
            min_shape_evidence: settings.min_shape_evidence,
            eased_end_level: settings.eased_end_level,
        };
        let Some(found) = fit(wt, &wy, &search, &tests) else {
            return not_a_jump(format!(
                "no in-run transition before the take-off at {takeoff:.2} s (no room for a \
                 pitch-rate hump, or none positive)"
            ));
        };
        let hump = &found.hump;
        let significance = hump.pitch_change / hump.pitch_change_sd;
        if hump.pitch_change < 0.5 * expected || significance < settings.min_significance {
            return not_a_jump(format!(
                "no in-run transition before the take-off at {takeoff:.2} s (pitch change {:.1}° \
                 ± {:.1}° vs γ − α = {:.1}°)",
                hump.pitch_change.to_degrees(),
                hump.pitch_change_sd.to_degrees(),
                expected.to_degrees()
            ));
        }
        let series = MagSeries {
            mag: &self.mag[w0..k_off],
            ramp_pitch: -hill.gamma,
            table_pitch: -hill.alpha,
        };
        let (refined_start, refined_duration) = refine(
            wt,
            &wy,
            &series,
            &self.accel[w0..k_off],
            &search,
            hump,
            settings.gyro_scale_prior,
        );
        let transition_start = match found.start {
            Boundary::Fitted => refined_start,
            Boundary::Outermost(t) => t,
        };
        let table_start = match found.end {
            Boundary::Fitted => refined_start + refined_duration,
            Boundary::Outermost(t) => t,
        };
        let duration = table_start - transition_start;
        // Roll and yaw rotation over the transition and table, against the ramp's own bias.
        let k_ts = self.index(transition_start);
        let cross = [0, 2]
            .map(|i| {
                let flank = &self.gyro[w0..k_ts];
                let bias = flank.iter().map(|r| r[i]).sum::<f64>() / flank.len().max(1) as f64;
                self.gyro[k_ts..k_off]
                    .iter()
                    .map(|r| r[i] - bias)
                    .sum::<f64>()
                    * self.dt
            })
            .iter()
            .fold(0.0f64, |m, v| m.max(v.abs()));
        let confidence = Confidence {
            pitch_change: hump.pitch_change,
            pitch_change_sd: hump.pitch_change_sd,
            expected_pitch_change: expected,
            cross_rotation: cross,
            transition_duration: duration,
            table_duration: takeoff - table_start,
            flight_duration: landing - takeoff,
            gyro_noise: self.gyro_noise,
            fit_rms: hump.rms,
            ramp_gyro_bias: hump.bias,
            static_duration: 0.0,
            transition_ends: [hump.shape.family.start, hump.shape.family.end],
            outer_bounds: [found.start, found.end].map(|b| matches!(b, Boundary::Outermost(_))),
        };
        let mut reasons = Vec::new();
        let tolerance = (settings.pitch_tolerance * expected).max(settings.pitch_tolerance_abs);
        if (hump.pitch_change - expected).abs() > tolerance {
            reasons.push(format!(
                "the pitch change over the transition is {:.1}°, but γ − α = {:.1}° (tolerance \
                 {:.1}°)",
                hump.pitch_change.to_degrees(),
                expected.to_degrees(),
                tolerance.to_degrees()
            ));
        }
        if cross > settings.max_cross_rotation * expected {
            reasons.push(format!(
                "the skis roll or yaw by {:.1}° during the transition (in the track they cannot)",
                cross.to_degrees()
            ));
        }
        let plausible = |what: &str, value: f64, lo: f64, hi: f64, reasons: &mut Vec<String>| {
            if !(lo..=hi).contains(&value) {
                reasons.push(format!(
                    "the {what} lasts {value:.2} s (plausible: {lo:.2}-{hi:.2} s)"
                ));
            }
        };
        plausible(
            "table",
            confidence.table_duration,
            settings.min_table,
            settings.max_table,
            &mut reasons,
        );
        plausible(
            "flight",
            confidence.flight_duration,
            settings.min_flight,
            settings.max_flight,
            &mut reasons,
        );
        if !reasons.is_empty() {
            return Candidate::Doubtful { takeoff, reasons };
        }
        // In-run start: end of the rest in the track before the transition.
        let mut warnings = Vec::new();
        let rest = statics
            .iter()
            .rfind(|w| w.1 < transition_start && transition_start - w.1 <= settings.max_ramp);
        let inrun_start = match rest {
            Some(&(_, end)) => {
                let a = self.index(end - 0.2);
                let b = self.index((end + 1.0).min(transition_start - 0.1));
                let k = if a + 8 < b {
                    self.accel_change(a, b)
                } else {
                    None
                };
                k.map_or(end, |k| self.boundary(k))
            }
            None => {
                let assumed = self.time[w0];
                warnings.push(DetectWarning::InrunStartNotObserved { assumed });
                assumed
            }
        };
        Candidate::Jump(
            Box::new(PhaseTimes {
                inrun_start,
                transition_start,
                table_start,
                takeoff,
                landing,
                static_windows: Vec::new(),
            }),
            Box::new(confidence),
            warnings,
        )
    }
}
