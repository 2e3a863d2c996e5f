//! Ski-jump simulator with known truth: one ski's attitude through a whole jump and the gyroscope,
//! accelerometer and magnetometer readings it produces under given sensor errors.
//!
//! The attitude history is a chain of quintic blends between held values, so it is C² (body rates
//! are continuous and integrate back to the truth) and honours the in-run's pseudo attitude
//! measurements (paper, Section 3.2) exactly. The in-run transition may instead follow a track
//! shape ([`TransitionShape`]) whose pitch rate jumps at a kink; the rates still integrate back to
//! the truth. Conventions are the paper's: hill frame I (x
//! horizontal downhill along the hill axis, y right, z down), ski frame B (x to the tip, y right,
//! z down), Euler angles z-y-x from I to B. Units: rad, rad/s, µT, m/s², s.

mod accel;
mod curve;
mod flaws;
mod plan;
#[cfg(test)]
mod tests;
mod transition;

use nalgebra::{Matrix3, Rotation3, Vector3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;

use crate::phases::PhaseTimes;
use accel::Glide;
pub use flaws::{ANOMALY_RAMP, Anomaly, Clip, FlawedJump, Flaws, with_flaws};
use plan::Plan;
pub use transition::TransitionShape;

/// Gravity the accelerometer model uses, m/s².
pub const GRAVITY: f64 = 9.81;

/// Recordings longer than this many samples are rejected instead of exhausting memory.
const MAX_SAMPLES: f64 = 2.0e7;

/// `M_BI = R_x(roll) R_y(pitch) R_z(yaw)`: rotates hill-frame (I) coordinates into ski-frame (B)
/// coordinates.
pub fn m_bi(roll: f64, pitch: f64, yaw: f64) -> Matrix3<f64> {
    let (sf, cf) = roll.sin_cos();
    let (st, ct) = pitch.sin_cos();
    let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, cf, sf, 0.0, -sf, cf);
    let ry = Matrix3::new(ct, 0.0, -st, 0.0, 1.0, 0.0, st, 0.0, ct);
    rx * ry * rz(yaw)
}

/// `M_IN`: rotates NED coordinates into hill-frame coordinates, given the hill axis' azimuth in
/// rad clockwise from true north.
pub fn m_in(azimuth: f64) -> Matrix3<f64> {
    rz(azimuth)
}

fn rz(angle: f64) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    Matrix3::new(c, s, 0.0, -s, c, 0.0, 0.0, 0.0, 1.0)
}

/// Body rates from z-y-x Euler angles and their rates: the inverse of the paper's Eq. (1).
pub fn body_rate(att: [f64; 3], rate: [f64; 3]) -> [f64; 3] {
    let (sf, cf) = att[0].sin_cos();
    let (st, ct) = att[1].sin_cos();
    let [df, dt, dp] = rate;
    [
        df - st * dp,
        cf * dt + sf * ct * dp,
        -sf * dt + cf * ct * dp,
    ]
}

/// Which ski the sensor is on; the right ski's flight V (yaw and roll) mirrors the left's.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    Left,
    Right,
}

impl Side {
    /// Sign that turns an outward angle into this ski's yaw or roll.
    fn outward(self) -> f64 {
        match self {
            Side::Left => -1.0,
            Side::Right => 1.0,
        }
    }
}

/// Durations of the phases in recording order, s.
#[derive(Debug, Clone, PartialEq)]
pub struct Timeline {
    /// Skis at rest in the in-run track before the start (may be 0).
    pub start_still: f64,
    /// Straight in-run ramp, pitch −γ.
    pub ramp: f64,
    /// Transition curve, pitch −γ → −α.
    pub transition: f64,
    /// Straight take-off table, pitch −α.
    pub table: f64,
    pub flight: f64,
    /// Landing slope and outrun up to the stop turn.
    pub outrun: f64,
    pub stop_turn: f64,
    /// Skis taken off and carried, ending when they are laid down.
    pub carry: f64,
    /// Skis lying on the ground (may be 0); the gyro then reads bias plus noise.
    pub ground_static: f64,
}

impl Default for Timeline {
    fn default() -> Self {
        Self {
            start_still: 2.0,
            ramp: 4.2,
            transition: 1.6,
            table: 0.4,
            flight: 3.0,
            outrun: 5.0,
            stop_turn: 2.0,
            carry: 12.0,
            ground_static: 20.0,
        }
    }
}

