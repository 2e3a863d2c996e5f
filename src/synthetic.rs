//! `telemark simulate`: a synthetic training camp with known truth, in the same files a real
//! camp comes in, so every command can be tried and judged on it.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use nalgebra::Vector3;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;
use telemark_estimator::estimate as est;
use telemark_estimator::phases::NoiseClass;
use telemark_estimator::sim::{self, JumpConfig, SensorErrors, Side, TransitionShape};

use crate::formats::field::{Date, field_ned};
use crate::formats::hill::Hill;
use crate::formats::output::write_atomic;
use crate::formats::phases::{Phases, write_phases};
use crate::formats::recording::{Recording, write_recording};
use crate::formats::truth::{
    TrueParameter, TrueParameters, write_true_parameters, write_truth_attitude,
};

/// What to simulate.
#[derive(Debug, Clone)]
pub struct CampSpec {
    pub athletes: u32,
    /// Jumps per athlete, one recording per jump and ski (unless `session_jumps`).
    pub jumps: u32,
    /// Instead, one session recording per athlete and ski holding this many jumps: the sensor
    /// left running through them, with walking and carrying between (see [`simulate_session`]).
    pub session_jumps: Option<u32>,
    pub seed: u64,
    pub date: Date,
    pub hill: Hill,
    /// Shape of the hill's in-run transition curve.
    pub transition: TransitionShape,
    /// Gyro white noise per noise class (still, track, flight, ground), rad/s; `None` keeps the
    /// simulator's paper-like 0.05 rad/s.
    pub gyro_noise: Option<[f64; 4]>,
    /// Magnetometer white noise, µT; `None` keeps the simulator's 1 µT.
    pub mag_noise: Option<f64>,
    /// Separate clocks for the two skis of a jump; `None`: both on one clock, as before.
    pub clocks: Option<ClockSkew>,
    /// The model the camp is for (`[defaults] model` of its manifest): its sensors get the
    /// errors it estimates beyond the paper's (accelerometer biases for a model with
    /// `acc_bias_*`, gyro scale factors for one with `gyro_scale_*`), and the truth files list
    /// them. `None`: the paper's errors only.
    pub model: Option<String>,
}

/// How far apart the two sensors' clocks of a jump may be: the right ski's recording gets the
/// time axis `offset + (1 + drift) · t` of the left's `t`, with `offset` drawn uniformly from
/// `±max_offset_s` and `drift` from `±max_drift_ppm` per jump (seeded), as two sensors started
/// by hand a few seconds apart whose crystals differ by tens of ppm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClockSkew {
    pub max_offset_s: f64,
    pub max_drift_ppm: f64,
}

/// The right ski's clock against the left's: it reads `offset_s + (1 + drift_ppm·1e-6) · t`
/// when the left reads `t`, and it samples `sampling_phase` of a sample interval after the
/// left does (two sensors never sample at the same instants).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Clock {
    pub offset_s: f64,
    pub drift_ppm: f64,
    /// In [0, 1), a multiple of 1/[`PHASE_STEPS`].
    pub sampling_phase: f64,
}

/// The right ski's sampling instants are simulated on a grid this much finer than its rate.
pub const PHASE_STEPS: usize = 10;

impl Clock {
    /// The same clock as the left's.
    pub const SHARED: Clock = Clock {
        offset_s: 0.0,
        drift_ppm: 0.0,
        sampling_phase: 0.0,
    };

    /// What this clock reads when the left ski's reads `t`.
    pub fn at(self, t: f64) -> f64 {
        self.offset_s + (1.0 + self.drift_ppm * 1e-6) * t
    }

    /// A jump's right-ski clock, drawn from its seed.
    fn draw(skew: ClockSkew, seed: u64) -> Clock {
        let mut rng = StdRng::seed_from_u64(seed ^ 0xc10c_c10c_5eed_0001);
        let mut within = |max: f64| {
            if max > 0.0 {
                rng.random_range(-max..=max)
            } else {
                0.0
            }
        };
        Clock {
            offset_s: within(skew.max_offset_s),
            drift_ppm: within(skew.max_drift_ppm),
            sampling_phase: rng.random_range(0..PHASE_STEPS) as f64 / PHASE_STEPS as f64,
        }
    }
}

