//! Measurements, θ layout, bounds and the initial guess.

use telemark_models::{Model, Observed, Point};

use super::bridge::{BridgedRun, UnknownKind, bridge};
use super::calibration::{dead_reckoned_start, ellipsoid_guess, find_vector_sensor};
use super::initial_states::{carried_back, states_at_rest, states_with_outputs};
use super::noise::{self, NoiseData, NoiseMode, PSEUDO, classify};
use super::{
    CostMode, EstimateError, HillGeometry, Phases, Recording, Settings, Setup, state_bounds,
};
use crate::lm::Bounds;
use crate::smoother::{MAX_OUTPUTS, Measurements};

/// The pseudo attitude `[roll, pitch, yaw]` at time `t` (`None` = not measured), §3.2.
fn pseudo_at(t: f64, phases: &Phases, hill: &HillGeometry) -> [Option<f64>; 3] {
    if t >= phases.inrun_start && t < phases.transition_start {
        [Some(0.0), Some(-hill.gamma), Some(0.0)]
    } else if t >= phases.transition_start && t < phases.table_start {
        [Some(0.0), None, Some(0.0)]
    } else if t >= phases.table_start && t < phases.takeoff {
        [Some(0.0), Some(-hill.alpha), Some(0.0)]
    } else {
        [None, None, None]
    }
}

/// Per-sample measurements of `model` from `recording`: every channel named like an output is a
/// measurement of it (finite values that are not held repeats only; an output declared
/// `#[observed(at_rest)]` only in the static windows), an output declared
/// `#[observed(pseudo(...))]` is read at the first sample of every period from the recording's
/// start, and the pseudo attitude of §3.2 is set on the outputs named `roll`, `pitch`, `yaw`
/// where they are not measured:
///
/// | phase | interval | pseudo measurements |
/// |---|---|---|
/// | straight ramp | `[inrun_start, transition_start)` | roll 0, pitch −γ, yaw 0 |
/// | transition curve | `[transition_start, table_start)` | roll 0, yaw 0 |
/// | take-off table | `[table_start, takeoff)` | roll 0, pitch −α, yaw 0 |
/// | elsewhere | | none |
pub fn build_measurements<M: Model + ?Sized>(
    model: &M,
    recording: &Recording,
    phases: &Phases,
    hill: &HillGeometry,
) -> Result<Measurements, EstimateError> {
    let n = recording.len();
    let outputs = model.outputs();
    if outputs.len() > MAX_OUTPUTS {
        return Err(EstimateError::Invalid {
            what: "model",
            why: format!("{} outputs, at most {MAX_OUTPUTS}", outputs.len()),
        });
    }
    let mut z = Measurements::new(n, outputs.len());
    let at_rest = |t: f64| phases.static_windows.iter().any(|&(a, b)| t >= a && t <= b);
    for (i, out) in outputs.iter().enumerate() {
        if let Observed::Pseudo { value, every, .. } = out.observed {
            for k in period_starts(&recording.time, every) {
                z.set(k, i, value);
            }
            continue;
        }
        if let Some(c) = recording.channels.iter().find(|c| c.name == out.name) {
            check_length(out.name, n, c.values.len())?;
            for (k, v) in c.values.iter().enumerate() {
                let observed = out.observed != Observed::AtRest || at_rest(recording.time[k]);
                if v.is_finite() && observed && !c.held.get(k).copied().unwrap_or(false) {
                    z.set(k, i, *v);
                }
            }
        }
    }
    let pseudo_index = PSEUDO.map(|name| outputs.iter().position(|o| o.name == name));
    for (k, &t) in recording.time.iter().enumerate() {
        for (value, index) in pseudo_at(t, phases, hill).iter().zip(pseudo_index) {
            if let (Some(v), Some(i)) = (value, index)
                && z.get(k, i).is_none()
            {
                z.set(k, i, *v);
            }
        }
    }
    Ok(z)
}

/// The first sample of every period of `every` seconds from the first sample's time.
fn period_starts(time: &[f64], every: f64) -> impl Iterator<Item = usize> + '_ {
    let start = time.first().copied().unwrap_or(0.0);
    let period = move |k: usize| ((time[k] - start) / every).floor();
    (0..time.len()).filter(move |&k| k == 0 || period(k) > period(k - 1))
}