impl Timeline {
    fn fields(&self) -> [(&'static str, f64); 9] {
        [
            ("timeline.start_still", self.start_still),
            ("timeline.ramp", self.ramp),
            ("timeline.transition", self.transition),
            ("timeline.table", self.table),
            ("timeline.flight", self.flight),
            ("timeline.outrun", self.outrun),
            ("timeline.stop_turn", self.stop_turn),
            ("timeline.carry", self.carry),
            ("timeline.ground_static", self.ground_static),
        ]
    }

    /// Length of the recording, s.
    pub fn total(&self) -> f64 {
        self.fields().iter().map(|(_, d)| d).sum()
    }
}

/// Geometry of the jumping hill, from its certificate.
#[derive(Debug, Clone, PartialEq)]
pub struct Hill {
    /// In-run ramp gradient γ, rad.
    pub gamma: f64,
    /// Take-off table gradient α, rad.
    pub alpha: f64,
    /// Landing slope gradient where the ski lands, rad.
    pub landing: f64,
    /// Azimuth of the hill axis, rad clockwise from true north.
    pub azimuth: f64,
    /// Shape of the in-run transition curve (the pitch's path from −γ to −α).
    pub transition: TransitionShape,
}

impl Default for Hill {
    /// γ and α of a typical HS100-class hill; the azimuth is deliberately not cardinal.
    fn default() -> Self {
        Self {
            gamma: 35f64.to_radians(),
            alpha: 11f64.to_radians(),
            landing: 34.5f64.to_radians(),
            azimuth: 200f64.to_radians(),
            transition: TransitionShape::default(),
        }
    }
}

/// Attitude targets of the free phases; all rad.
#[derive(Debug, Clone, PartialEq)]
pub struct Motion {
    /// Flight V opening of each ski, tip outward.
    pub v_yaw: f64,
    /// Flight roll of each ski, outer edge down.
    pub v_roll: f64,
    /// Pitch early in the flight; later the skis pitch down towards the landing slope.
    pub flight_pitch: f64,
    /// Yaw swing of the stop turn; positive turns right.
    pub turn_yaw: f64,
    /// Edging into the stop turn (roll magnitude).
    pub turn_edge: f64,
}

impl Default for Motion {
    fn default() -> Self {
        Self {
            v_yaw: 12f64.to_radians(),
            v_roll: 8f64.to_radians(),
            flight_pitch: (-5f64).to_radians(),
            turn_yaw: 90f64.to_radians(),
            turn_edge: 15f64.to_radians(),
        }
    }
}

/// The sensor errors of the paper's Eqs. (2) and (3): what the estimator has to recover.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorErrors {
    /// Δω, rad/s.
    pub gyro_bias: [f64; 3],
    /// Δm, µT.
    pub mag_bias: [f64; 3],
    /// Diagonal of K_m (dimensionless).
    pub mag_scale: [f64; 3],
    /// Accelerometer bias, m/s² (the `ski_euler_acc` model's).
    pub acc_bias: [f64; 3],
    /// Gyro scale-factor errors, `u = (1 + s) ω + b` (the `ski_euler_gyro_scale` model's).
    pub gyro_scale: [f64; 3],
    /// The sensor's mounting on the ski, z-y-x angles (roll, pitch, yaw) from the ski's axes to
    /// the sensor's, rad (the `ski_euler_mounted` model's): the readings are the sensor's, the
    /// truth the ski's.
    pub mounting: [f64; 3],
}

/// Standard deviations of white measurement noise.
#[derive(Debug, Clone, PartialEq)]
pub struct Noise {
    /// rad/s.
    pub gyro: f64,
    /// Gyro noise by noise class instead of `gyro`, rad/s, in the order of
    /// [`crate::phases::NoiseClass::JUMP`] (still, track, flight, ground): a ski vibrates on the track and after
    /// the landing and is quiet at rest and in the flight. The classes are those of
    /// [`PhaseTimes::noise_class`].
    pub gyro_by_class: Option<[f64; 4]>,
    /// µT.
    pub mag: f64,
    /// m/s².
    pub accel: f64,
    /// Extra accelerometer noise while the skis slide on the track or snow, m/s².
    pub vibration: f64,
}

impl Noise {
    /// The gyro's σ in a noise class.
    pub fn gyro_in(&self, class: crate::phases::NoiseClass) -> f64 {
        use crate::phases::NoiseClass;
        let jump_class = match class {
            NoiseClass::Motion => NoiseClass::Ground,
            c => c,
        };
        self.gyro_by_class
            .map_or(self.gyro, |g| g[jump_class.index()])
    }
}