/// Simulates a ski whose sensor samples `phase` of a sample interval late: on a grid
/// [`PHASE_STEPS`] times finer, then every `PHASE_STEPS`-th sample from the phase's (the
/// noise is white per sample, so each kept sample has the noise of the coarse rate).
fn simulate_with_phase(config: &JumpConfig, phase: f64) -> Result<sim::SimulatedJump> {
    if phase == 0.0 {
        return Ok(sim::simulate(config)?);
    }
    let fine = sim::simulate(&JumpConfig {
        rate: config.rate * PHASE_STEPS as f64,
        ..config.clone()
    })?;
    let first = (phase * PHASE_STEPS as f64).round() as usize;
    let pick = |v: &[[f64; 3]]| -> Vec<[f64; 3]> {
        v.iter().skip(first).step_by(PHASE_STEPS).copied().collect()
    };
    Ok(sim::SimulatedJump {
        time: fine
            .time
            .iter()
            .skip(first)
            .step_by(PHASE_STEPS)
            .copied()
            .collect(),
        attitude: pick(&fine.attitude),
        body_rate: pick(&fine.body_rate),
        gyro: pick(&fine.gyro),
        accel: pick(&fine.accel),
        mag: pick(&fine.mag),
        config: config.clone(),
        ..fine
    })
}

/// The name of the file of true clocks that [`write_camp`] writes with [`ClockSkew`].
pub const CLOCKS_TRUTH_FILE: &str = "clocks.truth.csv";

/// The hill `simulate` uses unless given one: the paper's hill's position, a typical in-run
/// (γ 35°, α 10.5°) and an azimuth chosen for the simulation. Not a surveyed hill.
pub fn synthetic_hill() -> Hill {
    Hill {
        name: "synthetic HS108-class hill (simulated; not a surveyed hill)".to_owned(),
        latitude_deg: 47.899167,
        longitude_deg: 8.110833,
        altitude_m: 885.0,
        azimuth_deg: 200.0,
        inrun_angle_deg: 35.0,
        takeoff_angle_deg: 10.5,
    }
}

/// One written recording.
#[derive(Debug, Clone)]
pub struct WrittenRecording {
    pub id: String,
    pub recording: PathBuf,
    pub truth_parameters: PathBuf,
    pub truth_attitude: PathBuf,
}

/// The phases file of a simulated jump: [`est::Phases::from_simulated`] (the skis are in the
/// in-run track at −γ from the first sample, so the straight-ramp pseudo measurements start
/// there), with the static windows clipped to the recording.
fn phases_of(jump: &sim::SimulatedJump, clock: Clock) -> Phases {
    let (first, last) = (jump.time[0], jump.time[jump.time.len() - 1]);
    let mut p = est::Phases::from_simulated(jump);
    // The simulator's last rest runs to the end of its timeline, past the last sample.
    p.static_windows = p
        .static_windows
        .iter()
        .map(|&(a, b)| (a.max(first), b.min(last)))
        .filter(|(a, b)| b > a)
        .collect();
    let mut phases = Phases::from(&p);
    if clock != Clock::SHARED {
        for t in [
            &mut phases.inrun_start,
            &mut phases.transition_start,
            &mut phases.table_start,
            &mut phases.takeoff,
        ] {
            *t = clock.at(*t);
        }
        phases.landing = phases.landing.map(|t| clock.at(t));
        for w in &mut phases.static_windows {
            *w = w.map(|t| clock.at(t));
        }
    }
    phases
}