fn check_length(name: &str, expected: usize, found: usize) -> Result<(), EstimateError> {
    if expected == found {
        Ok(())
    } else {
        Err(EstimateError::ChannelLength {
            name: name.to_owned(),
            expected,
            found,
        })
    }
}

/// For every input, the parameter that is its bias (`∂f/∂b = −∂f/∂u` at two generic points).
fn input_biases<M: Model + ?Sized>(
    model: &M,
    x0: &[f64],
    u: &[f64],
    p: &[f64],
    c: &[f64],
) -> Vec<Option<usize>> {
    let (nx, nu, np) = (model.nx(), model.nu(), model.np());
    let generic: Vec<f64> = (0..nx).map(|i| 0.3 - 0.17 * i as f64).collect();
    let mut dfdu = vec![0.0; nx * nu];
    let mut dfdp = vec![0.0; nx * np];
    let mut candidate: Vec<Vec<bool>> = vec![vec![true; np]; nu];
    let mut nonzero = vec![false; nu];
    for x in [x0, generic.as_slice()] {
        let at = Point { x, u, p, c };
        model.dfdu(&at, &mut dfdu);
        model.dfdp(&at, &mut dfdp);
        for i in 0..nu {
            let col_u: Vec<f64> = (0..nx).map(|r| dfdu[r * nu + i]).collect();
            let norm: f64 = col_u.iter().map(|v| v.abs()).sum();
            if !norm.is_finite() {
                candidate[i].fill(false);
                continue;
            }
            nonzero[i] |= norm > 0.0;
            for (j, cand) in candidate[i].iter_mut().enumerate() {
                let diff: f64 = (0..nx).map(|r| (dfdp[r * np + j] + col_u[r]).abs()).sum();
                if diff.is_nan() || diff > 1e-12 * norm {
                    *cand = false;
                }
            }
        }
    }
    (0..nu)
        .map(|i| {
            let found: Vec<usize> = (0..np).filter(|&j| candidate[i][j]).collect();
            (nonzero[i] && found.len() == 1).then(|| found[0])
        })
        .collect()
}

/// The inputs of `model` from `recording`'s channels by name, `N × nu`.
fn read_inputs<M: Model + ?Sized>(
    model: &M,
    recording: &Recording,
) -> Result<Vec<f64>, EstimateError> {
    let (n, nu) = (recording.len(), model.nu());
    let mut inputs = vec![0.0; n * nu];
    for (j, var) in model.inputs().iter().enumerate() {
        let values = recording
            .channel(var.name)
            .ok_or_else(|| EstimateError::MissingInput(var.name.to_owned()))?;
        check_length(var.name, n, values.len())?;
        for (k, v) in values.iter().enumerate() {
            if !v.is_finite() {
                return Err(EstimateError::NonFiniteInput {
                    name: var.name.to_owned(),
                    k,
                });
            }
            inputs[k * nu + j] = *v;
        }
    }
    Ok(inputs)
}

/// The model's constants with `overrides` by name.
fn read_constants<M: Model + ?Sized>(
    model: &M,
    overrides: &[(&str, f64)],
) -> Result<Vec<f64>, EstimateError> {
    let mut c: Vec<f64> = model.constants().iter().map(|k| k.default).collect();
    for (name, v) in overrides {
        let i = model
            .constants()
            .iter()
            .position(|k| k.name == *name)
            .ok_or_else(|| EstimateError::UnknownName {
                what: "constant",
                name: (*name).to_owned(),
            })?;
        c[i] = *v;
    }
    Ok(c)
}

fn check_phases(phases: &Phases) -> Result<(), EstimateError> {
    let ordered = [
        phases.inrun_start,
        phases.transition_start,
        phases.table_start,
        phases.takeoff,
    ];
    if ordered.iter().any(|t| t.is_nan()) || ordered.windows(2).any(|w| w[0] > w[1]) {
        return Err(EstimateError::Invalid {
            what: "phases",
            why: format!(
                "inrun_start ≤ transition_start ≤ table_start ≤ takeoff required, got {ordered:?}"
            ),
        });
    }
    if let Some(l) = phases.landing
        && (l.is_nan() || l < phases.takeoff)
    {
        return Err(EstimateError::Invalid {
            what: "phases",
            why: format!(
                "landing ({l}) must not be before take-off ({})",
                phases.takeoff
            ),
        });
    }
    if let Some(w) = phases
        .static_windows
        .iter()
        .find(|w| w.0.is_nan() || w.1.is_nan() || w.0 > w.1)
    {
        return Err(EstimateError::Invalid {
            what: "phases",
            why: format!("static window {w:?} ends before it starts"),
        });
    }
    Ok(())
}

