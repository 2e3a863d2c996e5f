//! Noise classes and the noise parameters of θ (issue #10).
//!
//! A ski vibrates on the track and after the landing and is quiet at rest and in the flight, so
//! the gyro's white noise is estimated per **noise class** of the recording:
//!
//! | class | samples |
//! |---|---|
//! | `still` | inside a static window |
//! | `track` | otherwise, from the in-run start to the take-off |
//! | `flight` | from the take-off to the landing |
//! | `ground` | everything else: landing, outrun, turn, carrying, walking |
//!
//! Without a landing time `flight` and `ground` are one class, `ground`.
//!
//! # Noise parameters
//! Each is `η = ln σ`, so that σ stays positive and the Cramér-Rao σ of `η` is the relative σ
//! of σ. They follow the model's inputs and outputs, named from them, so a new definition gets
//! them without code: inputs are grouped into sensors by their name up to the last `_` and their
//! unit (`gyro_x`, `gyro_y`, `gyro_z` are the sensor `gyro`):
//!
//! - `<sensor>_noise@<class>`: the white noise σ of the sensor's inputs in that class, one σ for
//!   all its axes (see README for why not per axis);
//! - `<output>_noise`: the measurement noise σ of each measured output (the magnetometer axes),
//!   one class for the whole recording;
//! - `pseudo_attitude_noise`: how closely the ski follows the ramp and the table, the σ of the
//!   pseudo attitude measurements (outputs named `roll`, `pitch`, `yaw`).
//!
//! A class with too few samples of its own is merged into a neighbouring class before the fit
//! (the parameter is then named after both, `gyro_noise@flight+ground`).
//!
//! # Initial guess
//! A sensor's white noise is what a smooth curve cannot follow from sample to sample: over
//! disjoint windows of 12 samples, the residual of a least-squares polynomial of degree 5 is
//! `σ² χ²₆` for white noise, while a motion that is smooth over the window (0.12 s at 100 Hz)
//! leaves almost nothing. Second differences, the obvious alternative, still see a 2° flight
//! wobble at 1.7 Hz as 2× the noise of a 0.002 rad/s gyro. Half of every window is noise
//! information (6 of 12 degrees of freedom), 2.5× as much as disjoint fourth differences. On
//! simulated jumps (gyro 0.002 and 0.12 rad/s) the fitted σ of every class agrees with the
//! simulated noise within its own statistical scatter. The guess is the robust spread
//! `median(Σ r²) / 5.348` (the median of χ²₆), so that an impact or a dropped sample does not
//! inflate it. The pseudo attitude's σ starts at its floor (see [`NoiseSettings::pseudo_std`])
//! and from the innovations of the first stage of the fit (see [`super::run`]).

use telemark_models::{Model, Observed, Variable};

use super::{EstimateError, Phases};
pub use crate::phases::NoiseClass;
use crate::phases::noise_class;
use crate::smoother::{Measurements, Noise, NoiseDirections};

mod white;
pub(crate) use white::white_noise_std;
use white::white_noise_terms;

/// Fewer samples than this make a class too short for a noise parameter of its own.
pub const MIN_CLASS_SAMPLES: usize = 50;

/// The noise class of every sample (see the module docs).
pub fn classify(time: &[f64], phases: &Phases) -> Vec<NoiseClass> {
    time.iter()
        .map(|&t| {
            noise_class(
                t,
                &phases.static_windows,
                phases.inrun_start,
                phases.takeoff,
                phases.landing,
            )
        })
        .collect()
}

/// A σ for every noise class, or one for all.
#[derive(Debug, Clone, PartialEq)]
pub struct PerClass {
    /// σ of the classes without their own value.
    pub all: f64,
    /// σ of single classes, overriding `all`.
    pub classes: Vec<(NoiseClass, f64)>,
}

impl PerClass {
    pub fn uniform(all: f64) -> Self {
        Self {
            all,
            classes: Vec::new(),
        }
    }

    pub fn of(&self, class: NoiseClass) -> f64 {
        self.classes
            .iter()
            .rev()
            .find(|(c, _)| *c == class)
            .map_or(self.all, |&(_, v)| v)
    }

    fn values(&self) -> impl Iterator<Item = f64> + '_ {
        std::iter::once(self.all).chain(self.classes.iter().map(|&(_, v)| v))
    }
}

