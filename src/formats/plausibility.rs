//! Checks of what a recording's sensors read against what sensors can read: the Earth's field,
//! gravity, the range of any gyro, and a magnetometer whose axes turn with the gyro's. Each
//! rejects a recording whose values would otherwise be fitted as they are (a unit mistake, a
//! magnetometer mounted in its own frame) and names the likely mistake.

use nalgebra::{Matrix3, Rotation3, Vector3};

use super::FormatError;
use super::recording::{AccUnit, Axes, GyroUnit, MagUnit, Recording, STANDARD_GRAVITY};

/// Ratio of the magnetometer's median norm to the reference field beyond which (or below
/// its inverse) the recording is rejected. Uncalibrated low-cost magnetometers (biases up
/// to ~30 µT, scale errors ~10 %) stay well inside it; unit mistakes (×10, ×100, ×1000) do not.
pub const MAG_NORM_MAX_RATIO: f64 = 3.0;

/// Rejects a magnetometer whose median norm is far from the reference field's, naming the
/// unit the values look like when that explains it (e.g. values ~1000× too large: nT given
/// as µT). `unit` is the unit the file was loaded with.
pub fn check_mag_norm(
    rec: &Recording,
    unit: MagUnit,
    reference_ut: f64,
) -> Result<(), FormatError> {
    let median = median_norm(&rec.mag);
    let ratio = median / reference_ut;
    if (1.0 / MAG_NORM_MAX_RATIO..=MAG_NORM_MAX_RATIO).contains(&ratio) {
        return Ok(());
    }
    let size = if ratio > 1.0 {
        format!("values ~{:.0}× too large", ratio)
    } else {
        format!("values ~{:.0}× too small", 1.0 / ratio)
    };
    let likely = likely_unit(
        &MagUnit::ALL,
        unit,
        MagUnit::to_micro_tesla,
        ratio,
        MAG_NORM_MAX_RATIO,
    );
    let hint = Some(match likely {
        Some(u) => format!(
            "{size}: they look like {} given as {}; use --mag-unit {}",
            u.name(),
            unit.name(),
            u.name()
        ),
        None => format!("{size}: check the magnetometer unit and the sensor"),
    });
    Err(FormatError::MagnitudeMismatch {
        path: rec.path.clone(),
        median_ut: median,
        reference_ut,
        ratio,
        hint,
    })
}

/// The Earth's field at the surface is 22-67 µT (World Magnetic Model); a recording without a
/// site is checked against their geometric middle, which [`MAG_NORM_MAX_RATIO`] leaves
/// 13-115 µT.
pub const EARTH_FIELD_MIDDLE_UT: f64 = 38.4;

/// No MEMS gyro reads beyond ±4000 °/s: a recording whose rates exceed this, rad/s, is in
/// another unit.
pub const GYRO_MAX_RATE: f64 = 70.0;

/// More than this fraction of the samples beyond [`GYRO_MAX_RATE`] is a unit mistake, not a
/// glitch.
const GYRO_BEYOND_MAX_SHARE: f64 = 1e-3;

/// Ratio of the accelerometer's median norm to gravity beyond which (or below its inverse) the
/// recording is rejected: a body's acceleration and a sensor's bias stay well inside it, g and
/// mg (×0.1, ×100) do not.
const ACC_NORM_MAX_RATIO: f64 = 3.0;

/// The unit other than `used` (of `all`, with its factor to the checked one) in which values
/// read as `ratio` times what they should be would be within `max_ratio` of it, the nearest.
fn likely_unit<U: Copy + PartialEq>(
    all: &[U],
    used: U,
    factor: impl Fn(U) -> f64,
    ratio: f64,
    max_ratio: f64,
) -> Option<U> {
    // If the file were in unit u, its values would be ratio · f(u)/f(used) of what they should.
    all.iter()
        .copied()
        .filter(|&u| u != used)
        .map(|u| (u, (ratio * factor(u) / factor(used)).log10().abs()))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .filter(|&(_, distance)| distance < max_ratio.log10())
        .map(|(u, _)| u)
}

