//! Whether a ski's sensor is mounted in the ski's axes (x to the tip, y right, z down through
//! the sole), from what the hill's geometry fixes. On the straight in-run the accelerometer
//! reads gravity's `−g cos γ` along z (its component along the slope is what the skier's own
//! acceleration cancels, less friction and drag), and from the transition to the take-off the
//! ski pitches up by `γ − α` about y. A sensor turned on the ski fits the pseudo attitude as
//! well as it can: one turned by 90° about z was reported `ok`, its attitude 93° off. It is
//! refused instead, with the mounting the readings show.

use nalgebra::{Rotation3, Vector3};

use super::FormatError;
use super::phases::Phases;
use super::recording::{Axes, Recording, SignedAxis};

/// Before the transition's start, s, from which the pitch-up is integrated (to the take-off),
/// so that phases a little late do not cut it short.
const PITCH_UP_LEAD_S: f64 = 0.5;
/// The least pitch-up, rad, that is judged: below it a hill's geometry fixes no axis.
const MIN_PITCH_UP: f64 = 0.087;
/// The share of the expected pitch-up, and of the in-run's `g cos γ`, an axis must carry.
const MIN_SHARE: f64 = 0.5;
/// Fewest in-run samples for its mean specific force.
const MIN_INRUN_SAMPLES: usize = 10;
const GRAVITY: f64 = 9.81;

/// The component of `v` largest in magnitude, as a signed axis.
fn largest(v: &Vector3<f64>) -> SignedAxis {
    let index = v.iamax();
    SignedAxis {
        index,
        negative: v[index] < 0.0,
    }
}

fn unit_vector(a: SignedAxis) -> Vector3<f64> {
    let mut v = Vector3::zeros();
    v[a.index] = if a.negative { -1.0 } else { 1.0 };
    v
}

/// Refuses a jump recording whose sensor is not in the ski's axes, naming the `--axes` that
/// reads it in them when the pitch-up and the in-run's gravity each fall on one axis.
/// `rec` was read with `read_with`; `gamma` and `alpha` are the hill's in-run and take-off
/// angles, rad; the gyro's bias is its mean in the static windows, or on the straight in-run
/// without any. A recording without an in-run or a pitch-up to judge by passes.
pub fn check_mounting(
    rec: &Recording,
    phases: &Phases,
    (gamma, alpha): (f64, f64),
    read_with: &Axes,
) -> Result<(), FormatError> {
    let pitch_up = gamma - alpha;
    let within = |t: f64, (a, b): (f64, f64)| t >= a && t <= b;
    let inrun: Vec<usize> = (0..rec.time.len())
        .filter(|&k| {
            let t = rec.time[k];
            t >= phases.inrun_start && t < phases.transition_start
        })
        .collect();
    let turning = (phases.transition_start - PITCH_UP_LEAD_S, phases.takeoff);
    let turning: Vec<usize> = (0..rec.time.len())
        .filter(|&k| within(rec.time[k], turning))
        .collect();
    if pitch_up < MIN_PITCH_UP || inrun.len() < MIN_INRUN_SAMPLES || turning.len() < 2 {
        return Ok(());
    }
    let at_rest: Vec<usize> = (0..rec.time.len())
        .filter(|&k| {
            phases
                .static_windows
                .iter()
                .any(|w| within(rec.time[k], (w[0], w[1])))
        })
        .collect();
    // Without a rest, the straight in-run holds the ski's attitude still as well.
    let bias = mean(
        &rec.gyro,
        if at_rest.is_empty() { &inrun } else { &at_rest },
    );
    let mut turn = Rotation3::identity();
    for pair in turning.windows(2) {
        let (j, k) = (pair[0], pair[1]);
        let w = 0.5 * (Vector3::from(rec.gyro[j]) + Vector3::from(rec.gyro[k])) - bias;
        turn *= Rotation3::new(w * (rec.time[k] - rec.time[j]));
    }
    let turned = turn.scaled_axis();
    let gravity = mean(&rec.acc, &inrun);
    let down = GRAVITY * gamma.cos();
    // A logger without an accelerometer (zeros in its columns) leaves the pitch-up alone.
    let gravity_read = gravity.norm() > MIN_SHARE * down;
    if turned.y > MIN_SHARE * pitch_up
        && turned.iamax() == 1
        && (!gravity_read || (gravity.z < -MIN_SHARE * down && gravity.iamax() == 2))
    {
        return Ok(());
    }
    let degrees = turned.map(|v| rounded(v.to_degrees(), 0));
    let read = gravity.map(|v| rounded(v, 1));
    let seen = format!(
        "from the transition to the take-off the gyro turns by ({}, {}, {})° about x, y, z, \
         where the hill gives a pitch-up of {:.0}° about y, and on the in-run the accelerometer \
         reads ({}, {}, {}) m/s², where gravity gives about -{down:.1} along z",
        degrees.x,
        degrees.y,
        degrees.z,
        pitch_up.to_degrees(),
        read.x,
        read.y,
        read.z,
    );
    let lateral = largest(&turned);
    let mut sole = largest(&gravity);
    // The sole's axis reads −g cos γ: the sensor axis reading it positive points up.
    sole.negative = !sole.negative;
    let clear = turned[lateral.index].abs() > MIN_SHARE * pitch_up
        && gravity[sole.index].abs() > MIN_SHARE * down
        && lateral.index != sole.index;
    let verdict = if clear {
        let tip = largest(&unit_vector(lateral).cross(&unit_vector(sole)));
        let axes = read_with.then(&Axes([tip, lateral, sole]));
        format!(
            "the sensor is turned on the ski: the ski's x, y, z are the file's ({}); use --axes {}",
            axes.0.map(SignedAxis::name).join(", "),
            axes.name()
        )
    } else {
        "the sensor is not in the ski's axes, or the phases are not this jump's".to_owned()
    };
    Err(FormatError::Mounting {
        path: rec.path.clone(),
        seen,
        verdict,
    })
}