/// Where the smoother's noise comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum NoiseMode {
    /// Estimated by maximum likelihood with the other parameters (the default; `pem` only: the
    /// residual costs `fem` and `paper` cannot identify a noise level, so they keep the initial
    /// guess fixed).
    #[default]
    Estimate,
    /// The σ of [`NoiseSettings`], per class.
    Fixed,
    /// The paper's simulation values (gyro 0.05 rad/s, magnetometer 1 µT, pseudo attitude 1°),
    /// one class for the whole recording: the estimator as it was before noise identification.
    Paper,
}

impl NoiseMode {
    pub fn name(self) -> &'static str {
        match self {
            Self::Estimate => "estimate",
            Self::Fixed => "fixed",
            Self::Paper => "paper",
        }
    }
}

/// Noise model of the smoother.
#[derive(Debug, Clone, PartialEq)]
pub struct NoiseSettings {
    pub mode: NoiseMode,
    /// [`NoiseMode::Fixed`]: white noise σ of every input (gyro), rad/s. Default 0.05 as the
    /// paper.
    pub input_std: PerClass,
    /// [`NoiseMode::Fixed`]: measurement noise σ of every measured output (magnetometer), µT.
    /// Default 1 as the paper.
    pub output_std: PerClass,
    /// σ of the pseudo attitude measurements (and of any output named `roll`, `pitch`, `yaw`),
    /// rad, with [`NoiseMode::Fixed`]. Default 1° (0.01745 rad): a ski in the in-run track
    /// follows the ramp to a fraction of a degree, so 1° is a conservative bound, while still
    /// dominating the magnetometer's attitude information (≈ 1 µT / 48 µT ≈ 1.2° per sample).
    /// With [`NoiseMode::Estimate`] it is estimated between 1° and 10° (the floor and why: see
    /// `PSEUDO_RANGE` in the source), from the innovations.
    pub pseudo_std: PerClass,
    /// Initial state covariance `P0 = p0 · I`. Default 1e-9 as the paper (the initial state is
    /// a parameter of θ).
    pub p0: f64,
}

impl Default for NoiseSettings {
    fn default() -> Self {
        Self {
            mode: NoiseMode::default(),
            input_std: PerClass::uniform(0.05),
            output_std: PerClass::uniform(1.0),
            pseudo_std: PerClass::uniform(1f64.to_radians()),
            p0: 1e-9,
        }
    }
}

impl NoiseSettings {
    /// The paper's noise (today's estimator before issue #10).
    pub fn paper() -> Self {
        Self {
            mode: NoiseMode::Paper,
            ..Self::default()
        }
    }

    fn validate(&self) -> Result<(), EstimateError> {
        let values = self
            .input_std
            .values()
            .map(|v| ("noise.input_std", v))
            .chain(self.output_std.values().map(|v| ("noise.output_std", v)))
            .chain(self.pseudo_std.values().map(|v| ("noise.pseudo_std", v)))
            .chain(std::iter::once(("noise.p0", self.p0)));
        for (what, v) in values {
            if !(v.is_finite() && v > 0.0) {
                return Err(EstimateError::Invalid {
                    what,
                    why: format!("{v} must be positive and finite"),
                });
            }
        }
        Ok(())
    }
}

/// What a noise parameter sets.
#[derive(Debug, Clone, PartialEq)]
pub enum NoiseTarget {
    /// The inputs (model input indices) of one sensor in some classes.
    Inputs {
        inputs: Vec<usize>,
        classes: Vec<NoiseClass>,
    },
    /// One measured output in every class.
    Output { output: usize },
    /// One measured output (`#[observed(disturbed)]`) in some classes.
    OutputInClasses {
        output: usize,
        classes: Vec<NoiseClass>,
    },
    /// The pseudo attitude outputs in every class.
    Pseudo { outputs: Vec<usize> },
}

impl NoiseTarget {
    /// Whether it is a sensor's measured output (not an input, not the pseudo attitude).
    pub fn is_measured_output(&self) -> bool {
        matches!(self, Self::Output { .. } | Self::OutputInClasses { .. })
    }
}

/// The white noise of an input seen in its own readings: the residuals of polynomial fits over
/// short disjoint windows, `Σ r² ~ σ² χ²` where the motion is smooth at the window's scale
/// (see [`white_noise_terms`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WhiteNoiseTerms {
    /// `Σ r²` over the windows.
    pub sum_sq: f64,
    /// Their degrees of freedom.
    pub count: usize,
}

