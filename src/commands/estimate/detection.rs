//! The phases found in a recording itself: its jumps when no phases file is given, and a
//! landing a phases file leaves out.

use std::ops::Range;

use anyhow::{Result, anyhow};
use telemark_estimator::detect::{
    DetectError, DetectSettings, Detection, JumpSegment, split_jumps,
};
use telemark_estimator::estimate::{self as est, HillGeometry, TrackRest};

use crate::formats::hill::Hill;
use crate::formats::mounting::check_mounting;
use crate::formats::phases::Phases;
use crate::formats::recording::{Axes, Recording};

/// One jump found in a recording by the phase detector.
#[derive(Debug, Clone)]
pub struct DetectedJump {
    /// Its samples in the recording: all of it for a recording of one jump; for a session, from
    /// the jump's start stillness to the next jump's (see `split_jumps`).
    pub samples: Range<usize>,
    /// As a phases file would give them, on the recording's time axis.
    pub phases: Phases,
    /// A line saying what was detected, then the detector's warnings.
    pub notes: Vec<String>,
}

/// The detector's jumps in `rec`.
fn split(rec: &Recording, geometry: HillGeometry) -> Result<Vec<JumpSegment>, DetectError> {
    split_jumps(
        &rec.time,
        &rec.gyro,
        &rec.acc,
        &rec.mag,
        geometry,
        &DetectSettings::default(),
    )
}

/// A detection's phases as a phases file would give them.
fn phases_of(detection: &Detection) -> Phases {
    Phases::from(&est::Phases::from_times(
        &detection.phases,
        TrackRest::WindowEndingAtInrun,
    ))
}

/// The `--axes` (composed with `read_with`) under which the detector finds jumps in `rec` and
/// the sensor is in the ski's axes in each.
fn axes_finding_jumps(rec: &Recording, geometry: HillGeometry, read_with: &Axes) -> Vec<String> {
    let angles = (geometry.gamma, geometry.alpha);
    Axes::rotations()
        .skip(1)
        .filter(|axes| {
            let turned = rec.turned(axes);
            split(&turned, geometry).is_ok_and(|segments| {
                segments.iter().all(|s| {
                    check_mounting(&turned, &phases_of(&s.detection), angles, &Axes::default())
                        .is_ok()
                })
            })
        })
        .map(|axes| read_with.then(&axes).name())
        .collect()
}

/// The jumps found in the recording itself (no phases file given), each with its phases as a
/// phases file would give them. A recording of one jump gives one; a session recording (the
/// sensor left running through several jumps) is split into its jumps. A doubtful detection is
/// an error that asks for a phases file. Where no jump is found, the sensor may be turned on
/// the ski: the error names the `--axes` (composed with `read_with`, those `rec` was read with)
/// with which one is.
pub fn detect_jumps(rec: &Recording, hill: &Hill, read_with: &Axes) -> Result<Vec<DetectedJump>> {
    let geometry = hill.geometry();
    let segments = split(rec, geometry).map_err(|e| {
        let turned = match e {
            DetectError::NoJump(_) => axes_finding_jumps(rec, geometry, read_with),
            _ => Vec::new(),
        };
        let hint = if turned.is_empty() {
            String::new()
        } else {
            format!(
                "; read with --axes {} the detector finds a jump: the sensor looks turned on the \
                 ski",
                turned.join(" or ")
            )
        };
        anyhow!(
            "{}: automatic phase detection: {e}{hint}",
            rec.path.display()
        )
    })?;
    let count = segments.len();
    Ok(segments
        .into_iter()
        .map(|segment| {
            let detection = segment.detection;
            let phases = phases_of(&detection);
            let what = if count == 1 {
                "phases detected from the recording".to_owned()
            } else {
                format!(
                    "phases detected in samples {}-{} ({:.2}-{:.2} s) of the recording",
                    segment.samples.start,
                    segment.samples.end - 1,
                    rec.time[segment.samples.start],
                    rec.time[segment.samples.end - 1]
                )
            };
            let mut notes = vec![format!("no phases file: {what}: {}", detection.phases)];
            notes.extend(detection.warnings.iter().map(ToString::to_string));
            DetectedJump {
                samples: segment.samples,
                phases,
                notes,
            }
        })
        .collect())
}

/// Fills in the landing of phases from a file without one, from the detector when it finds
/// the same take-off (within 0.2 s); says what was done.
pub(super) fn detect_landing(rec: &Recording, hill: &Hill, phases: &mut Phases) -> String {
    let geometry = hill.geometry();
    let detected = telemark_estimator::detect::detect(
        &rec.time,
        &rec.gyro,
        &rec.acc,
        &rec.mag,
        geometry,
        &DetectSettings::default(),
    );
    let path = phases.source.path.display().to_string();
    match detected {
        Ok(d)
            if (d.phases.takeoff - phases.takeoff).abs() <= 0.2
                && d.phases.landing > phases.takeoff =>
        {
            phases.landing = Some(d.phases.landing);
            format!(
                "{path} has no landing: the landing was detected at {:.2} s",
                d.phases.landing
            )
        }
        Ok(d) => format!(
            "{path} has no landing, and the detector's take-off ({:.2} s) is not the file's \
             ({:.2} s): the flight and the ground after it share one noise class",
            d.phases.takeoff, phases.takeoff
        ),
        Err(e) => format!(
            "{path} has no landing, and none was detected ({e}): the flight and the ground \
             after it share one noise class"
        ),
    }
}
