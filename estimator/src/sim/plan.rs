//! The attitude history of a simulated jump: the phases' boundaries, jittered per seed, and
//! the angle channels through them.

use std::f64::consts::PI;

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use super::curve::{Channel, Knots, Wobble};
use super::{FIXED_MOTION_SEED, JumpConfig, MOTION_STREAM, transition};
use crate::phases::PhaseTimes;

/// The attitude history: phase boundaries and the angle channels.
pub(super) struct Plan {
    pub(super) inrun_start: f64,
    pub(super) transition_start: f64,
    pub(super) table_start: f64,
    pub(super) takeoff: f64,
    pub(super) landing: f64,
    pub(super) outrun_end: f64,
    pub(super) turn_end: f64,
    pub(super) carry_end: f64,
    pub(super) end: f64,
    pub(super) roll: Channel,
    pub(super) pitch: Channel,
    pub(super) yaw: Channel,
    /// The flight V, outward positive; mirrored by `outward`.
    pub(super) v_roll: Channel,
    pub(super) v_yaw: Channel,
    pub(super) outward: f64,
}

/// Factor `1 ± spread` (uniform) with jitter, else 1.
fn vary(rng: &mut StdRng, jitter: bool, spread: f64) -> f64 {
    if jitter {
        rng.random_range(1.0 - spread..=1.0 + spread)
    } else {
        1.0
    }
}

fn wobble(rng: &mut StdRng, start: f64, end: f64, amplitude_deg: f64, frequency: f64) -> Wobble {
    Wobble {
        start,
        end,
        amplitude: amplitude_deg.to_radians(),
        frequency,
        phase: rng.random_range(0.0..2.0 * PI),
    }
}

impl Plan {
    pub(super) fn new(config: &JumpConfig) -> Self {
        let jitter = config.jitter;
        let mut rng = StdRng::seed_from_u64(if jitter {
            config.seed ^ MOTION_STREAM
        } else {
            FIXED_MOTION_SEED
        });
        let rng = &mut rng;
        let mut tl = config.timeline.clone();
        for d in [
            &mut tl.start_still,
            &mut tl.ramp,
            &mut tl.transition,
            &mut tl.table,
            &mut tl.flight,
            &mut tl.outrun,
            &mut tl.stop_turn,
            &mut tl.carry,
            &mut tl.ground_static,
        ] {
            *d *= vary(rng, jitter, 0.15);
        }
        let deg = f64::to_radians;
        let m = &config.motion;
        let v_yaw = m.v_yaw * vary(rng, jitter, 0.3);
        let v_roll = m.v_roll * vary(rng, jitter, 0.3);
        let flight_pitch = if jitter {
            (m.flight_pitch + rng.random_range(deg(-4.0)..=deg(4.0))).clamp(deg(-60.0), deg(30.0))
        } else {
            m.flight_pitch
        };
        let turn_yaw = m.turn_yaw * vary(rng, jitter, 0.2);
        let turn_edge = m.turn_edge * vary(rng, jitter, 0.3) * turn_yaw.signum();

        let inrun_start = tl.start_still;
        let transition_start = inrun_start + tl.ramp;
        let table_start = transition_start + tl.transition;
        let takeoff = table_start + tl.table;
        let landing = takeoff + tl.flight;
        let outrun_end = landing + tl.outrun;
        let turn_end = outrun_end + tl.stop_turn;
        let carry_end = turn_end + tl.carry;
        let end = carry_end + tl.ground_static;
        let (f, o, s) = (tl.flight, tl.outrun, tl.stop_turn);
        let (gamma, alpha, slope) = (config.hill.gamma, config.hill.alpha, config.hill.landing);

        // In-run, flight towards the landing slope, landing slope flattening into the outrun.
        let late_pitch = flight_pitch + 0.3 * (-slope - flight_pitch);
        let curve =
            transition::progress(config.hill.transition, gamma, alpha, tl.ramp, tl.transition);
        let mut pitch = Knots::new(0.0, -gamma);
        pitch
            .hold(transition_start)
            .blend_along(table_start, -alpha, curve)
            .hold(takeoff)
            .to(takeoff + 0.25 * f, flight_pitch)
            .to(takeoff + 0.7 * f, late_pitch)
            .to(landing, -slope)
            .hold(landing + 0.2 * o)
            .to(landing + 0.8 * o, 0.0)
            .hold(turn_end);
        // Straight until the stop turn, which swings the yaw while edging into the turn.
        let mut roll = Knots::new(0.0, 0.0);
        roll.hold(outrun_end)
            .to(outrun_end + 0.3 * s, turn_edge)
            .hold(outrun_end + 0.7 * s)
            .to(turn_end, 0.0);
        let mut yaw = Knots::new(0.0, 0.0);
        yaw.hold(outrun_end).to(turn_end, turn_yaw);
        Self::carry(rng, turn_end, carry_end, &mut roll, &mut pitch, &mut yaw);

        let mut v_yaw_knots = Knots::new(0.0, 0.0);
        v_yaw_knots
            .hold(takeoff)
            .to(takeoff + 0.35 * f, v_yaw)
            .hold(landing - 0.2 * f)
            .to(landing, 0.0);
        let mut v_roll_knots = Knots::new(0.0, 0.0);
        v_roll_knots
            .hold(takeoff)
            .to(takeoff + 0.35 * f, v_roll)
            .hold(landing - 0.2 * f)
            .to(landing, 0.0);

        let (fs, fe) = (takeoff + 0.1 * f, landing - 0.1 * f);
        let mut pitch = Channel::new(pitch);
        pitch.wobbles.push(wobble(rng, fs, fe, 1.5, 0.9));
        let mut v_yaw = Channel::new(v_yaw_knots);
        v_yaw.wobbles.push(wobble(rng, fs, fe, 1.5, 1.3));
        let mut v_roll = Channel::new(v_roll_knots);
        v_roll.wobbles.push(wobble(rng, fs, fe, 2.0, 1.7));
        // Steering on the outrun, common to both skis.
        let mut roll = Channel::new(roll);
        roll.wobbles
            .push(wobble(rng, landing + 0.5, outrun_end, 2.0, 0.6));
        let mut yaw = Channel::new(yaw);
        yaw.wobbles
            .push(wobble(rng, landing + 0.5, outrun_end, 2.0, 0.4));

        Self {
            inrun_start,
            transition_start,
            table_start,
            takeoff,
            landing,
            outrun_end,
            turn_end,
            carry_end,
            end,
            roll,
            pitch,
            yaw,
            v_roll,
            v_yaw,
            outward: config.side.outward(),
        }
    }