/// Seconds of readings that stand in for a rest when a recording has none.
const FIRST_READINGS_S: f64 = 0.5;

/// Without a pseudo attitude at the first sample, the initial states from the measured outputs'
/// means over a rest window (each residual in units of its spread there): the one the recording
/// starts in, or else the first, whose attitude the model's kinematics carry back to the first
/// sample, or else, in a recording without a rest, the first [`FIRST_READINGS_S`] of readings as
/// if the sensor were still. A warning if the states could not be found or are only that
/// approximate.
fn initial_states_at_rest<M: Model + ?Sized>(
    model: &M,
    (recording, inputs, measurements): (&Recording, &[f64], &Measurements),
    phases: &Phases,
    (constants, biases): (&[f64], &[Option<usize>]),
    theta: &mut Theta,
) -> Option<String> {
    let nx = model.nx();
    let t0 = recording.time[0];
    let starting = phases
        .static_windows
        .iter()
        .find(|&&(a, b)| a <= t0 + 1e-9 && b > t0);
    let (window, note) = match (starting, phases.static_windows.first()) {
        (Some(&w), _) | (None, Some(&w)) => (w, None),
        (None, None) => (
            (t0, t0 + FIRST_READINGS_S),
            Some(format!(
                "the recording has no rest: the initial attitude is the one its first \
                 {FIRST_READINGS_S} s of readings give as if the sensor were still"
            )),
        ),
    };
    let (mean, scale) = means_and_spreads(recording, measurements, window, model.ny());
    let (x0, p) = theta.guess.split_at_mut(nx);
    let Some(mut x) = states_at_rest(model, &mean, &scale, p, constants) else {
        return Some(
            "no state matches the readings at rest: the initial states start at the \
             definition's values"
                .into(),
        );
    };
    if window.0 > t0 + 1e-9 {
        let samples = recording.time.partition_point(|&t| t < window.0) + 1;
        let mut p_turn = p.to_vec();
        for &j in biases.iter().flatten() {
            p_turn[j] = 0.0;
        }
        let nu = model.nu();
        let span = (&recording.time[..samples], &inputs[..samples * nu]);
        match carried_back(model, &x, span, (p, &p_turn), constants) {
            Some(back) => x = back,
            None => {
                return Some(format!(
                    "the attitude at the first rest ({:.1} s) could not be carried back to the \
                     recording's start: the initial states start at the definition's values",
                    window.0
                ));
            }
        }
    }
    x0.copy_from_slice(&x);
    note
}

/// Per output, the mean and spread (at least 1e-6 of the mean) of its readings in `window`,
/// the mean `None` with fewer than two readings.
fn means_and_spreads(
    recording: &Recording,
    measurements: &Measurements,
    (a, b): (f64, f64),
    ny: usize,
) -> (Vec<Option<f64>>, Vec<f64>) {
    let (mut sum, mut sum2, mut count) = (vec![0.0; ny], vec![0.0; ny], vec![0usize; ny]);
    for (k, &t) in recording.time.iter().enumerate() {
        if t < a || t > b {
            continue;
        }
        for i in 0..ny {
            if let Some(v) = measurements.get(k, i) {
                sum[i] += v;
                sum2[i] += v * v;
                count[i] += 1;
            }
        }
    }
    let mean: Vec<Option<f64>> = (0..ny)
        .map(|i| (count[i] >= 2).then(|| sum[i] / count[i] as f64))
        .collect();
    let scale = (0..ny)
        .map(|i| {
            let m = mean[i].unwrap_or(0.0);
            let var = (sum2[i] / count[i].max(1) as f64 - m * m).max(0.0);
            var.sqrt().max(1e-6 * m.abs()).max(1e-12)
        })
        .collect();
    (mean, scale)
}

