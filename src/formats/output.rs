//! The outputs: `attitude.csv`, `params.json`, `summary.csv`.
//!
//! Every output is written to a temporary file in the destination's folder, flushed to disk
//! and renamed over the destination, so an interrupted or failing run leaves either the
//! previous file or none, never a truncated one that a later script would read as a result.

mod params;

use std::io::{self, Write};
use std::path::Path;

use super::FormatError;

pub use params::{
    BridgedReport, ClassReport, ConsistencyReport, DisturbanceReport, ErrorCorrelationReport,
    KappaReport, Parameter, Params, StartReport, load_params, parse_params, write_params,
};

/// The estimated parameters, in the order of the model, with their units.
pub const PARAMETERS: [(&str, &str); 12] = [
    ("roll0", "deg"),
    ("pitch0", "deg"),
    ("yaw0", "deg"),
    ("gyro_bias_x", "rad/s"),
    ("gyro_bias_y", "rad/s"),
    ("gyro_bias_z", "rad/s"),
    ("mag_bias_x", "uT"),
    ("mag_bias_y", "uT"),
    ("mag_bias_z", "uT"),
    ("mag_scale_x", "1"),
    ("mag_scale_y", "1"),
    ("mag_scale_z", "1"),
];

/// The header of `attitude.csv`. The quaternion `q_w, q_x, q_y, q_z` (scalar first) is the
/// same attitude as the angles: the sensor relative to the reference frame (the hill frame of
/// a jump, local-level north-east-down otherwise), `v_ref = q v_sensor q*`.
pub const ATTITUDE_COLUMNS: [&str; 11] = [
    "time_s",
    "roll_deg",
    "pitch_deg",
    "yaw_deg",
    "roll_std_deg",
    "pitch_std_deg",
    "yaw_std_deg",
    "q_w",
    "q_x",
    "q_y",
    "q_z",
];

/// The unit quaternion of z-y-x Euler angles (roll, pitch, yaw, rad) from the reference frame
/// to the sensor: `q = q_z(yaw) ⊗ q_y(pitch) ⊗ q_x(roll)`, scalar first, with `q_w ≥ 0`.
pub fn quaternion_of_euler([roll, pitch, yaw]: [f64; 3]) -> [f64; 4] {
    let (sr, cr) = (roll / 2.0).sin_cos();
    let (sp, cp) = (pitch / 2.0).sin_cos();
    let (sy, cy) = (yaw / 2.0).sin_cos();
    let q = [
        cy * cp * cr + sy * sp * sr,
        cy * cp * sr - sy * sp * cr,
        cy * sp * cr + sy * cp * sr,
        sy * cp * cr - cy * sp * sr,
    ];
    if q[0] < 0.0 { q.map(|v| -v) } else { q }
}

/// Writes `path` atomically: `write` fills a temporary file in the same folder, which then
/// replaces `path`. If `write` fails, `path` is left as it was and the temporary file is
/// removed. The folder is created if needed.
pub fn write_atomic(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> io::Result<()>,
) -> Result<(), FormatError> {
    let err = |source| FormatError::Write {
        path: path.to_path_buf(),
        source,
    };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    std::fs::create_dir_all(dir).map_err(err)?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let prefix = format!(".{name}.");
    let mut builder = tempfile::Builder::new();
    builder.prefix(&prefix).suffix(".tmp");
    // Temporary files are private (0600) by default; an output is an ordinary file, so it gets
    // the permissions `File::create` would give it (0666 less the umask).
    #[cfg(unix)]
    builder.permissions(std::os::unix::fs::PermissionsExt::from_mode(0o666));
    let tmp = builder.tempfile_in(dir).map_err(err)?;
    {
        let mut w = io::BufWriter::new(tmp.as_file());
        write(&mut w).map_err(err)?;
        w.flush().map_err(err)?;
    }
    tmp.as_file().sync_all().map_err(err)?;
    tmp.persist(path).map_err(|e| err(e.error))?;
    Ok(())
}

/// One row of `attitude.csv`: one input sample, angles and 1σ in degrees, yaw relative to the
/// hill axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeRow {
    pub time_s: f64,
    pub angles_deg: [f64; 3],
    pub std_deg: [f64; 3],
}

impl AttitudeRow {
    /// The row's values in the order of [`ATTITUDE_COLUMNS`], the quaternion unrounded (the
    /// file prints it to 9 decimals): what the Python package returns as a table.
    pub fn values(&self) -> [f64; 11] {
        let [a, b, c] = self.angles_deg;
        let [d, e, f] = self.std_deg;
        let [qw, qx, qy, qz] = quaternion_of_euler(self.angles_deg.map(f64::to_radians));
        [self.time_s, a, b, c, d, e, f, qw, qx, qy, qz]
    }
}

