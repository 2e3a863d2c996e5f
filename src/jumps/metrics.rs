//! The jump metrics: time series over the flight and summary numbers, each with its σ.
//!
//! Angles are the estimated z-y-x Euler angles from the hill frame (x horizontal along the hill
//! axis, y right, z down) to each ski (x to the tip), so "pitch" is relative to the horizontal
//! and "yaw" to the hill axis. Outward is positive for each ski: a left ski's opening is its
//! negative yaw and its roll its negative roll, so a symmetric V has equal values on both
//! skis. README ("Jump analysis") defines every metric with a sketch and its source.
//!
//! **σ.** `attitude.csv` gives each angle's achievable σ but not the correlations between the
//! angles of one ski, nor between its samples at different times. A metric is first-order in
//! the angles, `δm = Σ ∂m/∂a · δa`; for each ski its σ is taken as `Σ |∂m/∂a| σ_a`, which
//! bounds the first-order σ whatever those correlations are (and equals it when they are ±1:
//! an estimate's attitude error is a slow drift, nearly fully correlated over a flight). The
//! two skis' estimates are independent, so their parts add in quadrature. The derivatives are
//! one-sided differences taking the steeper side, which is right at a kink (the V-angle at 0).

use super::inputs::{Attitude, AttitudeAt};

/// A value with its σ split by the ski it comes from (each part a bound, see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Value {
    pub value: f64,
    pub std_left: f64,
    pub std_right: f64,
}

impl Value {
    pub fn std(&self) -> f64 {
        self.std_left.hypot(self.std_right)
    }
}

/// Which skis a series needs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Needs {
    Left,
    Right,
    Both,
}

/// One time series: its column name in `metrics.csv`, what it is, and how it is computed
/// from the left and right angles `[roll, pitch, yaw]` (degrees) and the skis' pitch on the
/// landing slope (`ground`, degrees; used by the pitch relative to the slope).
pub struct SeriesDef {
    pub name: &'static str,
    pub description: &'static str,
    pub needs: Needs,
    f: fn(&[f64; 3], &[f64; 3], [f64; 2]) -> f64,
}

/// The ski's long axis in the hill frame.
fn long_axis(a: &[f64; 3]) -> [f64; 3] {
    let (p, y) = (a[1].to_radians(), a[2].to_radians());
    [p.cos() * y.cos(), p.cos() * y.sin(), -p.sin()]
}

/// The angle between the two skis' long axes, degrees (atan2 of |cross| and dot: accurate
/// near 0 where acos is not).
pub fn v_angle(l: &[f64; 3], r: &[f64; 3]) -> f64 {
    let (a, b) = (long_axis(l), long_axis(r));
    let cross = [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ];
    let norm = (cross[0].powi(2) + cross[1].powi(2) + cross[2].powi(2)).sqrt();
    let dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    norm.atan2(dot).to_degrees()
}

fn wrap(d: f64) -> f64 {
    super::inputs::wrap_deg(d)
}

/// The time series of `metrics.csv`, in order.
pub const SERIES: [SeriesDef; 13] = [
    SeriesDef {
        name: "v_angle",
        description: "angle between the two skis' long axes",
        needs: Needs::Both,
        f: |l, r, _| v_angle(l, r),
    },
    SeriesDef {
        name: "v_angle_horizontal",
        description: "V-angle projected on the horizontal plane (right yaw minus left yaw)",
        needs: Needs::Both,
        f: |l, r, _| wrap(r[2] - l[2]),
    },
    SeriesDef {
        name: "opening_left",
        description: "left ski's yaw outward from the hill axis",
        needs: Needs::Left,
        f: |l, _, _| -l[2],
    },
    SeriesDef {
        name: "opening_right",
        description: "right ski's yaw outward from the hill axis",
        needs: Needs::Right,
        f: |_, r, _| r[2],
    },
    SeriesDef {
        name: "roll_left",
        description: "left ski's roll about its long axis, outer edge down positive",
        needs: Needs::Left,
        f: |l, _, _| -l[0],
    },
    SeriesDef {
        name: "roll_right",
        description: "right ski's roll about its long axis, outer edge down positive",
        needs: Needs::Right,
        f: |_, r, _| r[0],
    },
    SeriesDef {
        name: "pitch_left",
        description: "left ski's pitch to the horizontal, tip up positive",
        needs: Needs::Left,
        f: |l, _, _| l[1],
    },
    SeriesDef {
        name: "pitch_right",
        description: "right ski's pitch to the horizontal, tip up positive",
        needs: Needs::Right,
        f: |_, r, _| r[1],
    },
    SeriesDef {
        name: "pitch_slope_left",
        description: "left ski's pitch relative to the landing slope (its pitch on the snow after the landing)",
        needs: Needs::Left,
        f: |l, _, g| l[1] - g[0],
    },
    SeriesDef {
        name: "pitch_slope_right",
        description: "right ski's pitch relative to the landing slope (its pitch on the snow after the landing)",
        needs: Needs::Right,
        f: |_, r, g| r[1] - g[1],
    },
    SeriesDef {
        name: "opening_asymmetry",
        description: "right ski's opening minus the left's",
        needs: Needs::Both,
        f: |l, r, _| r[2] + l[2],
    },
    SeriesDef {
        name: "roll_asymmetry",
        description: "right ski's outward roll minus the left's",
        needs: Needs::Both,
        f: |l, r, _| r[0] + l[0],
    },
    SeriesDef {
        name: "pitch_asymmetry",
        description: "right ski's pitch minus the left's",
        needs: Needs::Both,
        f: |l, r, _| r[1] - l[1],
    },
];