/// θ's names, units, bounds and initial guess, in the making.
struct Theta {
    names: Vec<String>,
    units: Vec<&'static str>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    guess: Vec<f64>,
    /// Why the ellipsoid fit gave no calibration guess, if it gave none.
    calibration_refused: Option<String>,
}

impl Theta {
    fn push(&mut self, name: String, unit: &'static str, bounds: (f64, f64), guess: f64) {
        self.names.push(name);
        self.units.push(unit);
        self.lower.push(bounds.0);
        self.upper.push(bounds.1);
        self.guess.push(guess);
    }
}

/// Initial states and model parameters with their bounds and the initial guess: the pseudo
/// attitude, the input biases from the static windows (§3.4) and the magnetometer calibration
/// from an ellipsoid fit.
fn states_and_parameters<M: Model + ?Sized>(
    model: &M,
    recording: &Recording,
    phases: &Phases,
    hill: &HillGeometry,
    (inputs, constants, measurements): (&[f64], &[f64], &Measurements),
    known: &[bool],
    warnings: &mut Vec<String>,
) -> Theta {
    let (nx, nu) = (model.nx(), model.nu());
    let mut theta = Theta {
        names: Vec::new(),
        units: Vec::new(),
        lower: Vec::new(),
        upper: Vec::new(),
        guess: Vec::new(),
        calibration_refused: None,
    };
    let t0 = recording.time[0];
    let starts_on_ramp = t0 >= phases.inrun_start && t0 < phases.transition_start;
    for s in model.states() {
        let guess = match s.name {
            "pitch" if starts_on_ramp => -hill.gamma,
            _ => 0.0,
        };
        theta.push(
            format!("initial_{}", s.name),
            s.unit,
            state_bounds(s.unit),
            guess,
        );
    }
    for p in model.parameters() {
        theta.push(p.name.to_owned(), p.unit, (p.lower, p.upper), p.initial);
    }
    // States that are not the Euler angles themselves (a quaternion) start where the model's
    // angle outputs give the pseudo attitude.
    let euler_states = model.states().iter().all(|s| PSEUDO.contains(&s.name));
    let targets: Vec<(usize, f64)> = model
        .outputs()
        .iter()
        .enumerate()
        .filter_map(|(i, o)| match o.name {
            "roll" | "yaw" => Some((i, 0.0)),
            "pitch" => Some((i, -hill.gamma)),
            _ => None,
        })
        .collect();
    if starts_on_ramp && !euler_states && !targets.is_empty() {
        let (x0, p) = theta.guess.split_at_mut(nx);
        match states_with_outputs(model, &targets, p, constants) {
            Some(x) => x0.copy_from_slice(&x),
            None => warnings.push(
                "no initial state gives the pseudo attitude: the initial states start at 0".into(),
            ),
        }
    }
    // Gyro bias from the static windows (§3.4).
    let mut sum = vec![0.0; nu];
    let mut count = 0usize;
    for (k, &t) in recording.time.iter().enumerate() {
        if known[k] && phases.static_windows.iter().any(|&(a, b)| t >= a && t <= b) {
            for (s, v) in sum.iter_mut().zip(&inputs[k * nu..(k + 1) * nu]) {
                *s += v;
            }
            count += 1;
        }
    }
    let guess = &mut theta.guess;
    let biases = input_biases(model, &guess[..nx], &inputs[..nu], &guess[nx..], constants);
    if count == 0 {
        warnings.push(
            "no sample in a static window: input biases start at the definition's initial values"
                .into(),
        );
    } else {
        for (i, b) in biases.iter().enumerate() {
            if let Some(j) = b {
                guess[nx + j] = sum[i] / count as f64;
            }
        }
    }
    // Magnetometer biases and scale factors from an ellipsoid fit of its readings.
    if let Some(sensor) = find_vector_sensor(model, &inputs[..nu], &guess[nx..], constants) {
        let (lower, upper) = (&theta.lower, &theta.upper);
        let within = |j: usize, v: f64| v >= lower[nx + j] && v <= upper[nx + j];
        match ellipsoid_guess(&sensor, measurements, within) {
            Ok((bias, scale)) => {
                for a in 0..3 {
                    guess[nx + sensor.bias[a]] = bias[a];
                    guess[nx + sensor.scale[a]] = scale[a];
                }
            }
            Err(why) => {
                let names = sensor.outputs.map(|i| model.outputs()[i].name);
                theta.calibration_refused = Some(format!(
                    "no calibration guess from the readings of {} ({why})",
                    names.join(", ")
                ));
            }
        }
    }
    // Without a jump, from the readings at rest (with the calibration guesses).
    if !phases.has_jump() {
        let read = (recording, inputs, measurements);
        if let Some(why) =
            initial_states_at_rest(model, read, phases, (constants, &biases), &mut theta)
        {
            warnings.push(why);
        }
    }
    theta
}