impl WhiteNoiseTerms {
    /// `−ln p(r | σ)` up to a constant, `η = ln σ`: `½ Σ r²/σ² + count · η`, with its
    /// derivative and Fisher information in η (2 per degree of freedom).
    pub fn cost(&self, eta: f64) -> (f64, f64, f64) {
        let scaled = self.sum_sq * (-2.0 * eta).exp();
        let n = self.count as f64;
        (0.5 * scaled + n * eta, n - scaled, 2.0 * n)
    }
}

/// One noise parameter `η = ln σ` of θ.
#[derive(Debug, Clone, PartialEq)]
pub struct NoiseParameter {
    pub name: String,
    /// Unit of σ (the variable's).
    pub unit: &'static str,
    pub target: NoiseTarget,
    /// For an input's noise: the information its own readings carry about it, which the
    /// likelihood of the innovations (the inputs taken as given) does not contain.
    pub white: Option<WhiteNoiseTerms>,
    /// Initial guess of σ.
    pub guess: f64,
    /// Bounds of σ.
    pub lower: f64,
    pub upper: f64,
}

impl NoiseParameter {
    /// The classes this parameter covers, joined by `+` (empty for outputs).
    pub fn class_label(&self) -> String {
        match &self.target {
            NoiseTarget::Inputs { classes, .. } | NoiseTarget::OutputInClasses { classes, .. } => {
                classes
                    .iter()
                    .map(|c| c.name())
                    .collect::<Vec<_>>()
                    .join("+")
            }
            _ => String::new(),
        }
    }
}

/// The noise of a prepared estimation: the classes of the samples, the σ that are fixed, and
/// the noise parameters at the end of θ with the slots they set.
#[derive(Debug, Clone, PartialEq)]
pub struct NoiseLayout {
    pub mode: NoiseMode,
    /// Class of every sample (also for [`NoiseMode::Paper`], where the smoother's noise has one
    /// class: the consistency check is made per class regardless).
    pub class_of: Vec<NoiseClass>,
    /// The smoother's noise with every σ at its fixed value or initial guess; its classes are
    /// [`NoiseClass::ALL`] in order (one class for [`NoiseMode::Paper`]).
    pub base: Noise,
    /// θ index of the first noise parameter.
    pub first: usize,
    pub parameters: Vec<NoiseParameter>,
    pub directions: NoiseDirections,
    /// Classes merged into a neighbour before the fit, with the reason.
    pub notes: Vec<String>,
}

impl NoiseLayout {
    /// The smoother's noise at θ.
    pub fn noise_at(&self, theta: &[f64]) -> Noise {
        let mut noise = self.base.clone();
        if self.parameters.is_empty() {
            return noise;
        }
        let eta = &theta[self.first..self.first + self.parameters.len()];
        for (slot, dir) in noise.input_std.iter_mut().zip(&self.directions.input) {
            if let Some(a) = dir {
                *slot = eta[*a].exp();
            }
        }
        for (slot, dir) in noise.output_std.iter_mut().zip(&self.directions.output) {
            if let Some(a) = dir {
                *slot = eta[*a].exp();
            }
        }
        noise
    }

    /// The noise directions for the tangent-linear smoother (none without noise parameters).
    pub fn directions(&self) -> Option<&NoiseDirections> {
        (!self.parameters.is_empty()).then_some(&self.directions)
    }

    /// Keeps every σ at its initial guess: no noise parameters.
    pub(super) fn freeze(&mut self) {
        self.parameters.clear();
        self.directions.count = 0;
        self.directions.input.fill(None);
        self.directions.output.fill(None);
        self.mode = NoiseMode::Fixed;
    }

    /// θ indices of the noise parameters.
    pub fn range(&self) -> std::ops::Range<usize> {
        self.first..self.first + self.parameters.len()
    }
}

/// Names of the outputs that receive the pseudo attitude.
pub(super) const PSEUDO: [&str; 3] = ["roll", "pitch", "yaw"];