/// Writes `attitude.csv`.
pub fn write_attitude(path: &Path, rows: &[AttitudeRow]) -> Result<(), FormatError> {
    write_atomic(path, |w| {
        writeln!(w, "{}", ATTITUDE_COLUMNS.join(","))?;
        for r in rows {
            let [time_s, a, b, c, d, e, f, qw, qx, qy, qz] = r.values();
            writeln!(
                w,
                "{time_s},{a},{b},{c},{d},{e},{f},{qw:.9},{qx:.9},{qy:.9},{qz:.9}"
            )?;
        }
        Ok(())
    })
}

/// The noise columns of `summary.csv`, each as `<name>`, `<name>_std`, `<name>_rel_std`: the σ
/// used (estimated, fixed or the paper's; a class merged into another gets that class's σ),
/// with its Cramér-Rao σ when estimated. Units: rad/s, µT, degrees for the pseudo attitude.
pub const NOISE_COLUMNS: [&str; 8] = [
    "gyro_noise@still",
    "gyro_noise@track",
    "gyro_noise@flight",
    "gyro_noise@ground",
    "mag_x_noise",
    "mag_y_noise",
    "mag_z_noise",
    "pseudo_attitude_noise",
];

/// One value of [`NOISE_COLUMNS`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NoiseValue {
    pub value: Option<f64>,
    pub std: Option<f64>,
    pub rel_std: Option<f64>,
}

/// Outcome of one recording in a batch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    Ok,
    NotConverged,
    Failed,
}

impl Status {
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::NotConverged => "not_converged",
            Status::Failed => "failed",
        }
    }
}

/// One row of `summary.csv`. A failed recording has only its id, status and error.
#[derive(Debug, Clone, PartialEq)]
pub struct SummaryRow {
    pub id: String,
    pub status: Status,
    pub error: String,
    pub iterations: Option<usize>,
    pub cost: Option<f64>,
    /// In the order of [`PARAMETERS`].
    pub values: Option<[f64; 12]>,
    pub rel_std: Option<[Option<f64>; 12]>,
    /// 1-based position of the jump in a session recording; `None` for a recording of one jump.
    pub jump_in_recording: Option<usize>,
    /// Take-off time on the recording's time axis, s (known unless the recording failed).
    pub takeoff_s: Option<f64>,
    /// σ of `roll0`, `pitch0`, `yaw0`, degrees: their relative σ is meaningless (see
    /// [`Parameter`]).
    pub initial_attitude_std: Option<[Option<f64>; 3]>,
    /// In the order of [`NOISE_COLUMNS`].
    pub noise: Option<[NoiseValue; 8]>,
    /// Every noise class within its consistency band.
    pub consistent: Option<bool>,
}

/// The columns `summary.csv` added after the first release, at the end so that readers by
/// position still find the older ones.
const SUMMARY_EXTRA: [&str; 5] = [
    "jump_in_recording",
    "takeoff_s",
    "roll0_std",
    "pitch0_std",
    "yaw0_std",
];

/// The header of `summary.csv`: `id,status,error,iterations,cost`, the 12 parameters, their
/// relative σ as `<name>_rel_std`, then `jump_in_recording` (which jump of a session
/// recording; empty for a recording of one jump), `takeoff_s`, the initial attitude's σ in
/// degrees as `roll0_std`, `pitch0_std`, `yaw0_std`, then the noise ([`NOISE_COLUMNS`]) and
/// `consistent`.
pub fn summary_header() -> Vec<String> {
    let mut h: Vec<String> = ["id", "status", "error", "iterations", "cost"]
        .map(String::from)
        .to_vec();
    h.extend(PARAMETERS.iter().map(|(n, _)| n.to_string()));
    h.extend(PARAMETERS.iter().map(|(n, _)| format!("{n}_rel_std")));
    h.extend(SUMMARY_EXTRA.map(String::from));
    for n in NOISE_COLUMNS {
        h.extend([n.to_owned(), format!("{n}_std"), format!("{n}_rel_std")]);
    }
    h.push("consistent".into());
    h
}