/// The 12 true parameters: the sensor's errors and the attitude at the recording's first sample.
fn truth_of(e: &SensorErrors, first_attitude: [f64; 3]) -> TrueParameters {
    let a0 = first_attitude.map(f64::to_degrees);
    let mut parameters = Vec::with_capacity(12);
    let mut push = |name: &str, unit: &str, value: f64| {
        parameters.push(TrueParameter {
            name: name.to_owned(),
            unit: unit.to_owned(),
            value,
        })
    };
    for (name, v) in ["roll0", "pitch0", "yaw0"].iter().zip(a0) {
        push(name, "deg", v);
    }
    for (axis, v) in ["x", "y", "z"].iter().zip(e.gyro_bias) {
        push(&format!("gyro_bias_{axis}"), "rad/s", v);
    }
    for (axis, v) in ["x", "y", "z"].iter().zip(e.mag_bias) {
        push(&format!("mag_bias_{axis}"), "uT", v);
    }
    for (axis, v) in ["x", "y", "z"].iter().zip(e.mag_scale) {
        push(&format!("mag_scale_{axis}"), "1", v);
    }
    // The further errors, where the simulation has them.
    for (stem, unit, values) in [
        ("acc_bias", "m/s^2", e.acc_bias),
        ("gyro_scale", "1", e.gyro_scale),
    ] {
        if values != [0.0; 3] {
            for (axis, v) in ["x", "y", "z"].iter().zip(values) {
                push(&format!("{stem}_{axis}"), unit, v);
            }
        }
    }
    if e.mounting != [0.0; 3] {
        for (angle, v) in ["roll", "pitch", "yaw"].iter().zip(e.mounting) {
            push(&format!("mount_{angle}"), "rad", v);
        }
    }
    TrueParameters { parameters }
}

/// The simulated series of one recording (a jump or a session).
struct Series<'a> {
    time: &'a [f64],
    gyro: &'a [[f64; 3]],
    acc: &'a [[f64; 3]],
    mag: &'a [[f64; 3]],
    attitude: &'a [[f64; 3]],
    errors: &'a SensorErrors,
}

/// Writes `<id>.csv`, `<id>.truth.csv`, `<id>.truth.json` and, for one jump, `<id>.phases.toml`,
/// and adds the recording to the manifest with the extra `entry` lines.
fn write_recording_files(
    out: &Path,
    id: &str,
    series: &Series,
    phases: Option<&Phases>,
    entry: &str,
    manifest: &mut String,
) -> Result<WrittenRecording> {
    let file = |suffix: &str| out.join(format!("{id}{suffix}"));
    let recording = Recording {
        path: file(".csv"),
        time: series.time.to_vec(),
        gyro: series.gyro.to_vec(),
        acc: series.acc.to_vec(),
        mag: series.mag.to_vec(),
    };
    write_recording(&file(".csv"), &recording)?;
    let _ = write!(
        manifest,
        "\n[[recording]]\nid = \"{id}\"\nfile = \"{id}.csv\"\n"
    );
    if let Some(p) = phases {
        write_phases(&file(".phases.toml"), p)?;
        let _ = writeln!(manifest, "phases = \"{id}.phases.toml\"");
    }
    manifest.push_str(entry);
    write_truth_attitude(&file(".truth.csv"), series.time, series.attitude)?;
    write_true_parameters(
        &file(".truth.json"),
        &truth_of(series.errors, series.attitude[0]),
    )?;
    Ok(WrittenRecording {
        id: id.to_owned(),
        recording: file(".csv"),
        truth_parameters: file(".truth.json"),
        truth_attitude: file(".truth.csv"),
    })
}