/// Applies the settings' bound and initial-guess overrides by name (noise parameters as σ, not
/// `ln σ`) and moves the guess into the bounds.
fn apply_overrides(
    theta: &mut Theta,
    noise_first: usize,
    settings: &Settings,
    warnings: &mut Vec<String>,
) -> Result<(), EstimateError> {
    let index = |name: &str| {
        theta
            .names
            .iter()
            .position(|n| n == name)
            .ok_or_else(|| EstimateError::UnknownName {
                what: "parameter",
                name: name.to_owned(),
            })
    };
    // Noise parameters are `ln σ` in θ and given as σ.
    let to_theta = |i: usize, v: f64, what: &'static str| {
        if i < noise_first {
            Ok(v)
        } else if v > 0.0 {
            Ok(v.ln())
        } else {
            Err(EstimateError::Invalid {
                what,
                why: format!("{}: a noise σ must be positive, got {v}", theta.names[i]),
            })
        }
    };
    for (name, lo, hi) in &settings.bounds {
        let i = index(name)?;
        if lo.is_nan() || hi.is_nan() || lo > hi {
            return Err(EstimateError::Invalid {
                what: "bounds",
                why: format!("{name}: [{lo}, {hi}]"),
            });
        }
        let (lo, hi) = (to_theta(i, *lo, "bounds")?, to_theta(i, *hi, "bounds")?);
        theta.lower[i] = lo;
        theta.upper[i] = hi;
    }
    for (name, v) in &settings.initial {
        let i = index(name)?;
        theta.guess[i] = to_theta(i, *v, "initial guess")?;
    }
    for i in 0..theta.guess.len() {
        let clamped = theta.guess[i].clamp(theta.lower[i], theta.upper[i]);
        if clamped != theta.guess[i] {
            warnings.push(format!(
                "initial guess of {} ({}) moved into its bounds ({clamped})",
                theta.names[i], theta.guess[i]
            ));
            theta.guess[i] = clamped;
        }
    }
    Ok(())
}

/// One sentence on what was bridged, if anything: the gaps, and per input its saturated samples.
fn bridged_note<M: Model + ?Sized>(model: &M, runs: &[BridgedRun]) -> Option<String> {
    if runs.is_empty() {
        return None;
    }
    let mut parts = Vec::new();
    // A gap is one run per input: count it once, by its first input.
    let gaps: Vec<&BridgedRun> = runs
        .iter()
        .filter(|r| r.kind == UnknownKind::Gap && r.input == 0)
        .collect();
    if let Some(longest) = gaps
        .iter()
        .max_by(|a, b| (a.end - a.start).total_cmp(&(b.end - b.start)))
    {
        parts.push(format!(
            "{} gap{} (the longest {:.2} s, from {:.2} s)",
            gaps.len(),
            if gaps.len() == 1 { "" } else { "s" },
            longest.end - longest.start,
            longest.start
        ));
    }
    for (j, input) in model.inputs().iter().enumerate() {
        let saturated: Vec<&BridgedRun> = runs
            .iter()
            .filter(|r| r.kind == UnknownKind::Saturated && r.input == j)
            .collect();
        if !saturated.is_empty() {
            let samples: usize = saturated.iter().map(|r| r.unknown()).sum();
            parts.push(format!(
                "{samples} saturated samples of {} in {} run{}",
                input.name,
                saturated.len(),
                if saturated.len() == 1 { "" } else { "s" }
            ));
        }
    }
    Some(format!(
        "bridged {}: the inputs there are predicted and the attitude σ is inflated for what \
         they do not tell",
        parts.join(", ")
    ))
}