/// `v` to `digits` decimals, without the sign of a value that rounds to zero.
fn rounded(v: f64, digits: usize) -> String {
    let text = format!("{v:.digits$}");
    if text
        .trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        text.trim_start_matches('-').to_owned()
    } else {
        text
    }
}

/// The mean of `v` over the samples `at` (zero without any).
fn mean(v: &[[f64; 3]], at: &[usize]) -> Vector3<f64> {
    if at.is_empty() {
        return Vector3::zeros();
    }
    at.iter()
        .map(|&k| Vector3::from(v[k]))
        .sum::<Vector3<f64>>()
        / at.len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    const GAMMA_DEG: f64 = 35.0;
    const ALPHA_DEG: f64 = 10.5;

    /// A ski at rest in the track for 1 s, sliding down the straight in-run for 4 s (where
    /// friction and drag leave 1 m/s² of the slope's pull read along x), pitching up from −γ to −α in 1.5 s, on the table for
    /// 0.5 s, at 100 Hz, its sensor reading `turned` of the ski's axes: sensor axis `i` reads
    /// the ski's `turned[i]` (a signed index, 1-based: −2 is minus the ski's y).
    fn ski(turned: [i32; 3]) -> (Recording, Phases) {
        let (gamma, alpha) = (GAMMA_DEG.to_radians(), ALPHA_DEG.to_radians());
        let h = 0.01;
        let n = 700;
        // Gyro biases of 11-14 °/s, as on the paper's sensors: 25° over the 2 s judged.
        let bias = [0.2, -0.25, 0.22];
        let (mut time, mut gyro, mut acc, mut mag) = (vec![], vec![], vec![], vec![]);
        for k in 0..n {
            let t = k as f64 * h;
            let (pitch, rate) = if t < 5.0 {
                (-gamma, 0.0)
            } else if t < 6.5 {
                let s = (t - 5.0) / 1.5;
                (-gamma + (gamma - alpha) * s, (gamma - alpha) / 1.5)
            } else {
                (-alpha, 0.0)
            };
            let along = if (1.0..5.0).contains(&t) {
                -1.0
            } else {
                GRAVITY * pitch.sin()
            };
            let ski_gyro = [bias[0], rate + bias[1], bias[2]];
            let ski_acc = [along, 0.0, -GRAVITY * pitch.cos()];
            let read = |v: [f64; 3]| {
                turned.map(|a| {
                    let value = v[a.unsigned_abs() as usize - 1];
                    if a < 0 { -value } else { value }
                })
            };
            time.push(t);
            gyro.push(read(ski_gyro));
            acc.push(read(ski_acc));
            mag.push([20.0, 0.0, 44.0]);
        }
        let rec = Recording {
            path: "ski.csv".into(),
            time,
            gyro,
            acc,
            mag,
        };
        let phases = Phases {
            inrun_start: 0.0,
            transition_start: 5.0,
            table_start: 6.5,
            takeoff: 7.0,
            landing: None,
            static_windows: vec![[0.0, 0.95]],
            source: Default::default(),
        };
        (rec, phases)
    }

    const HILL: (f64, f64) = (GAMMA_DEG.to_radians(), ALPHA_DEG.to_radians());

    fn check(turned: [i32; 3]) -> Result<(), FormatError> {
        let (rec, phases) = ski(turned);
        check_mounting(&rec, &phases, HILL, &Axes::default())
    }

    #[test]
    fn a_sensor_in_the_skis_axes_passes() {
        check([1, 2, 3]).unwrap();
    }

    #[test]
    fn a_turned_sensor_is_refused_with_the_skis_axes_in_its_columns() {
        // Turned by 90° about z (its x along the ski's y), back to front, upside down.
        for (turned, axes, option) in [
            ([2, -1, 3], "(−y, x, z)", "-y,x,z"),
            ([-1, -2, 3], "(−x, −y, z)", "-x,-y,z"),
            ([1, -2, -3], "(x, −y, −z)", "x,-y,-z"),
            ([3, 1, 2], "(y, z, x)", "y,z,x"),
        ] {
            let msg = check(turned).unwrap_err().to_string();
            assert!(
                msg.starts_with("ski.csv: columns `gyro_*`, `acc_*`, `mag_*`: from the transition"),
                "{msg}"
            );
            assert!(
                msg.ends_with(&format!(
                    "the ski's x, y, z are the file's {axes}; use --axes {option}"
                )),
                "{turned:?}: {msg}"
            );
            // Read with the axes named, the recording passes.
            let (rec, phases) = ski(turned);
            let named: Axes = option.parse().unwrap();
            check_mounting(&rec.turned(&named), &phases, HILL, &named).unwrap();
        }
    }

    #[test]
    fn the_axes_named_are_those_of_the_file_whatever_it_was_read_with() {
        // A sensor in the ski's axes read as if turned: the fix is to read it as it is.
        let (rec, phases) = ski([1, 2, 3]);
        let wrong: Axes = "y,-x,z".parse().unwrap();
        let msg = check_mounting(&rec.turned(&wrong), &phases, HILL, &wrong)
            .unwrap_err()
            .to_string();
        assert!(msg.ends_with("use --axes x,y,z"), "{msg}");
    }

    #[test]
    fn without_a_rest_the_in_run_gives_the_gyros_bias() {
        let (rec, mut phases) = ski([2, -1, 3]);
        phases.static_windows.clear();
        let msg = check_mounting(&rec, &phases, HILL, &Axes::default())
            .unwrap_err()
            .to_string();
        assert!(msg.ends_with("use --axes -y,x,z"), "{msg}");
        let (rec, mut phases) = ski([1, 2, 3]);
        phases.static_windows.clear();
        check_mounting(&rec, &phases, HILL, &Axes::default()).unwrap();
    }

    #[test]
    fn without_an_accelerometer_the_pitch_up_alone_is_judged() {
        for (turned, passes) in [([1, 2, 3], true), ([2, -1, 3], false)] {
            let (mut rec, phases) = ski(turned);
            rec.acc.fill([0.0; 3]);
            let result = check_mounting(&rec, &phases, HILL, &Axes::default());
            assert_eq!(result.is_ok(), passes, "{turned:?}: {result:?}");
        }
    }

    #[test]
    fn without_a_clear_axis_the_phases_are_named_too() {
        let (mut rec, phases) = ski([1, 2, 3]);
        // No pitch-up at all: the phases are not where the ski turned.
        for w in &mut rec.gyro {
            w[1] = -0.03;
        }
        let msg = check_mounting(&rec, &phases, HILL, &Axes::default())
            .unwrap_err()
            .to_string();
        assert!(
            msg.ends_with("the sensor is not in the ski's axes, or the phases are not this jump's"),
            "{msg}"
        );
    }
}