    /// Skis stepped out of, picked up, carried around and laid down: random held poses 0.8–2 s
    /// apart with |pitch| ≤ 50°, |roll| ≤ 70°, the last one lying nearly flat.
    pub(super) fn carry(
        rng: &mut StdRng,
        start: f64,
        end: f64,
        roll: &mut Knots,
        pitch: &mut Knots,
        yaw: &mut Knots,
    ) {
        let deg = f64::to_radians;
        let yaw0 = yaw.last();
        let mut t = start;
        loop {
            t += rng.random_range(0.8..2.0);
            if t > end - 1.0 {
                break;
            }
            let r = (roll.last() + rng.random_range(deg(-45.0)..deg(45.0)))
                .clamp(deg(-70.0), deg(70.0));
            let p = (pitch.last() + rng.random_range(deg(-35.0)..deg(35.0)))
                .clamp(deg(-50.0), deg(50.0));
            let y = (yaw.last() + rng.random_range(deg(-45.0)..deg(45.0)))
                .clamp(yaw0 - deg(150.0), yaw0 + deg(150.0));
            roll.to(t, r);
            pitch.to(t, p);
            yaw.to(t, y);
        }
        roll.to(end, rng.random_range(deg(-3.0)..deg(3.0)));
        pitch.to(end, rng.random_range(deg(-4.0)..deg(4.0)));
        let y = yaw.last() + rng.random_range(deg(-30.0)..deg(30.0));
        yaw.to(end, y);
    }

    /// `[roll, pitch, yaw]` and their time derivatives at `t`.
    pub(super) fn attitude(&self, t: f64) -> ([f64; 3], [f64; 3]) {
        let (r, dr) = self.roll.eval(t);
        let (p, dp) = self.pitch.eval(t);
        let (y, dy) = self.yaw.eval(t);
        let (vr, dvr) = self.v_roll.eval(t);
        let (vy, dvy) = self.v_yaw.eval(t);
        let s = self.outward;
        (
            [r + s * vr, p, y + s * vy],
            [dr + s * dvr, dp, dy + s * dvy],
        )
    }

    pub(super) fn phases(&self, config: &JumpConfig) -> PhaseTimes {
        let mut static_windows = Vec::new();
        if config.timeline.start_still > 0.0 {
            static_windows.push((0.0, self.inrun_start));
        }
        if config.timeline.ground_static > 0.0 {
            static_windows.push((self.carry_end, self.end));
        }
        PhaseTimes {
            inrun_start: self.inrun_start,
            transition_start: self.transition_start,
            table_start: self.table_start,
            takeoff: self.takeoff,
            landing: self.landing,
            static_windows,
        }
    }
}