/// The norm of every sample of a three-axis sensor.
fn norms(v: &[[f64; 3]]) -> Vec<f64> {
    v.iter()
        .map(|a| (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt())
        .collect()
}

/// The median of [`norms`] (0 without samples).
fn median_norm(v: &[[f64; 3]]) -> f64 {
    let mut n = norms(v);
    n.sort_by(f64::total_cmp);
    n.get(n.len() / 2).copied().unwrap_or(0.0)
}

/// Rejects gyro readings faster than any gyro reads, naming deg/s when that explains them.
/// `unit` is the unit the file was loaded with.
pub fn check_gyro_range(rec: &Recording, unit: GyroUnit) -> Result<(), FormatError> {
    let norms = norms(&rec.gyro);
    let beyond = norms.iter().filter(|&&w| w > GYRO_MAX_RATE).count();
    if (beyond as f64) <= GYRO_BEYOND_MAX_SHARE * norms.len() as f64 {
        return Ok(());
    }
    let largest = norms.iter().copied().fold(0.0, f64::max);
    let degrees = GyroUnit::DegPerS.to_rad_per_s() / unit.to_rad_per_s();
    let hint = (unit == GyroUnit::RadPerS && largest * degrees <= GYRO_MAX_RATE)
        .then(|| "they look like deg/s given as rad/s; use --gyro-unit deg/s".to_owned());
    Err(FormatError::GyroOutOfRange {
        path: rec.path.clone(),
        share: 100.0 * beyond as f64 / norms.len() as f64,
        limit: GYRO_MAX_RATE,
        largest,
        hint,
    })
}

/// Rejects an accelerometer whose median norm is not about gravity (at rest it is gravity, and
/// in a recording's motion it stays near it), naming the unit the values look like when that
/// explains it. `unit` is the unit the file was loaded with.
pub fn check_acc_norm(rec: &Recording, unit: AccUnit) -> Result<(), FormatError> {
    let median = median_norm(&rec.acc);
    let ratio = median / STANDARD_GRAVITY;
    if (1.0 / ACC_NORM_MAX_RATIO..=ACC_NORM_MAX_RATIO).contains(&ratio) {
        return Ok(());
    }
    let likely = likely_unit(
        &AccUnit::ALL,
        unit,
        AccUnit::to_meters_per_s2,
        ratio,
        ACC_NORM_MAX_RATIO,
    );
    let hint = match likely {
        Some(u) => format!(
            "they look like {} given as {}; use --acc-unit {}",
            u.name(),
            unit.name(),
            u.name()
        ),
        None => format!(
            "check the accelerometer's unit ({}) and the sensor",
            unit.name()
        ),
    };
    Err(FormatError::AccelerationMismatch {
        path: rec.path.clone(),
        median,
        ratio,
        hint,
    })
}

/// Seconds over which the gyro turns the magnetometer's readings in [`check_mag_axes`].
const AXES_WINDOW_S: f64 = 0.2;
/// Smallest turn of a window that counts, rad.
const AXES_MIN_TURN: f64 = 0.1;
/// Windows with that much turning needed before the axes are judged.
const AXES_MIN_WINDOWS: usize = 20;
/// How much better another assignment of the axes must explain the turning to be named.
const AXES_MIN_RATIO: f64 = 3.0;

/// Rejects a magnetometer whose axes do not turn with the gyro's while another assignment of
/// its columns (a permutation with signs, as a magnetometer on its own die is often mounted:
/// `(y, x, −z)` on an MPU-9250) does, naming it. The turning is linear in the field, so an
/// assignment and its negation fit alike; the one named turns a right-handed frame into a
/// right-handed one (a rotation).
///
/// A field fixed in the reference frame, read with a bias `b`, turns in the sensor frame as
/// `m(t + T) − b = Rᵀ (m(t) − b)`, `R` the rotation the gyro integrates over `T`. Over windows
/// of [`AXES_WINDOW_S`] that turn by at least [`AXES_MIN_TURN`], each of the signed
/// permutations `P` of the columns that are rotations gets `b` by least squares and the RMS of
/// `P m(t + T) − Rᵀ P m(t) − (I − Rᵀ) b`; the recorded assignment is refused if another one's
/// is [`AXES_MIN_RATIO`] times smaller. The field's inhomogeneity, a disturbance or the
/// magnetometer's delay add to every assignment alike, and a recording that turns too little
/// is not judged.
pub fn check_mag_axes(rec: &Recording) -> Result<(), FormatError> {
    let n = rec.time.len();
    let mut windows: Vec<Turn> = Vec::new();
    let mut k = 0;
    while k + 1 < n {
        let mut turn = Rotation3::identity();
        let mut j = k;
        while j + 1 < n && rec.time[j + 1] - rec.time[k] <= AXES_WINDOW_S {
            let h = rec.time[j + 1] - rec.time[j];
            let w = 0.5 * (Vector3::from(rec.gyro[j]) + Vector3::from(rec.gyro[j + 1]));
            turn *= Rotation3::new(w * h);
            j += 1;
        }
        if j == k {
            k += 1;
            continue;
        }
        if turn.angle() >= AXES_MIN_TURN {
            let rt = turn.into_inner().transpose();
            windows.push(Turn {
                rt,
                before: Vector3::from(rec.mag[k]),
                after: Vector3::from(rec.mag[j]),
                of_bias: Matrix3::identity() - rt,
            });
        }
        k = j;
    }
    if windows.len() < AXES_MIN_WINDOWS {
        return Ok(());
    }
    // The bias's normal equations are the same for every assignment; only their right side is not.
    let normal: Matrix3<f64> = windows
        .iter()
        .map(|w| w.of_bias.transpose() * w.of_bias)
        .sum();
    let inverse = normal.try_inverse().unwrap_or_else(Matrix3::zeros);
    let rms_of = |p: &Matrix3<f64>| -> f64 {
        let misfit = |w: &Turn| p * w.after - w.rt * p * w.before;
        let rhs: Vector3<f64> = windows
            .iter()
            .map(|w| w.of_bias.transpose() * misfit(w))
            .sum();
        let b = inverse * rhs;
        let sum: f64 = windows
            .iter()
            .map(|w| (misfit(w) - w.of_bias * b).norm_squared())
            .sum();
        (sum / windows.len() as f64).sqrt()
    };
    let recorded = rms_of(&Matrix3::identity());
    let (best, best_rms) = signed_permutations()
        .into_iter()
        .map(|(name, p)| (name, rms_of(&p)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .expect("23 assignments");
    if best_rms * AXES_MIN_RATIO >= recorded {
        return Ok(());
    }
    Err(FormatError::MagAxes {
        path: rec.path.clone(),
        recorded_ut: recorded,
        best,
        best_ut: best_rms,
        windows: windows.len(),
    })
}

/// A stretch of turning in [`check_mag_axes`].
struct Turn {
    /// `Rᵀ`, the gyro's rotation over it transposed.
    rt: Matrix3<f64>,
    /// The magnetometer's readings at its ends.
    before: Vector3<f64>,
    after: Vector3<f64>,
    /// `I − Rᵀ`, which multiplies the bias.
    of_bias: Matrix3<f64>,
}

/// The 23 rotations among the signed permutations of three axes but the identity, each with
/// its columns named as `(mag_y, mag_x, −mag_z)`: the reading the magnetometer's x axis should
/// have been first.
fn signed_permutations() -> Vec<(String, Matrix3<f64>)> {
    Axes::rotations()
        .skip(1)
        .map(|axes| {
            let mut p = Matrix3::zeros();
            for (row, a) in axes.0.iter().enumerate() {
                p[(row, a.index)] = if a.negative { -1.0 } else { 1.0 };
            }
            let names = axes.0.map(|a| {
                let sign = if a.negative { "−" } else { "" };
                format!("{sign}mag_{}", ["x", "y", "z"][a.index])
            });
            (format!("({})", names.join(", ")), p)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 30 s at 100 Hz of a sensor turning at up to `scale` rad/s, its magnetometer reading a
    /// field of (20, 0, 40) µT with a bias of (10, −5, 3) µT and ±0.3 µT of a deterministic
    /// ripple, its columns assigned by `assign`.
    fn turning_magnetometer(scale: f64, assign: Matrix3<f64>) -> Recording {
        let (n, h) = (3000, 0.01);
        let rate = |t: f64| scale * Vector3::new(t.sin(), (0.7 * t).cos(), 0.5);
        let (field, bias) = (Vector3::new(20.0, 0.0, 40.0), Vector3::new(10.0, -5.0, 3.0));
        let mut attitude = Rotation3::identity();
        let (mut gyro, mut mag) = (Vec::new(), Vec::new());
        for k in 0..n {
            let t = k as f64 * h;
            let ripple = 0.3 * Vector3::new((37.0 * t).sin(), (53.0 * t).cos(), (71.0 * t).sin());
            let m = attitude.inverse() * field + bias + ripple;
            gyro.push(rate(t).into());
            mag.push((assign * m).into());
            attitude *= Rotation3::new(rate(t + 0.5 * h) * h);
        }
        Recording {
            path: "r.csv".into(),
            time: (0..n).map(|k| k as f64 * h).collect(),
            gyro,
            acc: vec![[0.0, 0.0, -9.81]; n],
            mag,
        }
    }

    #[test]
    fn a_magnetometer_in_its_own_frame_is_named_by_the_turning() {
        assert!(check_mag_axes(&turning_magnetometer(1.0, Matrix3::identity())).is_ok());
        // The MPU-9250's magnetometer: x and y swapped, z reversed.
        let mpu = Matrix3::new(0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0);
        let e = check_mag_axes(&turning_magnetometer(1.0, mpu)).unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, FormatError::MagAxes { .. }));
        assert!(
            msg.contains("but read as (mag_y, mag_x, −mag_z) they do"),
            "{msg}"
        );
        // Turned a quarter about z: named as the rotation that undoes it.
        let quarter = Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
        let msg = check_mag_axes(&turning_magnetometer(1.0, quarter))
            .unwrap_err()
            .to_string();
        assert!(msg.contains("read as (mag_y, −mag_x, mag_z)"), "{msg}");
        // All three reversed turn like the field's opposite: not told apart.
        assert!(check_mag_axes(&turning_magnetometer(1.0, -Matrix3::identity())).is_ok());
        // Too little turning to judge: no verdict, whatever the axes.
        assert!(check_mag_axes(&turning_magnetometer(0.02, mpu)).is_ok());
    }

    fn rec_with_mag(m: [f64; 3]) -> Recording {
        Recording {
            path: "r.csv".into(),
            time: (0..60).map(|i| i as f64 * 0.01).collect(),
            gyro: vec![[0.0; 3]; 60],
            acc: vec![[0.0; 3]; 60],
            mag: vec![m; 60],
        }
    }

    #[test]
    fn magnetometer_norm_names_the_likely_unit_mistake() {
        let reference = 48.0;
        // Uncalibrated but plausible: accepted.
        assert!(
            check_mag_norm(
                &rec_with_mag([45.0, 25.0, 30.0]),
                MagUnit::MicroTesla,
                reference
            )
            .is_ok()
        );
        let cases = [
            (
                [21000.0, 500.0, 43000.0],
                MagUnit::MicroTesla,
                "look like nT given as uT; use --mag-unit nT",
                "too large",
            ),
            (
                [210.0, 5.0, 430.0],
                MagUnit::MicroTesla,
                "look like mG given as uT; use --mag-unit mG",
                "too large",
            ),
            (
                [0.21, 0.005, 0.43],
                MagUnit::MicroTesla,
                "look like gauss given as uT; use --mag-unit gauss",
                "too small",
            ),
            (
                [21.0, 0.5, 43.0],
                MagUnit::NanoTesla,
                "look like uT given as nT; use --mag-unit uT",
                "too small",
            ),
        ];
        for (m, unit, hint, size) in cases {
            let rec = rec_with_mag(m.map(|x| x * unit.to_micro_tesla()));
            let e = check_mag_norm(&rec, unit, reference).unwrap_err();
            let msg = e.to_string();
            assert!(matches!(e, FormatError::MagnitudeMismatch { .. }));
            assert!(
                msg.starts_with("r.csv: columns `mag_x,mag_y,mag_z`: median norm"),
                "{msg}"
            );
            assert!(msg.contains(hint), "{msg}");
            assert!(msg.contains(size), "{msg}");
        }
        // No unit explains ×35: no unit is named.
        let msg = check_mag_norm(
            &rec_with_mag([1700.0, 0.0, 0.0]),
            MagUnit::MicroTesla,
            reference,
        )
        .unwrap_err()
        .to_string();
        assert!(
            msg.contains("values ~35× too large: check the magnetometer unit"),
            "{msg}"
        );
    }

    /// 1000 samples turning at `rate` rad/s about x, with `spikes` of them at 5000 rad/s, and the
    /// accelerometer reading `acc`.
    fn rec_turning(rate: f64, spikes: usize, acc: [f64; 3]) -> Recording {
        let n = 1000;
        let mut gyro = vec![[rate, 0.0, 0.0]; n];
        for w in gyro.iter_mut().take(spikes) {
            *w = [5000.0, 0.0, 0.0];
        }
        Recording {
            path: "r.csv".into(),
            time: (0..n).map(|i| i as f64 * 0.01).collect(),
            gyro,
            acc: vec![acc; n],
            mag: vec![[20.0, 0.0, 40.0]; n],
        }
    }

    #[test]
    fn gyro_rates_beyond_any_gyro_name_deg_per_s() {
        // 30 rad/s is fast (a stop turn) but possible; one glitch in a thousand is a glitch.
        assert!(check_gyro_range(&rec_turning(30.0, 1, [0.0; 3]), GyroUnit::RadPerS).is_ok());
        // 3 rad/s given in deg/s, read as rad/s.
        let e = check_gyro_range(
            &rec_turning(3f64.to_degrees(), 0, [0.0; 3]),
            GyroUnit::RadPerS,
        )
        .unwrap_err();
        assert!(matches!(e, FormatError::GyroOutOfRange { .. }));
        let msg = e.to_string();
        assert!(
            msg.starts_with(
                "r.csv: columns `gyro_x,gyro_y,gyro_z`: 100.0 % of the samples turn \
                             faster than 70 rad/s (up to 172 rad/s)"
            ),
            "{msg}"
        );
        assert!(msg.ends_with("use --gyro-unit deg/s"), "{msg}");
        // Glitches in one sample in fifty: no unit explains them.
        let msg = check_gyro_range(&rec_turning(1.0, 20, [0.0; 3]), GyroUnit::RadPerS)
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("2.0 % of the samples") && !msg.contains("--gyro-unit"),
            "{msg}"
        );
    }

    #[test]
    fn an_accelerometer_far_from_gravity_names_g_or_mg() {
        let at = |acc: [f64; 3], unit: AccUnit| check_acc_norm(&rec_turning(0.0, 0, acc), unit);
        // Gravity with a tilt and a 0.3 m/s² bias: accepted.
        assert!(at([3.0, 0.3, 9.4], AccUnit::MetersPerS2).is_ok());
        for (acc, unit, hint) in [
            (
                [0.3, 0.03, 0.95],
                AccUnit::MetersPerS2,
                "they look like g given as m/s^2; use --acc-unit g",
            ),
            (
                [300.0, 30.0, 950.0],
                AccUnit::MetersPerS2,
                "they look like mg given as m/s^2; use --acc-unit mg",
            ),
            // A file in m/s² loaded as g: its values come out 9.8 times too large.
            (
                [29.4, 2.9, 92.2],
                AccUnit::G,
                "they look like m/s^2 given as g; use --acc-unit m/s^2",
            ),
            (
                [0.0, 0.0, 0.02],
                AccUnit::MetersPerS2,
                "check the accelerometer's unit (m/s^2) and the sensor",
            ),
        ] {
            let e = at(acc, unit).unwrap_err();
            assert!(matches!(e, FormatError::AccelerationMismatch { .. }));
            let msg = e.to_string();
            assert!(
                msg.starts_with("r.csv: columns `acc_x,acc_y,acc_z`: median norm"),
                "{msg}"
            );
            assert!(msg.contains(hint), "{msg}");
        }
    }
}
