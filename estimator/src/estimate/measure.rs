//! Measurements, θ layout, bounds and the initial guess.

use telemark_models::{Model, Point};

use super::calibration::{ellipsoid_guess, find_vector_sensor};
use super::{EstimateError, HillGeometry, Phases, Recording, Settings, Setup, state_bounds};
use crate::lm::Bounds;
use crate::smoother::{MAX_OUTPUTS, Measurements, Noise};

/// Names of the outputs that receive the pseudo attitude.
const PSEUDO: [&str; 3] = ["roll", "pitch", "yaw"];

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
/// measurement of it (finite values only), and the pseudo attitude of §3.2 is set on the outputs
/// named `roll`, `pitch`, `yaw` where they are not measured:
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
    for (i, out) in outputs.iter().enumerate() {
        if let Some(values) = recording.channel(out.name) {
            check_length(out.name, n, values.len())?;
            for (k, v) in values.iter().enumerate() {
                if v.is_finite() {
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

/// Prepares θ, bounds, initial guess and measurements (see the module docs). `constants` are
/// overrides by name of the model's constant defaults.
pub fn prepare<M: Model + ?Sized>(
    model: &M,
    recording: &Recording,
    phases: &Phases,
    hill: &HillGeometry,
    constants: &[(&str, f64)],
    settings: &Settings,
) -> Result<Setup, EstimateError> {
    let n = recording.len();
    let (nx, nu, np) = (model.nx(), model.nu(), model.np());
    if n < 2 {
        return Err(EstimateError::Invalid {
            what: "recording",
            why: "fewer than two samples".into(),
        });
    }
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
    let mut warnings = Vec::new();
    // Inputs by name.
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
    // Constants by name.
    let mut c: Vec<f64> = model.constants().iter().map(|k| k.default).collect();
    for (name, v) in constants {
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
    let measurements = build_measurements(model, recording, phases, hill)?;
    if PSEUDO
        .iter()
        .all(|name| !model.outputs().iter().any(|o| o.name == *name))
    {
        warnings
            .push("the model has no output named roll, pitch or yaw: no pseudo attitude".into());
    }

    // θ layout and bounds.
    let mut names = Vec::with_capacity(nx + np);
    let mut units = Vec::with_capacity(nx + np);
    let mut lower = Vec::with_capacity(nx + np);
    let mut upper = Vec::with_capacity(nx + np);
    let mut theta0 = Vec::with_capacity(nx + np);
    let t0 = recording.time[0];
    let starts_on_ramp = t0 >= phases.inrun_start && t0 < phases.transition_start;
    for s in model.states() {
        names.push(format!("initial_{}", s.name));
        units.push(s.unit);
        let (lo, hi) = state_bounds(s.unit);
        lower.push(lo);
        upper.push(hi);
        let guess = match s.name {
            "pitch" if starts_on_ramp => -hill.gamma,
            _ => 0.0,
        };
        theta0.push(guess);
    }
    for p in model.parameters() {
        names.push(p.name.to_owned());
        units.push(p.unit);
        lower.push(p.lower);
        upper.push(p.upper);
        theta0.push(p.initial);
    }
    // Gyro bias from the static windows (§3.4).
    let mut sum = vec![0.0; nu];
    let mut count = 0usize;
    for (k, &t) in recording.time.iter().enumerate() {
        if phases.static_windows.iter().any(|&(a, b)| t >= a && t <= b) {
            for (s, v) in sum.iter_mut().zip(&inputs[k * nu..(k + 1) * nu]) {
                *s += v;
            }
            count += 1;
        }
    }
    let biases = input_biases(model, &theta0[..nx], &inputs[..nu], &theta0[nx..], &c);
    if count == 0 {
        warnings.push(
            "no sample in a static window: input biases start at the definition's initial values"
                .into(),
        );
    } else {
        for (i, b) in biases.iter().enumerate() {
            if let Some(j) = b {
                theta0[nx + j] = sum[i] / count as f64;
            }
        }
    }
    // Magnetometer biases and scale factors from an ellipsoid fit of its readings.
    if let Some(sensor) = find_vector_sensor(model, &inputs[..nu], &theta0[nx..], &c) {
        let within = |j: usize, v: f64| v >= lower[nx + j] && v <= upper[nx + j];
        match ellipsoid_guess(&sensor, &measurements, within) {
            Ok((bias, scale)) => {
                for a in 0..3 {
                    theta0[nx + sensor.bias[a]] = bias[a];
                    theta0[nx + sensor.scale[a]] = scale[a];
                }
            }
            Err(why) => warnings.push(format!(
                "no calibration guess from the readings of {}, {}, {} ({why}): their biases and \
                 scale factors start at the definition's initial values",
                model.outputs()[sensor.outputs[0]].name,
                model.outputs()[sensor.outputs[1]].name,
                model.outputs()[sensor.outputs[2]].name,
            )),
        }
    }
    // Overrides.
    let index = |name: &str| {
        names
            .iter()
            .position(|n| n == name)
            .ok_or_else(|| EstimateError::UnknownName {
                what: "parameter",
                name: name.to_owned(),
            })
    };
    for (name, lo, hi) in &settings.bounds {
        let i = index(name)?;
        if lo.is_nan() || hi.is_nan() || lo > hi {
            return Err(EstimateError::Invalid {
                what: "bounds",
                why: format!("{name}: [{lo}, {hi}]"),
            });
        }
        lower[i] = *lo;
        upper[i] = *hi;
    }
    for (name, v) in &settings.initial {
        theta0[index(name)?] = *v;
    }
    for i in 0..theta0.len() {
        let clamped = theta0[i].clamp(lower[i], upper[i]);
        if clamped != theta0[i] {
            warnings.push(format!(
                "initial guess of {} ({}) moved into its bounds ({clamped})",
                names[i], theta0[i]
            ));
            theta0[i] = clamped;
        }
    }
    // Noise.
    let ns = &settings.noise;
    for (what, v) in [
        ("noise.input_std", ns.input_std),
        ("noise.output_std", ns.output_std),
        ("noise.pseudo_std", ns.pseudo_std),
        ("noise.p0", ns.p0),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(EstimateError::Invalid {
                what,
                why: format!("{v} must be positive and finite"),
            });
        }
    }
    let noise = Noise {
        p0_diag: vec![ns.p0; nx],
        input_std: vec![ns.input_std; nu],
        output_std: model
            .outputs()
            .iter()
            .map(|o| {
                if PSEUDO.contains(&o.name) {
                    ns.pseudo_std
                } else {
                    ns.output_std
                }
            })
            .collect(),
    };
    Ok(Setup {
        names,
        units,
        theta0,
        bounds: Bounds { lower, upper },
        time: recording.time.clone(),
        inputs,
        measurements,
        constants: c,
        noise,
        nx,
        warnings,
    })
}