/// The flight on the reference clock (the left ski's, or the right's for a right ski alone), s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Flight {
    pub takeoff: f64,
    pub landing: f64,
}

impl Flight {
    pub fn duration(&self) -> f64 {
        self.landing - self.takeoff
    }
}

/// The series are written from this long before the take-off to this long after the landing, s.
pub const BEFORE_TAKEOFF_S: f64 = 0.5;
pub const AFTER_LANDING_S: f64 = 1.0;
/// The skis' pitch on the landing slope: the mean over this window after the landing, s.
pub const GROUND_WINDOW_S: (f64, f64) = (0.2, 0.7);

/// One ski's attitude on the reference clock: its own time is the reference's + `offset`.
#[derive(Clone, Copy)]
pub struct OnClock<'a> {
    pub attitude: &'a Attitude,
    pub offset: f64,
}

impl OnClock<'_> {
    fn at(&self, t: f64) -> Option<AttitudeAt> {
        self.attitude.at(t + self.offset)
    }
}

/// The metrics of one jump.
#[derive(Debug, Clone, PartialEq)]
pub struct JumpMetrics {
    /// s since the take-off, on the reference clock.
    pub time: Vec<f64>,
    /// Per entry of [`SERIES`], one value per time (`None` where a ski is missing).
    pub series: Vec<Vec<Option<Value>>>,
    pub summary: Vec<Summary>,
    pub notes: Vec<String>,
}

/// One summary number.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    pub name: &'static str,
    pub unit: &'static str,
    pub value: Option<Value>,
}

/// Computes every series and summary number of a jump from whichever skis it has.
pub fn compute(left: Option<OnClock>, right: Option<OnClock>, flight: Flight) -> JumpMetrics {
    let mut notes = Vec::new();
    let reference = left
        .or(right)
        .expect("a jump has at least one ski")
        .attitude;
    let shift = left.or(right).map_or(0.0, |s| s.offset);
    let time: Vec<f64> = reference
        .time
        .iter()
        .map(|t| t - shift)
        .filter(|t| {
            (flight.takeoff - BEFORE_TAKEOFF_S..=flight.landing + AFTER_LANDING_S).contains(t)
        })
        .collect();
    let ground = |ski: Option<OnClock>| -> Option<Value> {
        let ski = ski?;
        let (a, b) = GROUND_WINDOW_S;
        let samples: Vec<AttitudeAt> = ski
            .attitude
            .time
            .iter()
            .map(|t| t - ski.offset)
            .filter(|t| (flight.landing + a..=flight.landing + b).contains(t))
            .filter_map(|t| ski.at(t))
            .collect();
        let n = samples.len() as f64;
        (n > 0.0).then(|| Value {
            value: samples.iter().map(|s| s.angles[1]).sum::<f64>() / n,
            std_left: samples.iter().map(|s| s.std[1]).sum::<f64>() / n,
            std_right: 0.0,
        })
    };
    // Each ski's ground pitch carries its σ in `std_left` here; `landing_slope` sorts them.
    let grounds = [ground(left), ground(right)];
    if left.is_some() && grounds[0].is_none() || right.is_some() && grounds[1].is_none() {
        notes.push(format!(
            "a ski's recording ends before {:.1} s after the landing: no pitch relative to the slope",
            GROUND_WINDOW_S.1
        ));
    }
    let series: Vec<Vec<Option<Value>>> = SERIES
        .iter()
        .map(|def| {
            time.iter()
                .map(|&t| {
                    let l = left.and_then(|s| s.at(t));
                    let r = right.and_then(|s| s.at(t));
                    evaluate(def, l, r, grounds)
                })
                .collect()
        })
        .collect();
    let time: Vec<f64> = time.iter().map(|t| t - flight.takeoff).collect();
    let mut m = JumpMetrics {
        time,
        series,
        summary: Vec::new(),
        notes,
    };
    let mut notes = m.notes.clone();
    m.summary = summarise(&m, flight, grounds, &mut notes);
    m.notes = notes;
    m
}