/// Writes `summary.csv` (quoted where an error message needs it).
pub fn write_summary(path: &Path, rows: &[SummaryRow]) -> Result<(), FormatError> {
    write_atomic(path, |w| {
        let mut csv = csv::Writer::from_writer(w);
        csv.write_record(summary_header())?;
        let opt = |x: Option<f64>| x.map(|v| v.to_string()).unwrap_or_default();
        for r in rows {
            let mut rec = vec![
                r.id.clone(),
                r.status.as_str().to_string(),
                r.error.clone(),
                r.iterations.map(|i| i.to_string()).unwrap_or_default(),
                opt(r.cost),
            ];
            match r.values {
                Some(v) => rec.extend(v.iter().map(|x| x.to_string())),
                None => rec.extend(std::iter::repeat_n(String::new(), 12)),
            }
            match r.rel_std {
                Some(v) => rec.extend(v.iter().map(|&x| opt(x))),
                None => rec.extend(std::iter::repeat_n(String::new(), 12)),
            }
            rec.push(
                r.jump_in_recording
                    .map(|j| j.to_string())
                    .unwrap_or_default(),
            );
            rec.push(opt(r.takeoff_s));
            match r.initial_attitude_std {
                Some(v) => rec.extend(v.iter().map(|&x| opt(x))),
                None => rec.extend(std::iter::repeat_n(String::new(), 3)),
            }
            match &r.noise {
                Some(v) => rec.extend(
                    v.iter()
                        .flat_map(|n| [opt(n.value), opt(n.std), opt(n.rel_std)]),
                ),
                None => rec.extend(std::iter::repeat_n(String::new(), 3 * NOISE_COLUMNS.len())),
            }
            rec.push(r.consistent.map(|c| c.to_string()).unwrap_or_default());
            csv.write_record(&rec)?;
        }
        csv.flush()?;
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formats::testutil;

    fn leftovers(dir: &Path) -> Vec<String> {
        std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".tmp"))
            .collect()
    }

    #[test]
    fn a_write_failing_midway_leaves_no_file() {
        let dir = testutil::dir();
        let p = dir.path().join("out/attitude.csv");
        let e = write_atomic(&p, |w| {
            writeln!(w, "time_s,roll_deg")?;
            writeln!(w, "0,1")?;
            Err(io::Error::other("interrupted"))
        })
        .unwrap_err();
        assert!(matches!(e, FormatError::Write { .. }));
        assert!(
            e.to_string()
                .contains("attitude.csv: cannot write: interrupted"),
            "{e}"
        );
        assert!(!p.exists());
        assert!(leftovers(p.parent().unwrap()).is_empty());
    }

    #[test]
    fn a_write_failing_midway_keeps_the_old_file() {
        let dir = testutil::dir();
        let p = testutil::write(&dir, "attitude.csv", "old complete file\n");
        let big = "x".repeat(1 << 20);
        let r = write_atomic(&p, |w| {
            w.write_all(big.as_bytes())?;
            Err(io::Error::other("disk full"))
        });
        assert!(r.is_err());
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "old complete file\n");
        assert!(leftovers(dir.path()).is_empty());
        // And a successful write replaces it whole.
        write_atomic(&p, |w| w.write_all(b"new\n")).unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "new\n");
        assert!(leftovers(dir.path()).is_empty());
    }

    #[test]
    fn attitude_csv_has_the_contract_header() {
        let dir = testutil::dir();
        let p = dir.path().join("attitude.csv");
        let rows = [
            AttitudeRow {
                time_s: 0.0,
                angles_deg: [1.0, -35.0, 0.5],
                std_deg: [0.1, 0.2, 0.3],
            },
            AttitudeRow {
                time_s: 0.01,
                angles_deg: [1.5, -34.5, 0.25],
                std_deg: [0.1, 0.2, 0.3],
            },
        ];
        write_attitude(&p, &rows).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(
            lines[0],
            "time_s,roll_deg,pitch_deg,yaw_deg,roll_std_deg,pitch_std_deg,yaw_std_deg,q_w,q_x,q_y,q_z"
        );
        assert!(
            lines[1].starts_with("0,1,-35,0.5,0.1,0.2,0.3,"),
            "{}",
            lines[1]
        );
        assert_eq!(lines.len(), 3);
    }

    #[test]
    fn the_quaternion_rotates_as_the_euler_angles() {
        // Independent reference: the direction cosine matrix M_BR of z-y-x angles (R_x R_y R_z)
        // against the rotation matrix of q, whose transpose it must be.
        let (r, p, y) = (0.3f64, -0.7f64, 2.1f64);
        let rx = [
            [1.0, 0.0, 0.0],
            [0.0, r.cos(), r.sin()],
            [0.0, -r.sin(), r.cos()],
        ];
        let ry = [
            [p.cos(), 0.0, -p.sin()],
            [0.0, 1.0, 0.0],
            [p.sin(), 0.0, p.cos()],
        ];
        let rz = [
            [y.cos(), y.sin(), 0.0],
            [-y.sin(), y.cos(), 0.0],
            [0.0, 0.0, 1.0],
        ];
        let mul = |a: [[f64; 3]; 3], b: [[f64; 3]; 3]| {
            let mut c = [[0.0; 3]; 3];
            for i in 0..3 {
                for j in 0..3 {
                    c[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
                }
            }
            c
        };
        let m_br = mul(rx, mul(ry, rz));
        let [w, x, yq, z] = quaternion_of_euler([r, p, y]);
        let r_rb = [
            [
                1.0 - 2.0 * (yq * yq + z * z),
                2.0 * (x * yq - w * z),
                2.0 * (x * z + w * yq),
            ],
            [
                2.0 * (x * yq + w * z),
                1.0 - 2.0 * (x * x + z * z),
                2.0 * (yq * z - w * x),
            ],
            [
                2.0 * (x * z - w * yq),
                2.0 * (yq * z + w * x),
                1.0 - 2.0 * (x * x + yq * yq),
            ],
        ];
        for i in 0..3 {
            for j in 0..3 {
                assert!((r_rb[i][j] - m_br[j][i]).abs() < 1e-12, "{i}{j}");
            }
        }
    }

    #[test]
    fn summary_csv_rows_for_ok_and_failed() {
        let dir = testutil::dir();
        let p = dir.path().join("summary.csv");
        let rows = [
            SummaryRow {
                id: "a1-j1-left".into(),
                status: Status::Ok,
                error: String::new(),
                iterations: Some(7),
                cost: Some(10.5),
                values: Some([1.0; 12]),
                rel_std: Some([Some(0.02); 12]),
                jump_in_recording: Some(2),
                takeoff_s: Some(81.25),
                initial_attitude_std: Some([Some(0.1), Some(0.2), None]),
                noise: Some(
                    [NoiseValue {
                        value: Some(0.05),
                        std: Some(0.001),
                        rel_std: Some(0.02),
                    }; 8],
                ),
                consistent: Some(true),
            },
            SummaryRow {
                id: "a1-j1-right".into(),
                status: Status::Failed,
                error: "rec.csv:5: column `acc_y`: `abc` is not a number".into(),
                iterations: None,
                cost: None,
                values: None,
                rel_std: None,
                jump_in_recording: None,
                takeoff_s: None,
                initial_attitude_std: None,
                noise: None,
                consistent: None,
            },
        ];
        write_summary(&p, &rows).unwrap();
        let mut reader = csv::Reader::from_path(&p).unwrap();
        let header: Vec<String> = reader.headers().unwrap().iter().map(String::from).collect();
        assert_eq!(header, summary_header());
        assert_eq!(header.len(), 5 + 24 + 5 + 24 + 1);
        assert_eq!(header[5], "roll0");
        assert_eq!(header[17], "roll0_rel_std");
        assert_eq!(header[29], "jump_in_recording");
        assert_eq!(header[33], "yaw0_std");
        let recs: Vec<csv::StringRecord> = reader.records().map(|r| r.unwrap()).collect();
        assert_eq!(&recs[0][1], "ok");
        assert_eq!(&recs[0][3], "7");
        assert_eq!(&recs[0][28], "0.02");
        assert_eq!(
            recs[0].iter().skip(29).take(5).collect::<Vec<_>>(),
            ["2", "81.25", "0.1", "0.2", ""]
        );
        assert_eq!(header[34], "gyro_noise@still");
        assert_eq!(header[35], "gyro_noise@still_std");
        assert_eq!(header[58], "consistent");
        assert_eq!(&recs[0][36], "0.02");
        assert_eq!(&recs[0][58], "true");
        assert!(recs[1].iter().skip(29).all(str::is_empty));
        assert_eq!(&recs[1][1], "failed");
        assert_eq!(
            &recs[1][2],
            "rec.csv:5: column `acc_y`: `abc` is not a number"
        );
        assert_eq!(&recs[1][5], "");
        assert_eq!(Status::NotConverged.as_str(), "not_converged");
    }

    #[cfg(unix)]
    #[test]
    fn outputs_get_ordinary_file_permissions() {
        use std::os::unix::fs::PermissionsExt;
        let dir = crate::formats::testutil::dir();
        let written = dir.path().join("attitude.csv");
        write_atomic(&written, |w| w.write_all(b"x\n")).unwrap();
        let plain = dir.path().join("plain.csv");
        std::fs::File::create(&plain).unwrap();
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode(&written), mode(&plain));
    }
}