impl Default for Noise {
    /// Gyro and magnetometer as in the paper's simulation (Section 4.1).
    fn default() -> Self {
        Self {
            gyro: 0.05,
            gyro_by_class: None,
            mag: 1.0,
            accel: 0.05,
            vibration: 1.0,
        }
    }
}

/// Everything a simulated jump depends on. `Default` is a left ski with error-free sensors (noise
/// as in the paper) on the nominal timeline.
#[derive(Debug, Clone, PartialEq)]
pub struct JumpConfig {
    /// Sample rate, Hz.
    pub rate: f64,
    pub timeline: Timeline,
    pub hill: Hill,
    pub motion: Motion,
    /// Reference magnetic field in NED, µT.
    pub field_ned: [f64; 3],
    pub errors: SensorErrors,
    pub noise: Noise,
    pub side: Side,
    /// Seeds the noise and, with `jitter`, the motion. Skis of both sides with the same seed
    /// make one jump (same timing, mirrored V) with independent noise.
    pub seed: u64,
    /// Varies durations (±15 %), flight attitude, stop turn and the carried motion per seed, for
    /// Monte Carlo runs. Without it the truth does not depend on the seed.
    pub jitter: bool,
}

impl Default for JumpConfig {
    fn default() -> Self {
        Self {
            rate: 100.0,
            timeline: Timeline::default(),
            hill: Hill::default(),
            motion: Motion::default(),
            field_ned: [20.5, 1.0, 44.0],
            errors: SensorErrors::default(),
            noise: Noise::default(),
            side: Side::Left,
            seed: 0,
            jitter: false,
        }
    }
}

/// Three sensor errors, one per axis: each a magnitude in `[lo, hi)` with a random sign.
fn signed_draws(rng: &mut StdRng, lo: f64, hi: f64) -> [f64; 3] {
    [(); 3].map(|()| {
        let magnitude = rng.random_range(lo..hi);
        if rng.random_bool(0.5) {
            magnitude
        } else {
            -magnitude
        }
    })
}

impl JumpConfig {
    /// Uncalibrated low-cost sensors as met in practice: gyro biases of 10–15 °/s, magnetometer
    /// biases of 20–30 µT and scale errors of 5–10 %, each with a random sign, drawn from `seed`
    /// and `side` (the two skis of one jump carry different sensors). Jitter is on, so each seed
    /// is also a different jump.
    pub fn paper_like(side: Side, seed: u64) -> Self {
        let mut rng = StdRng::seed_from_u64(stream(seed, ERROR_STREAM, side));
        let gyro_bias = signed_draws(&mut rng, 10.0, 15.0).map(f64::to_radians);
        let mag_bias = signed_draws(&mut rng, 20.0, 30.0);
        let mag_scale = signed_draws(&mut rng, 0.05, 0.10);
        Self {
            errors: SensorErrors {
                gyro_bias,
                mag_bias,
                mag_scale,
                ..SensorErrors::default()
            },
            side,
            seed,
            jitter: true,
            ..Self::default()
        }
    }

    /// Adds the errors of the extended models, drawn from `seed` and the side on a stream of
    /// their own (so the paper-like errors stay as they are): accelerometer biases of
    /// 0.05-0.3 m/s² (`acc`) and gyro scale-factor errors of 1-3 % (`gyro_scale`), each with a
    /// random sign.
    pub fn with_extra_errors(mut self, acc: bool, gyro_scale: bool) -> Self {
        let mut rng = StdRng::seed_from_u64(stream(self.seed, EXTRA_ERROR_STREAM, self.side));
        let acc_bias = signed_draws(&mut rng, 0.05, 0.3);
        let scale = signed_draws(&mut rng, 0.01, 0.03);
        if acc {
            self.errors.acc_bias = acc_bias;
        }
        if gyro_scale {
            self.errors.gyro_scale = scale;
        }
        self
    }

    /// Turns the sensor on the ski as a sensor strapped on by hand: each angle of the mounting
    /// 1-5° with a random sign, drawn from `seed` and the side on a stream of its own.
    pub fn with_mounting_error(mut self) -> Self {
        let mut rng = StdRng::seed_from_u64(stream(self.seed, MOUNTING_STREAM, self.side));
        self.errors.mounting = signed_draws(&mut rng, 1.0, 5.0).map(f64::to_radians);
        self
    }