/// One series at one instant, with the σ parts of each ski.
fn evaluate(
    def: &SeriesDef,
    l: Option<AttitudeAt>,
    r: Option<AttitudeAt>,
    grounds: [Option<Value>; 2],
) -> Option<Value> {
    let (la, ra) = match def.needs {
        Needs::Left => (l?, r.unwrap_or(l?)),
        Needs::Right => (l.unwrap_or(r?), r?),
        Needs::Both => (l?, r?),
    };
    let slope_series = def.name.starts_with("pitch_slope");
    let g = grounds.map(|g| g.map_or(f64::NAN, |g| g.value));
    let f = |a: &[f64; 3], b: &[f64; 3]| (def.f)(a, b, g);
    let value = f(&la.angles, &ra.angles);
    if !value.is_finite() {
        return None;
    }
    let part = |ski: usize| -> f64 {
        let at = if ski == 0 { &la } else { &ra };
        let used = match def.needs {
            Needs::Left => ski == 0,
            Needs::Right => ski == 1,
            Needs::Both => true,
        };
        if !used {
            return 0.0;
        }
        let mut s = 0.0;
        for j in 0..3 {
            let slope = steeper_slope(
                |x| {
                    let mut a = at.angles;
                    a[j] = x;
                    if ski == 0 {
                        f(&a, &ra.angles)
                    } else {
                        f(&la.angles, &a)
                    }
                },
                at.angles[j],
            );
            s += slope * at.std[j];
        }
        if slope_series {
            s += grounds[ski].map_or(0.0, |g| g.std_left);
        }
        s
    };
    Some(Value {
        value,
        std_left: part(0),
        std_right: part(1),
    })
}

/// `max(|f(x+h) − f(x)|, |f(x−h) − f(x)|) / h`: the derivative's magnitude where `f` is
/// smooth, the steeper side at a kink.
fn steeper_slope(f: impl Fn(f64) -> f64, x: f64) -> f64 {
    const H: f64 = 1e-5;
    let f0 = f(x);
    ((f(x + H) - f0).abs()).max((f(x - H) - f0).abs()) / H
}

/// The V-angle a "stable V" reaches: this share of its mid-flight median.
pub const STABLE_SHARE: f64 = 0.9;
/// Below this mid-flight median V-angle, degrees, the skis have not opened into a V.
pub const MIN_V_DEG: f64 = 5.0;

/// The summary names and units, in order (the columns of `jumps.csv`).
pub const SUMMARY: [(&str, &str); 18] = [
    ("takeoff_to_stable_v", "s"),
    ("stable_v_duration", "s"),
    ("v_angle_stable_mean", "deg"),
    ("v_angle_stable_spread", "deg"),
    ("v_angle_horizontal_stable_mean", "deg"),
    ("roll_left_stable_mean", "deg"),
    ("roll_right_stable_mean", "deg"),
    ("pitch_left_stable_mean", "deg"),
    ("pitch_right_stable_mean", "deg"),
    ("opening_asymmetry_max", "deg"),
    ("roll_asymmetry_max", "deg"),
    ("pitch_asymmetry_max", "deg"),
    ("v_angle_landing", "deg"),
    ("pitch_slope_left_landing", "deg"),
    ("pitch_slope_right_landing", "deg"),
    ("roll_left_landing", "deg"),
    ("roll_right_landing", "deg"),
    ("landing_slope", "deg"),
];