/// Inputs grouped into sensors: the name up to the last `_` and the unit (`gyro_x` … → `gyro`).
pub(super) fn sensors(vars: &[Variable]) -> Vec<(String, Vec<usize>)> {
    let mut groups: Vec<(String, &str, Vec<usize>)> = Vec::new();
    for (i, v) in vars.iter().enumerate() {
        let stem = v.name.rsplit_once('_').map_or(v.name, |(s, _)| s);
        match groups
            .iter_mut()
            .find(|(s, u, _)| s == stem && *u == v.unit)
        {
            Some(g) => g.2.push(i),
            None => groups.push((stem.to_owned(), v.unit, vec![i])),
        }
    }
    groups.into_iter().map(|(s, _, m)| (s, m)).collect()
}

/// Axes of one sensor whose white noise differs by more than this factor are reported: one σ
/// per sensor and class is estimated (see README for why not one per axis).
const ANISOTROPY: f64 = 1.5;

/// A σ with three significant digits.
fn shown_sigma(sigma: f64) -> String {
    format!("{sigma:.3e}")
        .parse::<f64>()
        .map_or_else(|_| sigma.to_string(), |v| v.to_string())
}

/// How far an estimated σ may move from its data-driven guess: a factor of 1 000 down (a
/// channel whose white noise is mostly real motion, such as vibration the gyro measures
/// correctly) and 100 up.
const GUESS_RANGE: (f64, f64) = (1e-3, 1e2);
/// Bounds of the pseudo attitude's σ, rad: 1° to 10°. Above 1° the likelihood finds a hill
/// whose skis do not follow its geometry (a flexing table, wrong γ or α) and trusts the pseudo
/// attitude less. Below it the white measurement noise is the wrong model: a track's deviations
/// last over metres, many samples, so a white σ fitted to them would overstate their
/// information; and as σ approaches the gyro's own increments (`h σ_u`, 0.03° at the paper's
/// noise) their interpolation, which the white process noise does not describe, is taken for
/// pseudo-attitude information. Measured on simulated jumps (whose track is exact): a floor of
/// 0.2° biases the track's gyro noise by 1-3 σ and 0.05° by 4 σ, 1° by less than 0.5 σ.
const PSEUDO_RANGE: (f64, f64) = (0.017_453_292_519_943_295, 0.174_532_925_199_432_95);

/// The data the layout is made from.
pub(super) struct NoiseData<'a> {
    pub time: &'a [f64],
    /// `N × nu`.
    pub inputs: &'a [f64],
    pub measurements: &'a Measurements,
    pub class_of: Vec<NoiseClass>,
    /// Per sample, whether every input was measured (not bridged): only those show its noise.
    pub known: &'a [bool],
}

/// Which classes have a parameter of their own, and which borrow a neighbour's: classes with
/// fewer than [`MIN_CLASS_SAMPLES`] samples join the preferred present neighbour (a merged
/// class can take further ones). Returns for every class its representative (`None` if absent)
/// and the notes.
fn merge_short_classes(
    class_of: &[NoiseClass],
) -> ([Option<NoiseClass>; NoiseClass::ALL.len()], Vec<String>) {
    let mut count = [0usize; NoiseClass::ALL.len()];
    for c in class_of {
        count[c.index()] += 1;
    }
    let mut owner: [Option<NoiseClass>; NoiseClass::ALL.len()] =
        NoiseClass::ALL.map(|c| (count[c.index()] > 0).then_some(c));
    let mut notes = Vec::new();
    let big = |c: NoiseClass| count[c.index()] >= MIN_CLASS_SAMPLES;
    if !NoiseClass::ALL.into_iter().any(big) {
        // Nothing is long enough: one parameter for everything.
        let first = NoiseClass::ALL.into_iter().find(|c| count[c.index()] > 0);
        for o in owner.iter_mut().filter(|o| o.is_some()) {
            *o = first;
        }
        return (owner, notes);
    }
    for c in NoiseClass::ALL {
        if count[c.index()] == 0 || big(c) {
            continue;
        }
        if let Some(n) = c.neighbours().into_iter().find(|&n| big(n)) {
            owner[c.index()] = Some(n);
            notes.push(format!(
                "noise class `{c}` has only {} samples (at least {MIN_CLASS_SAMPLES} needed for a \
                 noise parameter of its own): it shares `{n}`'s",
                count[c.index()]
            ));
        }
    }
    (owner, notes)
}