    /// Checks every field; [`simulate`] calls this first.
    ///
    /// # Errors
    /// The first field out of range, named by its path.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let deg = f64::to_radians;
        check(
            "rate",
            self.rate,
            self.rate > 0.0 && self.rate.is_finite(),
            "positive",
        )?;
        for (field, d) in self.timeline.fields() {
            if matches!(field, "timeline.start_still" | "timeline.ground_static") {
                check(field, d, d >= 0.0 && d.is_finite(), "finite and ≥ 0")?;
            } else {
                check(field, d, d > 0.0 && d.is_finite(), "finite and > 0")?;
            }
        }
        let samples = self.timeline.total() * self.rate;
        check(
            "rate",
            self.rate,
            samples <= MAX_SAMPLES,
            "low enough for at most 2e7 samples over the timeline",
        )?;
        let h = &self.hill;
        let (a, g, l) = (h.alpha, h.gamma, h.landing);
        check(
            "hill.alpha",
            a,
            (0.0..deg(60.0)).contains(&a),
            "in [0°, 60°)",
        )?;
        check("hill.gamma", g, g > a, "greater than hill.alpha")?;
        check("hill.gamma", g, g <= deg(60.0), "at most 60°")?;
        check("hill.landing", l, l > 0.0 && l <= deg(60.0), "in (0°, 60°]")?;
        check("hill.azimuth", h.azimuth, h.azimuth.is_finite(), "finite")?;
        let m = &self.motion;
        let limit = |field, v: f64, max: f64| {
            check(field, v, v.abs() <= deg(max), "within the documented range")
        };
        limit("motion.v_yaw", m.v_yaw, 45.0)?;
        limit("motion.v_roll", m.v_roll, 45.0)?;
        limit("motion.turn_yaw", m.turn_yaw, 180.0)?;
        limit("motion.turn_edge", m.turn_edge, 45.0)?;
        let fp = m.flight_pitch;
        check(
            "motion.flight_pitch",
            fp,
            (deg(-60.0)..=deg(30.0)).contains(&fp),
            "in [-60°, 30°]",
        )?;
        for v in self.field_ned {
            check("field_ned", v, v.is_finite(), "finite")?;
        }
        let e = &self.errors;
        for v in e.mounting {
            limit("errors.mounting", v, 90.0)?;
        }
        for (name, values) in [
            ("errors.gyro_bias", e.gyro_bias),
            ("errors.mag_bias", e.mag_bias),
            ("errors.acc_bias", e.acc_bias),
        ] {
            for v in values {
                check(name, v, v.is_finite(), "finite")?;
            }
        }
        for (name, values) in [
            ("errors.mag_scale", e.mag_scale),
            ("errors.gyro_scale", e.gyro_scale),
        ] {
            for v in values {
                check(name, v, v > -1.0 && v.is_finite(), "finite and > -1")?;
            }
        }
        let n = &self.noise;
        for v in n.gyro_by_class.into_iter().flatten() {
            check(
                "noise.gyro_by_class",
                v,
                v >= 0.0 && v.is_finite(),
                "finite and ≥ 0",
            )?;
        }
        for (field, v) in [
            ("noise.gyro", n.gyro),
            ("noise.mag", n.mag),
            ("noise.accel", n.accel),
            ("noise.vibration", n.vibration),
        ] {
            check(field, v, v >= 0.0 && v.is_finite(), "finite and ≥ 0")?;
        }
        Ok(())
    }
}

/// A [`JumpConfig`] field out of range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid simulator config: `{field}` = {value} must be {expected}")]
pub struct ConfigError {
    /// Path of the field, e.g. `timeline.ramp`.
    pub field: &'static str,
    pub value: f64,
    pub expected: &'static str,
}

fn check(
    field: &'static str,
    value: f64,
    ok: bool,
    expected: &'static str,
) -> Result<(), ConfigError> {
    if ok {
        Ok(())
    } else {
        Err(ConfigError {
            field,
            value,
            expected,
        })
    }
}

/// Tags that keep the random draws of motion, noise and sensor errors independent.
const MOTION_STREAM: u64 = 0x6a09_e667_f3bc_c908;
const NOISE_STREAM: u64 = 0xbb67_ae85_84ca_a73b;
const ERROR_STREAM: u64 = 0x3c6e_f372_fe94_f82b;
const EXTRA_ERROR_STREAM: u64 = 0x510e_527f_ade6_82d1;
const RIGHT_STREAM: u64 = 0xa54f_f53a_5f1d_36f1;
const MOUNTING_STREAM: u64 = 0x9b05_688c_2b3e_6c1f;
/// Motion seed without jitter, so that the truth is the same for every seed.
const FIXED_MOTION_SEED: u64 = 2018;