fn column<'a>(m: &'a JumpMetrics, name: &str) -> &'a [Option<Value>] {
    let i = SERIES
        .iter()
        .position(|s| s.name == name)
        .expect("a series");
    &m.series[i]
}

/// The samples of a series within `[a, b]` s after the take-off.
fn within<'a>(m: &'a JumpMetrics, name: &str, a: f64, b: f64) -> Vec<(f64, &'a Value)> {
    m.time
        .iter()
        .zip(column(m, name))
        .filter(|(t, _)| (a..=b).contains(*t))
        .filter_map(|(&t, v)| v.as_ref().map(|v| (t, v)))
        .collect()
}

/// The time average over samples, σ parts averaged (see the module docs).
fn mean(samples: &[(f64, &Value)]) -> Option<Value> {
    let n = samples.len() as f64;
    (n > 0.0).then(|| Value {
        value: samples.iter().map(|(_, v)| v.value).sum::<f64>() / n,
        std_left: samples.iter().map(|(_, v)| v.std_left).sum::<f64>() / n,
        std_right: samples.iter().map(|(_, v)| v.std_right).sum::<f64>() / n,
    })
}

/// The standard deviation over time, with `Σ |∂s/∂v_k| σ_k` per ski.
fn spread(samples: &[(f64, &Value)]) -> Option<Value> {
    let m = mean(samples)?;
    let n = samples.len() as f64;
    let s = (samples
        .iter()
        .map(|(_, v)| (v.value - m.value).powi(2))
        .sum::<f64>()
        / n)
        .sqrt();
    if s == 0.0 {
        return Some(Value { value: 0.0, ..m });
    }
    let part = |sigma: fn(&Value) -> f64| {
        samples
            .iter()
            .map(|(_, v)| (v.value - m.value).abs() * sigma(v))
            .sum::<f64>()
            / (n * s)
    };
    Some(Value {
        value: s,
        std_left: part(|v| v.std_left),
        std_right: part(|v| v.std_right),
    })
}

/// The signed value of largest magnitude. Its σ is not that of the sample it falls on: the
/// maximum over `n` samples moves by up to the largest of their errors, so each ski's part is
/// its largest σ over the samples times `√(2 ln n)`, the expected maximum of `n` independent
/// unit errors (which bounds that of correlated ones).
fn extreme(samples: &[(f64, &Value)]) -> Option<Value> {
    let (_, top) = samples
        .iter()
        .max_by(|a, b| a.1.value.abs().total_cmp(&b.1.value.abs()))?;
    let factor = (2.0 * (samples.len().max(2) as f64).ln()).sqrt();
    let largest =
        |sigma: fn(&Value) -> f64| samples.iter().map(|(_, v)| sigma(v)).fold(0.0, f64::max);
    Some(Value {
        value: top.value,
        std_left: factor * largest(|v| v.std_left),
        std_right: factor * largest(|v| v.std_right),
    })
}

/// The value at time `t` after the take-off, linearly interpolated.
fn at_time(m: &JumpMetrics, name: &str, t: f64) -> Option<Value> {
    let i = m.time.partition_point(|&x| x <= t);
    let (i0, i1) = (i.checked_sub(1)?, i.min(m.time.len() - 1));
    let col = column(m, name);
    let (a, b) = (col[i0]?, col[i1]?);
    let (t0, t1) = (m.time[i0], m.time[i1]);
    let s = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
    let lerp = |x: f64, y: f64| x + s * (y - x);
    Some(Value {
        value: lerp(a.value, b.value),
        std_left: lerp(a.std_left, b.std_left),
        std_right: lerp(a.std_right, b.std_right),
    })
}

/// σ of a take-off or landing time, s (the detector's, see `pairing::TAKEOFF_STD_S`).
pub const TIME_STD_S: f64 = super::pairing::TAKEOFF_STD_S;

