//! Flaws of field recordings added to a simulated one (issue 15): lost samples, a gyro that
//! clips, and local magnetic anomalies. The simulated jump itself stays the truth; the flawed
//! recording says which of its samples it kept and what it did to them, so that tests can judge
//! the estimator against the truth at every sample, the lost ones included.

use nalgebra::Vector3;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use super::{SimulatedJump, m_bi};

/// A gyro that clips its readings at `±limit` (rad/s) in `[from, to)`, as a sensor whose range
/// the motion there exceeds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Clip {
    pub limit: f64,
    pub from: f64,
    pub to: f64,
}

/// A local magnetic anomaly (steel in an in-run tower, a floodlight): a field fixed in the hill
/// frame, added to the Earth's for `duration` s from `start`. It rises and falls over
/// [`ANOMALY_RAMP`] of its duration at each end (raised cosines), as when the skier passes the
/// structure, and is flat in between.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Anomaly {
    pub start: f64,
    pub duration: f64,
    /// The field at its peak, hill frame, µT.
    pub field: [f64; 3],
}

/// Fraction of an anomaly's duration over which it rises (and falls).
pub const ANOMALY_RAMP: f64 = 0.15;

impl Anomaly {
    /// How much of the peak field is present at `t` (0 to 1).
    pub fn envelope(&self, t: f64) -> f64 {
        let s = (t - self.start) / self.duration;
        if !(0.0..=1.0).contains(&s) {
            return 0.0;
        }
        let edge = s.min(1.0 - s) / ANOMALY_RAMP;
        if edge >= 1.0 {
            1.0
        } else {
            0.5 - 0.5 * (std::f64::consts::PI * edge).cos()
        }
    }
}

/// What to do to a simulated recording.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Flaws {
    /// Intervals `[from, to)` whose samples are lost.
    pub gaps: Vec<(f64, f64)>,
    /// Probability that any other single sample (neither the first nor the last) is lost.
    pub drop_probability: f64,
    pub clip: Option<Clip>,
    pub anomalies: Vec<Anomaly>,
    /// Seeds the dropped samples.
    pub seed: u64,
}

/// A simulated recording with its flaws.
#[derive(Debug, Clone, PartialEq)]
pub struct FlawedJump {
    /// The recording as the flawed sensor gives it: the kept samples only, gyro clipped,
    /// anomalies in the magnetometer; its truth series (attitude, body rate) are those of the
    /// kept samples.
    pub recording: SimulatedJump,
    /// For every sample of the recording, its index in the simulated jump.
    pub kept: Vec<usize>,
    /// Per sample of the recording, the axes whose reading was clipped.
    pub clipped: Vec<[bool; 3]>,
    /// Per sample of the simulated jump, the anomalies' field in the magnetometer's reading
    /// (body frame, with the scale factor), µT.
    pub disturbance: Vec<[f64; 3]>,
}

/// Applies `flaws` to `jump`.
pub fn with_flaws(jump: &SimulatedJump, flaws: &Flaws) -> FlawedJump {
    let n = jump.time.len();
    let mut rng = StdRng::seed_from_u64(flaws.seed ^ 0x1f83_d9ab_fb41_bd6b);
    let field_scale = Vector3::from(jump.errors.mag_scale).add_scalar(1.0);
    let disturbance: Vec<[f64; 3]> = (0..n)
        .map(|k| {
            let t = jump.time[k];
            let d_i = flaws.anomalies.iter().fold(Vector3::zeros(), |d, a| {
                d + Vector3::from(a.field) * a.envelope(t)
            });
            let [r, p, y] = jump.attitude[k];
            field_scale.component_mul(&(m_bi(r, p, y) * d_i)).into()
        })
        .collect();
    let mut out = FlawedJump {
        recording: SimulatedJump {
            time: Vec::new(),
            attitude: Vec::new(),
            body_rate: Vec::new(),
            gyro: Vec::new(),
            accel: Vec::new(),
            mag: Vec::new(),
            ..jump.clone()
        },
        kept: Vec::new(),
        clipped: Vec::new(),
        disturbance,
    };
    for k in 0..n {
        let t = jump.time[k];
        let in_gap = flaws.gaps.iter().any(|&(a, b)| t >= a && t < b);
        // Draw for every sample, so that the drops do not depend on the gaps.
        let dropped = rng.random_bool(flaws.drop_probability.clamp(0.0, 1.0));
        if in_gap || (dropped && k > 0 && k + 1 < n) {
            continue;
        }
        let mut gyro = jump.gyro[k];
        let mut clipped = [false; 3];
        if let Some(c) = flaws.clip
            && t >= c.from
            && t < c.to
        {
            for (g, flag) in gyro.iter_mut().zip(&mut clipped) {
                if g.abs() >= c.limit {
                    *g = c.limit.copysign(*g);
                    *flag = true;
                }
            }
        }
        let d = out.disturbance[k];
        let r = &mut out.recording;
        r.time.push(t);
        r.attitude.push(jump.attitude[k]);
        r.body_rate.push(jump.body_rate[k]);
        r.gyro.push(gyro);
        r.accel.push(jump.accel[k]);
        r.mag.push(std::array::from_fn(|i| jump.mag[k][i] + d[i]));
        out.kept.push(k);
        out.clipped.push(clipped);
    }
    out
}