/// Writes `hill.toml`, `camp.toml` and per recording `<id>.csv`, `<id>.phases.toml`,
/// `<id>.truth.csv` and `<id>.truth.json` into `out`; session recordings
/// (`a01-session-left`, …) get no phases file, since a phases file describes one jump.
pub fn write_camp(out: &Path, spec: &CampSpec) -> Result<Vec<WrittenRecording>> {
    std::fs::create_dir_all(out).with_context(|| format!("{}: cannot create", out.display()))?;
    let field = field_ned(&spec.hill, spec.date)?;
    let h = &spec.hill;
    let hill_toml = format!(
        "name = {:?}\nlatitude_deg = {}\nlongitude_deg = {}\naltitude_m = {}\nazimuth_deg = {}\ninrun_angle_deg = {}\ntakeoff_angle_deg = {}\n",
        h.name,
        h.latitude_deg,
        h.longitude_deg,
        h.altitude_m,
        h.azimuth_deg,
        h.inrun_angle_deg,
        h.takeoff_angle_deg
    );
    write_atomic(&out.join("hill.toml"), |w| {
        w.write_all(hill_toml.as_bytes())
    })?;
    let mut manifest = format!(
        "# Synthetic camp written by `telemark simulate --seed {}`; truth in <id>.truth.*\nhill = \"hill.toml\"\ndate = \"{}\"\n",
        spec.seed, spec.date
    );
    if let Some(m) = &spec.model {
        let _ = writeln!(manifest, "\n[defaults]\nmodel = \"{m}\"");
    }
    let mut written = Vec::new();
    if let (Some(_), Some(_)) = (spec.clocks, spec.session_jumps) {
        anyhow::bail!("separate clocks are simulated for camps of single jumps, not sessions");
    }
    if let Some(n) = spec.session_jumps {
        let _ = writeln!(
            manifest,
            "# Session recordings of {n} jumps each (--session-jumps {n}): no phases files, so \
             `telemark batch` detects the jumps and splits the recordings"
        );
        for athlete in 1..=spec.athletes {
            for (side, ski) in [(Side::Left, "left"), (Side::Right, "right")] {
                let configs: Vec<JumpConfig> = (1..=n)
                    .map(|jump| {
                        let seed =
                            spec.seed * 1_000_000 + u64::from(athlete) * 1000 + u64::from(jump);
                        jump_config(side, seed, spec, field)
                    })
                    .collect();
                let session = simulate_session(&configs)?;
                let id = format!("a{athlete:02}-session-{ski}");
                let entry = format!("athlete = \"athlete {athlete}\"\nski = \"{ski}\"\n");
                let series = Series {
                    time: &session.time,
                    gyro: &session.gyro,
                    acc: &session.accel,
                    mag: &session.mag,
                    attitude: &session.attitude,
                    errors: &session.errors,
                };
                let w = write_recording_files(out, &id, &series, None, &entry, &mut manifest)?;
                written.push(w);
            }
        }
        write_atomic(&out.join("camp.toml"), |w| w.write_all(manifest.as_bytes()))?;
        return Ok(written);
    }
    let mut clocks =
        String::from("athlete,jump,left_id,right_id,offset_s,drift_ppm,sampling_phase\n");
    for athlete in 1..=spec.athletes {
        for jump in 1..=spec.jumps {
            // Both skis of a jump share the seed: the same jump, mirrored, different sensors.
            let seed = spec.seed * 1_000_000 + u64::from(athlete) * 1000 + u64::from(jump);
            let right_clock = spec.clocks.map_or(Clock::SHARED, |c| Clock::draw(c, seed));
            let ids = ["left", "right"].map(|ski| format!("a{athlete:02}-j{jump:02}-{ski}"));
            for ((side, ski), id) in [(Side::Left, "left"), (Side::Right, "right")]
                .into_iter()
                .zip(&ids)
            {
                let clock = match side {
                    Side::Left => Clock::SHARED,
                    Side::Right => right_clock,
                };
                let config = jump_config(side, seed, spec, field);
                let mut simulated = simulate_with_phase(&config, clock.sampling_phase)?;
                let phases = phases_of(&simulated, clock);
                if clock != Clock::SHARED {
                    for t in &mut simulated.time {
                        *t = clock.at(*t);
                    }
                }
                let entry =
                    format!("athlete = \"athlete {athlete}\"\njump = {jump}\nski = \"{ski}\"\n");
                let series = Series {
                    time: &simulated.time,
                    gyro: &simulated.gyro,
                    acc: &simulated.accel,
                    mag: &simulated.mag,
                    attitude: &simulated.attitude,
                    errors: &simulated.errors,
                };
                let w =
                    write_recording_files(out, id, &series, Some(&phases), &entry, &mut manifest)?;
                written.push(w);
            }
            let _ = writeln!(
                clocks,
                "athlete {athlete},{jump},{},{},{},{},{}",
                ids[0],
                ids[1],
                right_clock.offset_s,
                right_clock.drift_ppm,
                right_clock.sampling_phase
            );
        }
    }
    if spec.clocks.is_some() {
        write_atomic(&out.join(CLOCKS_TRUTH_FILE), |w| {
            w.write_all(clocks.as_bytes())
        })?;
    }
    write_atomic(&out.join("camp.toml"), |w| w.write_all(manifest.as_bytes()))?;
    Ok(written)
}