/// The noise layout of `model` on `data` (see the module docs). `first` is the θ index of the
/// first noise parameter.
pub(super) fn layout<M: Model + ?Sized>(
    model: &M,
    data: NoiseData,
    settings: &NoiseSettings,
    first: usize,
) -> Result<NoiseLayout, EstimateError> {
    settings.validate()?;
    let (nx, nu, ny) = (model.nx(), model.nu(), model.ny());
    let n = data.time.len();
    let outputs = model.outputs();
    let is_pseudo = |i: usize| PSEUDO.contains(&outputs[i].name);
    let mode = settings.mode;
    let classes = if mode == NoiseMode::Paper {
        1
    } else {
        NoiseClass::ALL.len()
    };
    let class_index = |c: NoiseClass| if classes == 1 { 0 } else { c.index() };
    let mut base = Noise {
        p0_diag: vec![settings.p0; nx],
        class: if classes == 1 {
            Vec::new()
        } else {
            data.class_of.iter().map(|c| c.index() as u8).collect()
        },
        input_std: vec![0.0; classes * nu],
        output_std: vec![0.0; classes * ny],
        input_extra_var: Vec::new(),
    };
    let class_list: Vec<NoiseClass> = if classes == 1 {
        vec![NoiseClass::Track]
    } else {
        NoiseClass::ALL.to_vec()
    };
    for &c in &class_list {
        let row = class_index(c);
        for j in 0..nu {
            base.input_std[row * nu + j] = settings.input_std.of(c);
        }
        for (i, out) in outputs.iter().enumerate() {
            base.output_std[row * ny + i] = match out.observed {
                Observed::Pseudo { std, .. } => std,
                _ if is_pseudo(i) => settings.pseudo_std.of(c),
                _ => settings.output_std.of(c),
            };
        }
    }
    let mut result = NoiseLayout {
        mode,
        class_of: data.class_of,
        base,
        first,
        parameters: Vec::new(),
        directions: NoiseDirections {
            count: 0,
            input: vec![None; classes * nu],
            output: vec![None; classes * ny],
        },
        notes: Vec::new(),
    };
    if mode != NoiseMode::Estimate {
        return Ok(result);
    }
    let (owner, notes) = merge_short_classes(&result.class_of);
    result.notes = notes;
    let class_of = &result.class_of;
    // Inputs: one parameter per sensor and class (merged classes share it).
    for (sensor, members) in sensors(model.inputs()) {
        for rep in NoiseClass::ALL {
            let covered: Vec<NoiseClass> = NoiseClass::ALL
                .into_iter()
                .filter(|c| owner[c.index()] == Some(rep))
                .collect();
            if covered.is_empty() {
                continue;
            }
            let guesses: Vec<f64> = members
                .iter()
                .filter_map(|&j| {
                    white_noise_std(
                        data.time,
                        |k| data.inputs[k * nu + j],
                        |k| data.known[k] && covered.contains(&class_of[k]),
                    )
                })
                .collect();
            let guess = median(&guesses).unwrap_or_else(|| settings.input_std.of(rep));
            let (lo, hi) = guesses
                .iter()
                .fold((f64::INFINITY, 0.0f64), |(lo, hi), &g| {
                    (lo.min(g), hi.max(g))
                });
            if guesses.len() > 1 && hi > ANISOTROPY * lo {
                let axes: Vec<String> = members
                    .iter()
                    .zip(&guesses)
                    .map(|(&j, g)| format!("{} {}", model.inputs()[j].name, shown_sigma(*g)))
                    .collect();
                result.notes.push(format!(
                    "the white noise of the {sensor} axes differs by {:.1}× in noise class `{}` \
                     ({}): one σ for all of them is estimated",
                    hi / lo,
                    rep,
                    axes.join(", ")
                ));
            }
            let white = white_noise_terms(
                data.time,
                members.len(),
                |c, k| data.inputs[k * nu + members[c]],
                |k| data.known[k] && covered.contains(&class_of[k]),
                guess,
            );
            let a = result.parameters.len();
            for &c in &covered {
                for &j in &members {
                    result.directions.input[c.index() * nu + j] = Some(a);
                    result.base.input_std[c.index() * nu + j] = guess;
                }
            }
            let label: Vec<&str> = covered.iter().map(|c| c.name()).collect();
            result.parameters.push(NoiseParameter {
                name: format!("{sensor}_noise@{}", label.join("+")),
                unit: model.inputs()[members[0]].unit,
                target: NoiseTarget::Inputs {
                    inputs: members.clone(),
                    classes: covered,
                },
                white: (white.count > 0).then_some(white),
                guess,
                lower: guess * GUESS_RANGE.0,
                upper: guess * GUESS_RANGE.1,
            });
        }
    }
    // Measured outputs: one parameter each, all classes; a definition's pseudo reading keeps the
    // σ it declares.
    let z = data.measurements;
    let observed_anywhere = |i: usize| (0..n).any(|k| z.mask(k) >> i & 1 == 1);
    for (i, out) in outputs.iter().enumerate() {
        if is_pseudo(i) || out.observed.is_pseudo() || !observed_anywhere(i) {
            continue;
        }
        if out.observed == Observed::Disturbed {
            disturbed_output_noise(&mut result, (i, out), data.time, z, &owner, settings);
            continue;
        }
        let guess = white_noise_std(
            data.time,
            |k| z.get(k, i).unwrap_or(f64::NAN),
            |k| z.mask(k) >> i & 1 == 1,
        )
        .unwrap_or(settings.output_std.all);
        let a = result.parameters.len();
        for c in 0..classes {
            result.directions.output[c * ny + i] = Some(a);
            result.base.output_std[c * ny + i] = guess;
        }
        result.parameters.push(NoiseParameter {
            name: format!("{}_noise", out.name),
            unit: out.unit,
            target: NoiseTarget::Output { output: i },
            white: None,
            guess,
            lower: guess * GUESS_RANGE.0,
            upper: guess * GUESS_RANGE.1,
        });
    }
    // The pseudo attitude: one parameter for its outputs, if any sample has one.
    let pseudo: Vec<usize> = (0..ny)
        .filter(|&i| is_pseudo(i) && observed_anywhere(i))
        .collect();
    if !pseudo.is_empty() {
        let guess = settings
            .pseudo_std
            .all
            .clamp(PSEUDO_RANGE.0, PSEUDO_RANGE.1);
        let a = result.parameters.len();
        for c in 0..classes {
            for &i in &pseudo {
                result.directions.output[c * ny + i] = Some(a);
                result.base.output_std[c * ny + i] = guess;
            }
        }
        result.parameters.push(NoiseParameter {
            name: "pseudo_attitude_noise".into(),
            unit: "rad",
            target: NoiseTarget::Pseudo { outputs: pseudo },
            white: None,
            guess,
            lower: PSEUDO_RANGE.0,
            upper: PSEUDO_RANGE.1,
        });
    }
    result.directions.count = result.parameters.len();
    Ok(result)
}