/// The time average over `[a, b]`, with the effect of the window's ends: a stable V's start and
/// end move the mean by `σ_end |v(end) − mean| / (b − a)` each (per ski, added as bounds).
fn window_mean(
    m: &JumpMetrics,
    name: &str,
    stable: Option<&StableV>,
    a: f64,
    b: f64,
) -> Option<Value> {
    let mut v = mean(&within(m, name, a, b))?;
    let Some(s) = stable else {
        return Some(v);
    };
    for (end, t) in [(s.start, a), (s.end, b)] {
        let Some(at) = at_time(m, name, t) else {
            continue;
        };
        let lever = (at.value - v.value).abs() / (b - a);
        v.std_left += lever * end.std_left;
        v.std_right += lever * end.std_right;
    }
    Some(v)
}

/// The value at the landing, `f` after the take-off, with the landing time's σ carried by the
/// series' steeper slope over one sample on either side (the reference ski's part).
fn at_landing(m: &JumpMetrics, name: &str, f: f64) -> Option<Value> {
    let mut v = at_time(m, name, f)?;
    let dt = m
        .time
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(f64::INFINITY, f64::min);
    let slope = [f - dt, f + dt]
        .iter()
        .filter_map(|&t| at_time(m, name, t))
        .map(|x| (x.value - v.value).abs() / dt)
        .fold(0.0, f64::max);
    v.std_left += slope * TIME_STD_S;
    Some(v)
}

/// The stable V: the part of the flight from the V-angle's first reaching
/// [`STABLE_SHARE`] of its mid-flight median to its last, with the crossing time's σ.
struct StableV {
    start: Value,
    end: Value,
}

fn stable_v(m: &JumpMetrics, flight: Flight, notes: &mut Vec<String>) -> Option<StableV> {
    let f = flight.duration();
    let middle = within(m, "v_angle", 0.25 * f, 0.75 * f);
    if middle.is_empty() {
        return None;
    }
    let mut values: Vec<f64> = middle.iter().map(|(_, v)| v.value).collect();
    let mid = values.len() / 2;
    let median = *values.select_nth_unstable_by(mid, f64::total_cmp).1;
    if median < MIN_V_DEG {
        notes.push(format!(
            "the skis do not open into a V (median V-angle {median:.1}° in mid-flight): no stable V"
        ));
        return None;
    }
    // The median's error is bounded by the largest error of the window.
    let reference_std =
        |sigma: fn(&Value) -> f64| middle.iter().map(|(_, v)| sigma(v)).fold(0.0, f64::max);
    let level = STABLE_SHARE * median;
    let flight_samples = within(m, "v_angle", 0.0, f);
    let k = flight_samples.iter().position(|(_, v)| v.value >= level)?;
    let last = flight_samples.iter().rposition(|(_, v)| v.value >= level)?;
    let crossing = |i: usize, j: usize| {
        let ((t0, a), (t1, b)) = (flight_samples[i], flight_samples[j]);
        let slope = (b.value - a.value) / (t1 - t0);
        let v = if a.value >= level { a } else { b };
        Value {
            value: t0 + (level - a.value) / slope,
            std_left: (v.std_left + STABLE_SHARE * reference_std(|v| v.std_left)) / slope.abs(),
            std_right: (v.std_right + STABLE_SHARE * reference_std(|v| v.std_right)) / slope.abs(),
        }
    };
    // A V already open at the take-off, or still open at the landing, starts or ends there.
    let at = |i: usize| Value {
        value: flight_samples[i].0,
        std_left: 0.0,
        std_right: 0.0,
    };
    let start = if k == 0 { at(0) } else { crossing(k - 1, k) };
    let end = if last + 1 < flight_samples.len() {
        crossing(last, last + 1)
    } else {
        at(last)
    };
    Some(StableV { start, end })
}