fn stream(seed: u64, tag: u64, side: Side) -> u64 {
    match side {
        Side::Left => seed ^ tag,
        Side::Right => seed ^ tag ^ RIGHT_STREAM,
    }
}

/// A simulated recording with its truth. All series have one entry per sample.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulatedJump {
    /// The configuration it was generated from (before jitter; `phases` has the jittered times).
    pub config: JumpConfig,
    /// The true sensor errors (equal to `config.errors`).
    pub errors: SensorErrors,
    pub phases: PhaseTimes,
    /// The stop turn after the outrun, `(start, end)`, s.
    pub stop_turn: (f64, f64),
    /// s, starting at 0.
    pub time: Vec<f64>,
    /// True `[roll, pitch, yaw]`, rad; yaw relative to the hill axis and not wrapped.
    pub attitude: Vec<[f64; 3]>,
    /// True body rates `(ω^IB)_B`, rad/s, free of bias and noise.
    pub body_rate: Vec<[f64; 3]>,
    /// Gyroscope, rad/s (Eq. 2).
    pub gyro: Vec<[f64; 3]>,
    /// Accelerometer specific force in B, m/s² (reads −g on z when level and at rest).
    pub accel: Vec<[f64; 3]>,
    /// Magnetometer, µT (Eq. 3).
    pub mag: Vec<[f64; 3]>,
}

/// Generates one ski's recording. Deterministic in the config (seed included).
///
/// # Errors
/// As [`JumpConfig::validate`]; a valid config never fails or panics.
pub fn simulate(config: &JumpConfig) -> Result<SimulatedJump, ConfigError> {
    config.validate()?;
    let plan = Plan::new(config);
    let n = (plan.end * config.rate + 1e-9).floor() as usize + 1;
    let dt = 1.0 / config.rate;
    let field_i = m_in(config.hill.azimuth) * Vector3::from(config.field_ned);
    let e = &config.errors;
    let noise = &config.noise;
    let mut rng = StdRng::seed_from_u64(stream(config.seed, NOISE_STREAM, config.side));
    let mut normal3 = |sigma: f64| {
        let z: [f64; 3] = [(); 3].map(|()| rng.sample(StandardNormal));
        Vector3::from(z) * sigma
    };
    let mut glide = Glide::default();
    let [roll, pitch, yaw] = e.mounting;
    // M takes the sensor's axes to the ski's; the sensor reads Mᵀ of the ski's vectors.
    let to_sensor = Rotation3::from_euler_angles(roll, pitch, yaw).inverse();
    let phases = plan.phases(config);
    let gyro_sigma = |t: f64| noise.gyro_in(phases.noise_class(t));
    let mut out = SimulatedJump {
        config: config.clone(),
        errors: *e,
        phases: phases.clone(),
        stop_turn: (plan.outrun_end, plan.turn_end),
        time: Vec::with_capacity(n),
        attitude: Vec::with_capacity(n),
        body_rate: Vec::with_capacity(n),
        gyro: Vec::with_capacity(n),
        accel: Vec::with_capacity(n),
        mag: Vec::with_capacity(n),
    };
    for k in 0..n {
        let t = k as f64 / config.rate;
        let (att, euler_rate) = plan.attitude(t);
        let w = body_rate(att, euler_rate);
        let m = m_bi(att[0], att[1], att[2]);
        let (force, on_snow) = glide.specific_force(&plan, t, dt, att[1], w, &m);
        let scaled = Vector3::from(e.gyro_scale)
            .add_scalar(1.0)
            .component_mul(&(to_sensor * Vector3::from(w)));
        let gyro = scaled + Vector3::from(e.gyro_bias) + normal3(gyro_sigma(t));
        let scale = Vector3::from(e.mag_scale).add_scalar(1.0);
        let mag = scale.component_mul(&(to_sensor * (m * field_i)))
            + Vector3::from(e.mag_bias)
            + normal3(noise.mag);
        let vibration = normal3(noise.vibration);
        let accel = to_sensor * force
            + normal3(noise.accel)
            + if on_snow { vibration } else { Vector3::zeros() }
            + Vector3::from(e.acc_bias);
        out.time.push(t);
        out.attitude.push(att);
        out.body_rate.push(w);
        out.gyro.push(gyro.into());
        out.accel.push(accel.into());
        out.mag.push(mag.into());
    }
    Ok(out)
}