/// Prepares θ, bounds, initial guess, measurements and the noise (see the module docs).
/// `constants` are overrides by name of the model's constant defaults.
pub fn prepare<M: Model + ?Sized>(
    model: &M,
    recording: &Recording,
    phases: &Phases,
    hill: &HillGeometry,
    constants: &[(&str, f64)],
    settings: &Settings,
) -> Result<Setup, EstimateError> {
    let nx = model.nx();
    if recording.len() < 2 {
        return Err(EstimateError::Invalid {
            what: "recording",
            why: "fewer than two samples".into(),
        });
    }
    check_phases(phases)?;
    let mut warnings = Vec::new();
    let bridged = bridge(model, recording, settings.max_gap)?;
    warnings.extend(bridged_note(model, &bridged.runs));
    let recording = &bridged.recording;
    let inputs = read_inputs(model, recording)?;
    let c = read_constants(model, constants)?;
    let mut measurements = build_measurements(model, recording, phases, hill)?;
    // Nothing is measured on a sample inserted into a gap, the pseudo attitude included.
    for k in (0..recording.len()).filter(|&k| !bridged.recorded[k]) {
        for i in 0..model.ny() {
            measurements.unset(k, i);
        }
    }
    if PSEUDO
        .iter()
        .all(|name| !model.outputs().iter().any(|o| o.name == *name))
    {
        warnings
            .push("the model has no output named roll, pitch or yaw: no pseudo attitude".into());
    }
    let mut theta = states_and_parameters(
        model,
        recording,
        phases,
        hill,
        (&inputs, &c, &measurements),
        &bridged.known,
        &mut warnings,
    );
    let noise_first = theta.names.len();
    let noise_settings = &settings.noise;
    if phases.has_jump() && phases.landing.is_none() && noise_settings.mode != NoiseMode::Paper {
        warnings.push(
            "no landing time: the flight and the ground after it share one noise class (ground)"
                .into(),
        );
    }
    let mut noise = noise::layout(
        model,
        NoiseData {
            time: &recording.time,
            inputs: &inputs,
            measurements: &measurements,
            class_of: classify(&recording.time, phases),
            known: &bridged.known,
        },
        noise_settings,
        noise_first,
    )?;
    noise.base.input_extra_var = bridged.extra_var;
    if settings.mode != CostMode::Pem && !noise.parameters.is_empty() {
        // The residual costs cannot identify a noise level.
        noise.freeze();
        warnings.push(format!(
            "the {} cost cannot estimate the noise: it is fixed at its initial guess",
            settings.mode.name()
        ));
    }
    warnings.extend(noise.notes.iter().cloned());
    for p in &noise.parameters {
        theta.push(
            p.name.clone(),
            p.unit,
            (p.lower.ln(), p.upper.ln()),
            p.guess.ln(),
        );
    }
    apply_overrides(&mut theta, noise_first, settings, &mut warnings)?;
    let calibration_refused = theta.calibration_refused.take();
    let mut setup = Setup {
        names: theta.names,
        units: theta.units,
        theta0: theta.guess,
        bounds: Bounds {
            lower: theta.lower,
            upper: theta.upper,
        },
        time: recording.time.clone(),
        inputs,
        measurements,
        constants: c,
        noise,
        nx,
        recorded: bridged.recorded,
        bridged: bridged.runs,
        warnings,
    };
    start_dead_reckoned(model, &mut setup, phases, settings, calibration_refused);
    Ok(setup)
}

/// Makes the magnetometer calibrated on the attitude without it the start of a jump where that
/// is nearer ([`dead_reckoned_start`]; with the pseudo attitude to hold the dead reckoning),
/// and says where the calibration starts if the ellipsoid fit was refused (`refused`: why).
fn start_dead_reckoned<M: Model + ?Sized>(
    model: &M,
    setup: &mut Setup,
    phases: &Phases,
    settings: &Settings,
    refused: Option<String>,
) {
    let user_guess = |name: &str| settings.initial.iter().any(|(n, _)| n == name);
    let start = phases
        .has_jump()
        .then(|| dead_reckoned_start(model, setup, user_guess))
        .flatten();
    let from = if start.is_some() {
        "from a calibration on the attitude without them"
    } else {
        "at the definition's initial values"
    };
    if let Some(why) = refused {
        setup.warnings.push(format!(
            "{why}: their biases and scale factors start {from}"
        ));
    }
    if let Some(start) = start {
        setup.theta0 = start;
    }
}