fn summarise(
    m: &JumpMetrics,
    flight: Flight,
    grounds: [Option<Value>; 2],
    notes: &mut Vec<String>,
) -> Vec<Summary> {
    let f = flight.duration();
    let stable = stable_v(m, flight, notes);
    // Without a V (or a partner) the per-ski means are over the middle half of the flight.
    let (a, b) = stable
        .as_ref()
        .map_or((0.25 * f, 0.75 * f), |s| (s.start.value, s.end.value));
    let part_mean = |name| window_mean(m, name, stable.as_ref(), a, b);
    let stable_mean = |name| stable.as_ref().and_then(|_| part_mean(name));
    let flight_extreme = |name| extreme(&within(m, name, 0.0, f));
    let landing_slope = match grounds {
        [Some(l), Some(r)] => Some(Value {
            value: -(l.value + r.value) / 2.0,
            std_left: l.std_left / 2.0,
            std_right: r.std_left / 2.0,
        }),
        [Some(g), None] => Some(Value {
            value: -g.value,
            ..g
        }),
        [None, Some(g)] => Some(Value {
            value: -g.value,
            std_left: 0.0,
            std_right: g.std_left,
        }),
        [None, None] => None,
    };
    let values: [Option<Value>; 18] = [
        // Timed from the detected take-off, whose own error adds to the reference ski's part.
        stable.as_ref().map(|s| Value {
            std_left: s.start.std_left + TIME_STD_S,
            ..s.start
        }),
        stable.as_ref().map(|s| Value {
            value: s.end.value - s.start.value,
            std_left: s.end.std_left + s.start.std_left,
            std_right: s.end.std_right + s.start.std_right,
        }),
        stable_mean("v_angle"),
        stable
            .as_ref()
            .and_then(|_| spread(&within(m, "v_angle", a, b))),
        stable_mean("v_angle_horizontal"),
        part_mean("roll_left"),
        part_mean("roll_right"),
        part_mean("pitch_left"),
        part_mean("pitch_right"),
        flight_extreme("opening_asymmetry"),
        flight_extreme("roll_asymmetry"),
        flight_extreme("pitch_asymmetry"),
        at_landing(m, "v_angle", f),
        at_landing(m, "pitch_slope_left", f),
        at_landing(m, "pitch_slope_right", f),
        at_landing(m, "roll_left", f),
        at_landing(m, "roll_right", f),
        landing_slope,
    ];
    SUMMARY
        .iter()
        .zip(values)
        .map(|(&(name, unit), value)| Summary { name, unit, value })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};
    use rand_distr::StandardNormal;

    #[test]
    fn v_angle_matches_the_closed_form_of_a_symmetric_v() {
        // Long axes (cos θ cos ψ, ±cos θ sin ψ, −sin θ): cos V = cos²θ cos 2ψ + sin²θ.
        for (pitch, half) in [(0.0, 12.0), (-20.0, 15.0), (10.0, 0.5), (-35.0, 30.0)] {
            let l = [3.0, pitch, -half];
            let r = [-7.0, pitch, half];
            let (p, y) = (f64::to_radians(pitch), f64::to_radians(half));
            let expected = (p.cos().powi(2) * (2.0 * y).cos() + p.sin().powi(2))
                .acos()
                .to_degrees();
            assert!((v_angle(&l, &r) - expected).abs() < 1e-9, "{pitch} {half}");
        }
        // Parallel in yaw, different pitch: the pitch difference; and 0 for equal skis.
        assert!((v_angle(&[0.0, -5.0, 2.0], &[0.0, 3.0, 2.0]) - 8.0).abs() < 1e-9);
        assert_eq!(v_angle(&[1.0, -5.0, 2.0], &[4.0, -5.0, 2.0]), 0.0);
    }

    /// The σ of one series at one instant from one angle's error alone equals the Monte Carlo
    /// spread of the series under that error (the first-order σ is exact for small errors).
    #[test]
    fn each_angle_sigma_matches_a_monte_carlo_spread() {
        let mut rng = StdRng::seed_from_u64(13);
        let base = (
            AttitudeAt {
                angles: [-6.0, -12.0, -14.0],
                std: [0.0; 3],
            },
            AttitudeAt {
                angles: [9.0, -8.0, 11.0],
                std: [0.0; 3],
            },
        );
        let grounds = [
            Some(Value {
                value: -34.0,
                std_left: 0.0,
                std_right: 0.0,
            }),
            Some(Value {
                value: -35.0,
                std_left: 0.0,
                std_right: 0.0,
            }),
        ];
        for def in &SERIES {
            for ski in 0..2 {
                for j in 0..3 {
                    let sigma = 0.05;
                    let (mut l, mut r) = base;
                    let at = if ski == 0 { &mut l } else { &mut r };
                    at.std[j] = sigma;
                    let Some(v) = evaluate(def, Some(l), Some(r), grounds) else {
                        continue;
                    };
                    let predicted = if ski == 0 { v.std_left } else { v.std_right };
                    let n = 20_000;
                    let mut sum2 = 0.0;
                    for _ in 0..n {
                        let (mut pl, mut pr) = base;
                        let z: f64 = rng.sample(StandardNormal);
                        if ski == 0 {
                            pl.angles[j] += sigma * z;
                        } else {
                            pr.angles[j] += sigma * z;
                        }
                        let w = evaluate(def, Some(pl), Some(pr), grounds).unwrap();
                        sum2 += (w.value - v.value).powi(2);
                    }
                    let spread = (sum2 / n as f64).sqrt();
                    assert!(
                        (spread - predicted).abs() <= 0.03 * predicted + 1e-9,
                        "{} ski {ski} angle {j}: predicted {predicted}, Monte Carlo {spread}",
                        def.name
                    );
                }
            }
        }
    }

    /// A ski pair opening linearly into a 30° V over 0.6 s, holding it and closing in the last
    /// 0.6 s of a 3 s flight, pitch 0: every summary number has a closed form.
    #[test]
    fn summary_of_a_known_v() {
        let v = |t: f64| {
            if !(0.0..=3.0).contains(&t) {
                0.0
            } else {
                30.0 * (t / 0.6).min(1.0).min((3.0 - t) / 0.6)
            }
        };
        let ski = |sign: f64| {
            let time: Vec<f64> = (0..600).map(|k| -1.0 + k as f64 * 0.01).collect();
            Attitude {
                angles: time
                    .iter()
                    .map(|&t| {
                        let on_snow = t > 3.05;
                        [
                            if on_snow { 0.0 } else { sign * 4.0 },
                            if on_snow { -30.0 } else { -5.0 },
                            sign * v(t) / 2.0,
                        ]
                    })
                    .collect(),
                std: vec![[0.5; 3]; time.len()],
                time,
            }
        };
        let (left, right) = (ski(-1.0), ski(1.0));
        let m = compute(
            Some(OnClock {
                attitude: &left,
                offset: 0.0,
            }),
            Some(OnClock {
                attitude: &right,
                offset: 0.0,
            }),
            Flight {
                takeoff: 0.0,
                landing: 3.0,
            },
        );
        let get = |name: &str| {
            m.summary
                .iter()
                .find(|s| s.name == name)
                .and_then(|s| s.value)
                .unwrap_or_else(|| panic!("{name}"))
        };
        let start = get("takeoff_to_stable_v");
        // 0.54 s if the V-angle were exactly twice the yaw; at pitch −5° it is slightly less,
        // and not in proportion, which moves the crossing by 10 µs.
        assert!((start.value - 0.54).abs() < 2e-5, "{}", start.value);
        // (σ of V + 0.9 σ of the reference) / 50°/s per ski, ∂V/∂yaw = 1 at pitch −5°
        // within 0.4 % and ∂V/∂pitch = ψ sin 5° ≈ 0.02 adding 2 % more; the take-off time's
        // σ on the left (reference) ski.
        let per_ski = (0.5 + 0.9 * 0.5) / 50.0;
        let expected = (per_ski + TIME_STD_S).hypot(per_ski);
        assert!(
            (start.std() - expected).abs() < 0.03 * expected,
            "{}",
            start.std()
        );
        assert!((get("stable_v_duration").value - 1.92).abs() < 4e-5);
        let expected_mean = (0.12 * 28.5 + 1.8 * 30.0) / 1.92;
        // The 3-D V-angle of a 30° horizontal V at pitch −5° is smaller by this factor.
        let scale = v_angle(&[0.0, -5.0, -15.0], &[0.0, -5.0, 15.0]) / 30.0;
        let mean = get("v_angle_stable_mean");
        assert!(
            (mean.value - scale * expected_mean).abs() < 0.02,
            "{}",
            mean.value
        );
        assert!((get("v_angle_horizontal_stable_mean").value - expected_mean).abs() < 0.05);
        assert!((get("roll_left_stable_mean").value - 4.0).abs() < 1e-9);
        assert!((get("pitch_right_stable_mean").value + 5.0).abs() < 1e-9);
        assert!(get("opening_asymmetry_max").value.abs() < 1e-9);
        assert!((get("landing_slope").value - 30.0).abs() < 1e-9);
        // At the landing the pitch jumps to the slope's: relative to it, +25° just before.
        assert!((get("pitch_slope_left_landing").value - 25.0).abs() < 1e-6);
        assert!(get("v_angle_landing").value.abs() < 1e-6);
    }
}