/// The noise parameters of a `#[observed(disturbed)]` output: one per noise class (merged classes
/// share it). At rest the model predicts a constant reading, so the guess is the readings'
/// spread about their mean in each rest (a real sensor's slow wander included, which the
/// white noise of short windows misses: 0.7 against 0.23 µT for BROAD's magnetometer); elsewhere
/// the model's error is not white, so the guess is the readings' own spread there (the output
/// barely counts in the fit with the noise fixed), which [`super::run`] then replaces by the
/// innovations' moments.
fn disturbed_output_noise(
    result: &mut NoiseLayout,
    (i, out): (usize, &Variable),
    time: &[f64],
    z: &Measurements,
    owner: &[Option<NoiseClass>; NoiseClass::ALL.len()],
    settings: &NoiseSettings,
) {
    let ny = z.ny();
    for rep in NoiseClass::ALL {
        let covered: Vec<NoiseClass> = NoiseClass::ALL
            .into_iter()
            .filter(|c| owner[c.index()] == Some(rep))
            .collect();
        let take = |k: usize| z.mask(k) >> i & 1 == 1 && covered.contains(&result.class_of[k]);
        let values: Vec<f64> = (0..time.len())
            .filter(|&k| take(k))
            .filter_map(|k| z.get(k, i))
            .collect();
        if values.len() < 2 {
            continue;
        }
        let guess = if rep == NoiseClass::Still {
            spread_at_rest(z, i, &|k| covered.contains(&result.class_of[k]))
        } else {
            let mean = values.iter().sum::<f64>() / values.len() as f64;
            let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / values.len() as f64;
            (var > 0.0).then(|| var.sqrt())
        }
        .unwrap_or(settings.output_std.all);
        let a = result.parameters.len();
        for c in &covered {
            result.directions.output[c.index() * ny + i] = Some(a);
            result.base.output_std[c.index() * ny + i] = guess;
        }
        let label: Vec<&str> = covered.iter().map(|c| c.name()).collect();
        result.parameters.push(NoiseParameter {
            name: format!("{}_noise@{}", out.name, label.join("+")),
            unit: out.unit,
            target: NoiseTarget::OutputInClasses {
                output: i,
                classes: covered,
            },
            white: None,
            guess,
            lower: guess * GUESS_RANGE.0,
            upper: guess * GUESS_RANGE.1,
        });
    }
}