/// A paper-like jump (uncalibrated sensor drawn from `seed` and `side`) on `hill` with the given
/// transition shape and noise, in `field`.
fn jump_config(side: Side, seed: u64, spec: &CampSpec, field: [f64; 3]) -> JumpConfig {
    let hill = &spec.hill;
    let mut config = JumpConfig::paper_like(side, seed);
    config.hill.gamma = hill.inrun_angle_deg.to_radians();
    config.hill.alpha = hill.takeoff_angle_deg.to_radians();
    config.hill.azimuth = hill.azimuth_deg.to_radians();
    config.hill.transition = spec.transition;
    config.noise.gyro_by_class = spec.gyro_noise;
    if let Some(mag) = spec.mag_noise {
        config.noise.mag = mag;
    }
    config.field_ned = field;
    match spec.model.as_deref().and_then(telemark_models::by_name) {
        Some(model) => {
            let has = |stem: &str| model.parameters().iter().any(|p| p.name.starts_with(stem));
            let config = config.with_extra_errors(has("acc_bias_"), has("gyro_scale_"));
            if has("mount_") {
                config.with_mounting_error()
            } else {
                config
            }
        }
        None => config,
    }
}

/// Walking between two jumps of a session, s: out of the bindings, the skis carried back up and
/// laid into the track again.
const SESSION_WALK_S: f64 = 20.0;
/// Vertical acceleration of the walking steps, m/s², and their rate, Hz: keeps the specific force
/// far from free fall (the detector's flight candidates) and from rest (its static windows).
const STEP_ACCEL: f64 = 1.5;
const STEP_RATE: f64 = 1.8;

/// One sensor left running through several jumps, with the truth.
#[derive(Debug, Clone, Default)]
pub struct SimulatedSession {
    /// s, from 0, one sample interval apart throughout.
    pub time: Vec<f64>,
    /// True `[roll, pitch, yaw]`, rad; yaw relative to the hill axis, continuous (not wrapped).
    pub attitude: Vec<[f64; 3]>,
    pub gyro: Vec<[f64; 3]>,
    pub accel: Vec<[f64; 3]>,
    pub mag: Vec<[f64; 3]>,
    /// The sensor's errors, the same through the session (those of the first config).
    pub errors: SensorErrors,
}

/// Simulates a session: the jumps of `configs` (one ski, one sensor: every jump gets the first
/// config's sensor errors) one after the other, each from its rest in the in-run track to its
/// skis lying on the ground, joined by `SESSION_WALK_S` of walking from the one pose to the
/// next. The walk is built here from the simulator's frame conventions because the simulator
/// models one jump only; it is continuous in attitude and rate at both ends, so the readings are
/// those of one sensor that never stopped.
///
/// # Errors
/// An invalid config.
pub fn simulate_session(configs: &[JumpConfig]) -> Result<SimulatedSession> {
    let Some(first) = configs.first() else {
        anyhow::bail!("a session needs at least one jump");
    };
    let mut session = SimulatedSession {
        errors: first.errors,
        ..SimulatedSession::default()
    };
    let mut rng = StdRng::seed_from_u64(first.seed ^ 0x5e55_1011_0a1c_0b0d);
    for config in configs {
        let config = JumpConfig {
            errors: first.errors,
            rate: first.rate,
            ..config.clone()
        };
        let jump = sim::simulate(&config)?;
        // Whole turns added to this jump's yaw so that the truth stays continuous.
        let mut turns = 0.0;
        if let Some(&from) = session.attitude.last() {
            let start = jump.attitude[0];
            turns = ((from[2] - start[2]) / std::f64::consts::TAU).round() * std::f64::consts::TAU;
            walk(
                &mut session,
                &config,
                from,
                [start[0], start[1], start[2] + turns],
                &mut rng,
            );
        }
        for k in 0..jump.time.len() {
            let a = jump.attitude[k];
            session.push(
                first.rate,
                [a[0], a[1], a[2] + turns],
                jump.gyro[k],
                jump.accel[k],
                jump.mag[k],
            );
        }
    }
    Ok(session)
}