/// The pooled standard deviation of output `i`'s readings about their mean in each run of
/// consecutive samples `take` selects, `None` with fewer than two readings in every run.
fn spread_at_rest(z: &Measurements, i: usize, take: &dyn Fn(usize) -> bool) -> Option<f64> {
    let (mut sum_sq, mut dof) = (0.0, 0usize);
    let mut run: Vec<f64> = Vec::new();
    let mut close = |run: &mut Vec<f64>| {
        if run.len() >= 2 {
            let mean = run.iter().sum::<f64>() / run.len() as f64;
            sum_sq += run.iter().map(|v| (v - mean).powi(2)).sum::<f64>();
            dof += run.len() - 1;
        }
        run.clear();
    };
    for k in 0..z.len() {
        match (take(k), z.get(k, i)) {
            (true, Some(v)) => run.push(v),
            (true, None) => {}
            (false, _) => close(&mut run),
        }
    }
    close(&mut run);
    (dof > 0 && sum_sq > 0.0).then(|| (sum_sq / dof as f64).sqrt())
}

fn median(v: &[f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let m = s.len() / 2;
    Some(if s.len() % 2 == 1 {
        s[m]
    } else {
        0.5 * (s[m - 1] + s[m])
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng, rngs::StdRng};
    use rand_distr::StandardNormal;

    #[test]
    fn window_fits_find_white_noise_under_a_moving_signal() {
        use std::f64::consts::PI;
        let mut rng = StdRng::seed_from_u64(7);
        let time: Vec<f64> = (0..4000).map(|k| k as f64 * 0.01).collect();
        for sigma in [0.002, 0.05, 0.15] {
            // A 2° flight wobble at 1.7 Hz (0.37 rad/s).
            let v: Vec<f64> = time
                .iter()
                .map(|t| {
                    0.37 * (2.0 * PI * 1.7 * t).sin() + sigma * rng.sample::<f64, _>(StandardNormal)
                })
                .collect();
            let got = white_noise_std(&time, |k| v[k], |_| true).unwrap();
            assert!((got / sigma - 1.0).abs() < 0.1, "σ {sigma}: got {got}");
        }
    }

    #[test]
    fn a_quantised_still_channel_gets_its_quantisation_noise() {
        let time: Vec<f64> = (0..200).map(|k| k as f64 * 0.01).collect();
        let v: Vec<f64> = (0..200)
            .map(|k| if k % 37 == 0 { 0.001 } else { 0.0 })
            .collect();
        let got = white_noise_std(&time, |k| v[k], |_| true).unwrap();
        assert!((got - 0.001 / 12f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn classes_follow_the_phases() {
        let phases = Phases {
            inrun_start: 1.0,
            transition_start: 2.0,
            table_start: 3.0,
            takeoff: 4.0,
            landing: Some(6.0),
            static_windows: vec![(0.0, 1.5), (9.0, 10.0)],
        };
        let time = [0.5, 1.6, 3.9, 4.0, 5.9, 6.0, 9.5];
        use NoiseClass::*;
        assert_eq!(
            classify(&time, &phases),
            [Still, Track, Track, Flight, Flight, Ground, Still]
        );
        let no_landing = Phases {
            landing: None,
            ..phases
        };
        assert_eq!(classify(&[4.5], &no_landing), [Ground]);
    }

    #[test]
    fn a_short_class_borrows_its_neighbours_parameter() {
        use NoiseClass::*;
        let mut class_of = vec![Still; 100];
        class_of.extend([Track; 200]);
        class_of.extend([Flight; 20]);
        class_of.extend([Ground; 300]);
        let (owner, notes) = merge_short_classes(&class_of);
        assert_eq!(
            owner,
            [Some(Still), Some(Track), Some(Ground), Some(Ground), None]
        );
        assert_eq!(notes.len(), 1);
        assert!(
            notes[0].contains("`flight` has only 20 samples"),
            "{}",
            notes[0]
        );
    }
}