impl SimulatedSession {
    fn push(
        &mut self,
        rate: f64,
        attitude: [f64; 3],
        gyro: [f64; 3],
        accel: [f64; 3],
        mag: [f64; 3],
    ) {
        self.time.push(self.time.len() as f64 / rate);
        self.attitude.push(attitude);
        self.gyro.push(gyro);
        self.accel.push(accel);
        self.mag.push(mag);
    }
}

/// Appends the walk from pose `from` to pose `to` (rad): held poses 1.2-2.5 s apart joined by
/// minimum-jerk blends (zero rate at every pose, so C¹ at the joins), |roll| ≤ 40°, pitch in
/// [−40°, 30°] (far from the Euler singularity), and walking steps in the accelerometer; the
/// sensor errors and noise of `config`.
fn walk(
    session: &mut SimulatedSession,
    config: &JumpConfig,
    from: [f64; 3],
    to: [f64; 3],
    rng: &mut StdRng,
) {
    let deg = f64::to_radians;
    let mut knots = vec![(0.0, from)];
    let mut t = 0.0;
    loop {
        t += rng.random_range(1.2..2.5);
        if t > SESSION_WALK_S - 3.0 {
            break;
        }
        // Heading drifts from the old yaw to the new one, with the carrier's turns around it.
        let heading = from[2] + (to[2] - from[2]) * t / SESSION_WALK_S;
        knots.push((
            t,
            [
                rng.random_range(deg(-40.0)..deg(40.0)),
                rng.random_range(deg(-40.0)..deg(30.0)),
                heading + rng.random_range(deg(-60.0)..deg(60.0)),
            ],
        ));
    }
    knots.push((SESSION_WALK_S - 1.0, to));
    let pose = |t: f64| -> ([f64; 3], [f64; 3]) {
        let i = knots.partition_point(|k| k.0 <= t);
        if i == knots.len() {
            return (to, [0.0; 3]);
        }
        let ((t0, a), (t1, b)) = (knots[i - 1], knots[i]);
        let d = t1 - t0;
        let s = (t - t0) / d;
        let h = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
        let dh = 30.0 * s * s * (1.0 - s) * (1.0 - s) / d;
        (
            std::array::from_fn(|j| a[j] + (b[j] - a[j]) * h),
            std::array::from_fn(|j| (b[j] - a[j]) * dh),
        )
    };
    let field_i = sim::m_in(config.hill.azimuth) * Vector3::from(config.field_ned);
    let e = &config.errors;
    let noise = &config.noise;
    let mut normal3 = |sigma: f64| {
        let z: [f64; 3] = [(); 3].map(|()| rng.sample(StandardNormal));
        Vector3::from(z) * sigma
    };
    let n = (SESSION_WALK_S * config.rate).round() as usize;
    for k in 1..=n {
        let t = k as f64 / config.rate;
        let (att, rate) = pose(t);
        let m = sim::m_bi(att[0], att[1], att[2]);
        // Steps fade in and out, so the accelerometer is continuous at both rests.
        let fade = (std::f64::consts::PI * t / SESSION_WALK_S).sin().powi(2);
        let step = STEP_ACCEL * fade * (std::f64::consts::TAU * STEP_RATE * t).sin();
        let force = m * Vector3::new(0.0, 0.0, step - sim::GRAVITY);
        let gyro = Vector3::from(sim::body_rate(att, rate))
            + Vector3::from(e.gyro_bias)
            + normal3(noise.gyro_in(NoiseClass::Ground));
        let mag = Vector3::from(e.mag_scale)
            .add_scalar(1.0)
            .component_mul(&(m * field_i))
            + Vector3::from(e.mag_bias)
            + normal3(noise.mag);
        let accel = force + normal3(noise.accel);
        session.push(config.rate, att, gyro.into(), accel.into(), mag.into());
    }
}
