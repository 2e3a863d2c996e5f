//! Tests of the maximum-likelihood estimation.

// θ entries, truths and σ are parallel arrays indexed together.
#![allow(clippy::needless_range_loop)]

use super::*;
use crate::sim::{JumpConfig, Side, SimulatedJump, simulate};
use crate::smoother::wrap_angle;
use telemark_models::SkiEuler;

/// A simulated jump with everything `estimate` needs.
struct Case {
    jump: SimulatedJump,
    recording: Recording,
    phases: Phases,
    hill: HillGeometry,
    constants: Vec<(&'static str, f64)>,
}

impl Case {
    fn new(config: &JumpConfig) -> Self {
        let jump = simulate(config).expect("valid config");
        Self {
            recording: Recording::from_simulated(&jump),
            phases: Phases::from_simulated(&jump),
            hill: HillGeometry::from(&jump.config.hill),
            constants: simulated_constants(&jump),
            jump,
        }
    }

    /// A short, low-rate paper-like jump for debug-mode tests.
    fn light(side: Side, seed: u64) -> Self {
        let mut c = JumpConfig::paper_like(side, seed);
        c.rate = 50.0;
        c.timeline.carry = 4.0;
        c.timeline.ground_static = 8.0;
        Self::new(&c)
    }

    /// [`Case::light`] with lost samples (a gap in the in-run, one in the flight, 1 % single
    /// samples) and the gyro clipped on the stop turn at 80 % of its largest true rate there:
    /// every kind of bridged interval.
    fn light_flawed(side: Side, seed: u64) -> Self {
        let mut case = Self::light(side, seed);
        let jump = &case.jump;
        let p = &jump.phases;
        let (from, to) = jump.stop_turn;
        let largest = (0..jump.time.len())
            .filter(|&k| jump.time[k] >= from && jump.time[k] < to)
            .flat_map(|k| jump.body_rate[k].map(f64::abs))
            .fold(0.0, f64::max);
        let flaws = crate::sim::Flaws {
            gaps: vec![
                (p.inrun_start + 1.0, p.inrun_start + 1.3),
                (p.takeoff + 0.6, p.takeoff + 0.9),
            ],
            drop_probability: 0.01,
            clip: Some(crate::sim::Clip {
                limit: 0.8 * largest,
                from,
                to,
            }),
            seed,
            ..Default::default()
        };
        let flawed = crate::sim::with_flaws(jump, &flaws);
        case.recording = Recording::from_flawed(&flawed);
        case
    }

    fn setup(&self, settings: &Settings) -> Setup {
        prepare(
            &SkiEuler,
            &self.recording,
            &self.phases,
            &self.hill,
            &self.constants,
            settings,
        )
        .expect("prepare")
    }

    fn estimate(&self, settings: &Settings) -> MlEstimate {
        estimate(
            &SkiEuler,
            &self.recording,
            &self.phases,
            &self.hill,
            &self.constants,
            settings,
        )
        .expect("estimate")
    }

    /// True θ: initial attitude, then the sensor errors in the model's order.
    fn truth(&self) -> Vec<f64> {
        let e = &self.jump.errors;
        let mut t = self.jump.attitude[0].to_vec();
        t.extend(e.gyro_bias);
        t.extend(e.mag_bias);
        t.extend(e.mag_scale);
        t
    }

    /// [`Case::truth`] and `ln σ` of the true noise of the setup's noise parameters (the pseudo
    /// attitude, exact in the simulator, at the floor of its σ).
    fn truth_with_noise(&self, setup: &Setup) -> Vec<f64> {
        let mut t = self.truth();
        let noise = &self.jump.config.noise;
        let layout = &setup.noise;
        for (a, p) in layout.parameters.iter().enumerate() {
            let sigma = match &p.target {
                NoiseTarget::Inputs { classes, .. } => noise
                    .gyro_by_class
                    .map_or(noise.gyro, |g| g[classes[0].index()]),
                NoiseTarget::Output { .. } => noise.mag,
                NoiseTarget::OutputInClasses { .. } => noise.accel,
                NoiseTarget::Pseudo { .. } => setup.bounds.lower[layout.first + a].exp(),
            };
            t.push(sigma.ln());
        }
        t
    }

    /// Largest |attitude error| / achievable σ over all samples and states, and the largest
    /// attitude error (rad).
    fn attitude_errors(&self, r: &MlEstimate) -> (f64, f64) {
        let mut worst_ratio: f64 = 0.0;
        let mut worst: f64 = 0.0;
        for (k, truth) in self.jump.attitude.iter().enumerate() {
            for s in 0..3 {
                let err = wrap_angle(r.state(k)[s] - truth[s]).abs();
                worst = worst.max(err);
                worst_ratio = worst_ratio.max(err / r.achievable_std[k * 3 + s]);
            }
        }
        (worst_ratio, worst)
    }
}

/// `theta` (initial states and model parameters) followed by the setup's noise parameters near
/// their initial guess (`ln σ` off by up to 0.05).
fn with_noise(setup: &Setup, mut theta: Vec<f64>) -> Vec<f64> {
    let offsets = [0.05, -0.03, 0.02];
    let first = theta.len();
    theta.extend(
        setup.theta0[first..]
            .iter()
            .enumerate()
            .map(|(i, v)| v + offsets[i % 3]),
    );
    theta
}

/// θ near the truth (as after a few iterations): every entry off by a fraction of its scale.
fn near_truth(case: &Case) -> Vec<f64> {
    let offsets = [
        0.01, -0.02, 0.015, 0.004, -0.003, 0.005, 1.5, -2.0, 1.0, 0.01, -0.02, 0.015,
    ];
    case.truth()
        .iter()
        .zip(offsets)
        .map(|(t, o)| t + o)
        .collect()
}

// ---------------------------------------------------------------------------------------------
// Measurements and initial guess
// ---------------------------------------------------------------------------------------------

#[test]
fn measurements_follow_the_phases() {
    let case = Case::light(Side::Left, 3);
    let setup = case.setup(&Settings::default());
    let z = &setup.measurements;
    let p = &case.phases;
    let (gamma, alpha) = (case.hill.gamma, case.hill.alpha);
    assert_eq!(
        p.inrun_start, 0.0,
        "the simulated skis rest in the track from t = 0"
    );
    let mut seen = [0usize; 4];
    for (k, &t) in setup.time.iter().enumerate() {
        let mag = z.values(k)[3..].to_vec();
        assert_eq!(
            mag,
            case.jump.mag[k].to_vec(),
            "magnetometer at every sample"
        );
        let (mask, pitch) = if t < p.transition_start {
            seen[0] += 1;
            (0b111_111, Some(-gamma))
        } else if t < p.table_start {
            seen[1] += 1;
            (0b111_101, None)
        } else if t < p.takeoff {
            seen[2] += 1;
            (0b111_111, Some(-alpha))
        } else {
            seen[3] += 1;
            (0b111_000, None)
        };
        assert_eq!(z.mask(k), mask, "mask at t = {t}");
        assert_eq!(z.get(k, 1), pitch);
        if mask & 1 == 1 {
            assert_eq!((z.get(k, 0), z.get(k, 2)), (Some(0.0), Some(0.0)));
        }
    }
    assert!(seen.iter().all(|&c| c > 0), "{seen:?}");
    // The paper's noise: pseudo σ on the angle outputs, magnetometer σ on the others.
    let paper = case.setup(&Settings {
        noise: NoiseSettings::paper(),
        ..Settings::default()
    });
    let base = &paper.noise.base;
    assert_eq!(base.output_std[..3], [1f64.to_radians(); 3]);
    assert_eq!(base.output_std[3..], [1.0; 3]);
    assert_eq!(base.input_std, vec![0.05; 3]);
    assert_eq!(base.p0_diag, vec![1e-9; 3]);
    assert!(base.class.is_empty() && paper.noise.parameters.is_empty());
    assert_eq!(paper.theta0.len(), 12);
    // Estimated noise: a gyro σ per class, a σ per magnetometer axis and the pseudo attitude's,
    // starting from the sensors' white noise (the simulator's 0.05 rad/s and 1 µT).
    let names: Vec<&str> = setup.names[12..].iter().map(String::as_str).collect();
    assert_eq!(
        names,
        [
            "gyro_noise@still",
            "gyro_noise@track",
            "gyro_noise@flight",
            "gyro_noise@ground",
            "mag_x_noise",
            "mag_y_noise",
            "mag_z_noise",
            "pseudo_attitude_noise"
        ]
    );
    for (name, guess) in names.iter().zip(&setup.theta0[12..]) {
        let truth: f64 = match *name {
            n if n.starts_with("gyro") => 0.05,
            n if n.starts_with("mag") => 1.0,
            _ => 1f64.to_radians(),
        };
        assert!(
            (guess.exp() / truth - 1.0).abs() < 0.25,
            "{name}: guess {} for {truth}",
            guess.exp()
        );
    }
    assert_eq!(setup.noise.class_of.len(), setup.time.len());
}

#[test]
fn initial_guess_from_static_windows_and_pseudo_attitude() {
    let case = Case::light(Side::Right, 4);
    let setup = case.setup(&Settings::default());
    // This short recording turns too little for the magnetometer's ellipsoid fit (see
    // `magnetometer_guess_from_an_ellipsoid_fit_starts_near_the_optimum`): that is the only
    // warning, and the calibration on the attitude without it is the start.
    assert_eq!(setup.warnings.len(), 1, "{:?}", setup.warnings);
    assert!(
        setup.warnings[0].contains("no calibration guess from the readings of mag_x")
            && setup.warnings[0].contains("start from a calibration on the attitude without them"),
        "{:?}",
        setup.warnings
    );
    assert_eq!(&setup.theta0[..3], &[0.0, -case.hill.gamma, 0.0]);
    // Mean gyro over the static windows: within 4 σ_ω/√N of the true bias.
    let n_static = case
        .jump
        .time
        .iter()
        .filter(|&&t| {
            case.phases
                .static_windows
                .iter()
                .any(|&(a, b)| t >= a && t <= b)
        })
        .count();
    let tol = 4.0 * 0.05 / (n_static as f64).sqrt();
    for i in 0..3 {
        let (guess, truth) = (setup.theta0[3 + i], case.jump.errors.gyro_bias[i]);
        assert!((guess - truth).abs() < tol, "bias {i}: {guess} vs {truth}");
    }
    // Magnetometer biases within 5 µT and scale factors within 0.05 of the truth (drawn at
    // 20-30 µT and 5-10 %).
    let e = &case.jump.errors;
    for a in 0..3 {
        let (bias, scale) = (setup.theta0[6 + a], setup.theta0[9 + a]);
        assert!(
            (bias - e.mag_bias[a]).abs() < 5.0,
            "bias {a}: {bias} vs {}",
            e.mag_bias[a]
        );
        assert!(
            (scale - e.mag_scale[a]).abs() < 0.05,
            "scale {a}: {scale} vs {}",
            e.mag_scale[a]
        );
    }
    // Bounds from the definition, angles in [-π, π].
    assert_eq!(setup.bounds.lower[0], -std::f64::consts::PI);
    assert_eq!(setup.bounds.upper[5], 0.6);
    assert_eq!(setup.bounds.lower[8], -150.0);
    // Without a static window: definition values and a warning.
    let mut phases = case.phases.clone();
    phases.static_windows.clear();
    let setup = prepare(
        &SkiEuler,
        &case.recording,
        &phases,
        &case.hill,
        &case.constants,
        &Settings::default(),
    )
    .unwrap();
    assert_eq!(&setup.theta0[3..6], &[0.0; 3]);
    assert!(setup.warnings.iter().any(|w| w.contains("static")));
    // Overrides by name; unknown names are errors.
    let settings = Settings {
        initial: vec![("mag_bias_x".into(), 5.0)],
        bounds: vec![("mag_scale_y".into(), -0.1, 0.1)],
        ..Settings::default()
    };
    let setup = case.setup(&settings);
    assert_eq!(setup.theta0[6], 5.0);
    assert_eq!(
        (setup.bounds.lower[10], setup.bounds.upper[10]),
        (-0.1, 0.1)
    );
    let bad = Settings {
        initial: vec![("nope".into(), 1.0)],
        ..Settings::default()
    };
    let err = prepare(
        &SkiEuler,
        &case.recording,
        &case.phases,
        &case.hill,
        &[],
        &bad,
    );
    assert!(matches!(err, Err(EstimateError::UnknownName { .. })));
    let mut swapped = case.phases.clone();
    swapped.table_start = swapped.takeoff + 1.0;
    let err = prepare(
        &SkiEuler,
        &case.recording,
        &swapped,
        &case.hill,
        &[],
        &Settings::default(),
    );
    assert!(matches!(
        err,
        Err(EstimateError::Invalid { what: "phases", .. })
    ));
    let missing = Recording::new(case.recording.time.clone());
    let err = prepare(
        &SkiEuler,
        &missing,
        &case.phases,
        &case.hill,
        &[],
        &Settings::default(),
    );
    assert!(matches!(err, Err(EstimateError::MissingInput(ref n)) if n == "gyro_x"));
}

#[test]
fn a_second_model_gets_its_setup_by_names() {
    // The quaternion model shares input, parameter and output names but not the states: the
    // input biases are found from its Jacobians, the pseudo attitude goes to its angle outputs.
    let case = Case::light(Side::Left, 9);
    let euler = case.setup(&Settings::default());
    let quat = prepare(
        &telemark_models::QuaternionAttitude,
        &case.recording,
        &case.phases,
        &case.hill,
        &case.constants,
        &Settings::default(),
    )
    .unwrap();
    assert_eq!(
        &quat.names[..4],
        &["initial_q0", "initial_q1", "initial_q2", "initial_q3"]
    );
    assert!(
        quat.bounds.lower[..4]
            .iter()
            .all(|b| *b == f64::NEG_INFINITY)
    );
    assert_eq!(&quat.theta0[4..7], &euler.theta0[3..6], "gyro-bias guess");
    let (zq, ze) = (&quat.measurements, &euler.measurements);
    for k in 0..ze.len() {
        assert_eq!(zq.mask(k), ze.mask(k));
        assert!((0..6).all(|i| zq.get(k, i) == ze.get(k, i)));
    }
}

/// `recording` prepared for `model` as a recording without a hill: level, no jump, the rests of
/// `case`'s static windows.
fn without_a_hill(model: &dyn Model, recording: &Recording, case: &Case) -> (Phases, Setup) {
    let phases = Phases::without_jump(case.phases.static_windows.clone());
    let level = HillGeometry {
        gamma: 0.0,
        alpha: 0.0,
    };
    let setup = prepare(model, recording, &phases, &level, &[], &Settings::default()).unwrap();
    (phases, setup)
}

/// A definition's pseudo reading (`imu_9d_nav`'s position, read as 0 once a second with σ 0.5 m)
/// is set at the first sample of each second from the recording's start, with its declared σ
/// and no noise parameter; a held repeat of the accelerometer, the model's input and at rest its
/// output, is taken as the input and left out as a measurement.
#[test]
fn a_pseudo_reading_and_a_held_sample_are_measured_as_the_definition_says() {
    let model = telemark_models::by_name("imu_9d_nav").expect("compiled in");
    let case = Case::light(Side::Left, 3);
    let n = case.recording.len();
    let held: Vec<bool> = (0..n).map(|k| k % 3 == 1).collect();
    let recording = case.recording.clone().with_held("acc_x", held.clone());
    let (phases, setup) = without_a_hill(model, &recording, &case);
    let out = |name: &str| model.outputs().iter().position(|o| o.name == name).unwrap();
    let (pos_n, acc_x) = (out("pos_n"), out("acc_x"));
    let t0 = setup.time[0];
    let z = &setup.measurements;
    let mut readings = 0;
    for (k, &t) in setup.time.iter().enumerate() {
        let new_second = k == 0 || ((t - t0).floor() > (setup.time[k - 1] - t0).floor());
        assert_eq!(z.get(k, pos_n), new_second.then_some(0.0), "sample {k}");
        readings += usize::from(new_second);
        let at_rest = phases.static_windows.iter().any(|&(a, b)| t >= a && t <= b);
        assert_eq!(z.get(k, acc_x).is_some(), at_rest && !held[k], "sample {k}");
        let input = model
            .inputs()
            .iter()
            .position(|v| v.name == "acc_x")
            .unwrap();
        assert_eq!(
            setup.inputs[k * model.nu() + input],
            case.recording.channel("acc_x").unwrap()[k]
        );
    }
    let seconds = (setup.time[n - 1] - t0).floor() as usize + 1;
    assert_eq!(readings, seconds);
    let noise = &setup.noise;
    let ny = model.ny();
    let classes = noise.base.output_std.len() / ny;
    assert!((0..classes).all(|c| noise.base.output_std[c * ny + pos_n] == 0.5));
    assert!((0..classes).all(|c| noise.directions.output[c * ny + pos_n].is_none()));
    assert!(noise.parameters.iter().all(|p| !p.name.starts_with("pos_")));
}

// ---------------------------------------------------------------------------------------------
// Gradients and sensitivities
// ---------------------------------------------------------------------------------------------

/// Cost, gradient and information of `mode` at θ, with `R_i` relaxed at θ and then fixed.
fn derivatives_at<'a>(
    setup: &'a Setup,
    mode: CostMode,
    sens: Sensitivities,
    theta: &[f64],
) -> (f64, Vec<f64>, Vec<f64>, MlObjective<'a, SkiEuler>) {
    let mut obj = MlObjective::new(&SkiEuler, setup, mode, sens);
    if mode != CostMode::Pem {
        assert!(obj.relax_now(theta));
    }
    let e = obj.evaluate_fixed(theta, true);
    (e.cost, e.gradient.unwrap(), e.information.unwrap(), obj)
}

/// The gradient of each cost from `sens` equals the central difference of the cost itself
/// within `rel` of the entry plus `abs` of the gradient's norm.
fn assert_gradient_matches_cost_differences(case: &Case, sens: Sensitivities, rel: f64, abs: f64) {
    let setup = case.setup(&Settings::default());
    let theta = with_noise(&setup, near_truth(case));
    for mode in [CostMode::Pem, CostMode::Fem, CostMode::Paper] {
        let (_, grad, _, mut obj) = derivatives_at(&setup, mode, sens, &theta);
        let gnorm = grad.iter().map(|g| g * g).sum::<f64>().sqrt();
        assert!(gnorm > 1.0, "{mode:?}: θ must be away from the optimum");
        for i in 0..theta.len() {
            let h = 1e-4 * theta[i].abs().max(0.01);
            let mut tp = theta.clone();
            tp[i] += h;
            let cp = obj.evaluate_fixed(&tp, false).cost;
            tp[i] -= 2.0 * h;
            let cm = obj.evaluate_fixed(&tp, false).cost;
            let fd = (cp - cm) / (2.0 * h);
            assert!(
                (fd - grad[i]).abs() <= rel * grad[i].abs() + abs * gnorm,
                "{mode:?} {sens:?} θ_{i}: gradient {} vs central difference {fd}",
                grad[i]
            );
        }
    }
}

#[test]
fn gradient_of_each_cost_equals_central_difference_of_the_cost() {
    let sens = Sensitivities::FdCentral { rel_step: 1e-5 };
    assert_gradient_matches_cost_differences(&Case::light(Side::Left, 5), sens, 2e-4, 1e-7);
}

#[test]
fn fd_forward_and_fd_central_sensitivities_agree() {
    let case = Case::light(Side::Right, 6);
    let setup = case.setup(&Settings::default());
    let theta = with_noise(&setup, near_truth(&case));
    for mode in [CostMode::Pem, CostMode::Fem, CostMode::Paper] {
        let (_, gf, hf, mut of) = derivatives_at(
            &setup,
            mode,
            Sensitivities::FdForward { rel_step: 1e-6 },
            &theta,
        );
        let (_, gc, hc, mut oc) = derivatives_at(
            &setup,
            mode,
            Sensitivities::FdCentral { rel_step: 1e-4 },
            &theta,
        );
        // Smoothed-state sensitivities (the achievable σ's J_k).
        let (jf, jc) = (of.sensitivities(&theta).dxs, oc.sensitivities(&theta).dxs);
        let jmax = jc.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(jmax > 0.0);
        for (a, b) in jf.iter().zip(&jc) {
            assert!(
                (a - b).abs() <= 1e-4 * b.abs() + 1e-6 * jmax,
                "∂x^s/∂θ: {a} vs {b}"
            );
        }
        let n = theta.len();
        let gnorm = gc.iter().map(|g| g * g).sum::<f64>().sqrt();
        for i in 0..n {
            assert!(
                (gf[i] - gc[i]).abs() <= 1e-3 * gc[i].abs() + 1e-6 * gnorm,
                "{mode:?} gradient {i}: {} vs {}",
                gf[i],
                gc[i]
            );
            for j in 0..n {
                let scale = (hc[i * n + i] * hc[j * n + j]).sqrt();
                assert!(
                    (hf[i * n + j] - hc[i * n + j]).abs() <= 1e-4 * scale,
                    "{mode:?} information ({i}, {j}): {} vs {}",
                    hf[i * n + j],
                    hc[i * n + j]
                );
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Analytic sensitivities (issue #4)
// ---------------------------------------------------------------------------------------------

/// Agreement of one sensitivity array with central differences, per series (one entry of the
/// per-sample block, for one parameter, over all samples with the same number of observations).
#[derive(Debug, Default)]
struct Agreement {
    /// Series whose finite difference is well conditioned (see [`compare_with_central`]).
    checked: usize,
    /// Series that are not identically zero.
    nonzero: usize,
    /// Largest `max_k |analytic − c1| / max_k |c1|` over the checked series.
    worst_relative: f64,
}

/// Compares `analytic` with the central differences `c1` (steps `h_a`) and `c3` (steps `3 h_a`),
/// arrays of per-sample blocks of `block` entries × `nt` parameters, series by series (entry,
/// parameter and `m_k`). A series' difference is well conditioned where `c1` and `c3` agree to
/// 1e-6 of its largest value (the truncation error of `c1` is about an eighth of their
/// difference, and round-off would show as a difference too); there `analytic` must equal `c1`
/// within 1e-5 of it.
fn compare_with_central(
    what: &str,
    analytic: &[f64],
    c1: &[f64],
    c3: &[f64],
    observed: &[usize],
    block: usize,
    nt: usize,
) -> Agreement {
    use std::collections::BTreeMap;
    // (m, entry, parameter) → (max |c1|, max |c1 − c3|, max |analytic − c1|)
    let mut series: BTreeMap<(usize, usize, usize), (f64, f64, f64)> = BTreeMap::new();
    for (k, &m) in observed.iter().enumerate() {
        for e in 0..block {
            for a in 0..nt {
                let i = (k * block + e) * nt + a;
                let s = series.entry((m, e, a)).or_default();
                s.0 = s.0.max(c1[i].abs());
                s.1 = s.1.max((c1[i] - c3[i]).abs());
                s.2 = s.2.max((analytic[i] - c1[i]).abs());
            }
        }
    }
    let mut agr = Agreement::default();
    for ((m, e, a), (scale, fd_diff, err)) in series {
        if scale == 0.0 {
            continue;
        }
        agr.nonzero += 1;
        if fd_diff <= 1e-6 * scale {
            agr.checked += 1;
            let rel = err / scale;
            agr.worst_relative = agr.worst_relative.max(rel);
            assert!(
                rel <= 1e-5,
                "{what} (m = {m}, entry {e}, θ_{a}): analytic differs from the central \
                 difference by {rel:e} of the series' largest value {scale:e}"
            );
        }
    }
    agr
}

/// Sensitivities of `mode` at θ with the engine `sens` (`R_i` relaxed at θ first).
fn collected<M: Model + ?Sized>(
    model: &M,
    setup: &Setup,
    mode: CostMode,
    sens: Sensitivities,
    theta: &[f64],
) -> super::objective::Collected {
    let mut obj = MlObjective::new(model, setup, mode, sens);
    if mode != CostMode::Pem {
        assert!(obj.relax_now(theta));
    }
    obj.sensitivities(theta)
}

/// The exact pass split between two threads gives every sensitivity of one run, to the bit:
/// the innovations' (forward pass) and the smoothed states' (backward pass) of every cost.
#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn the_split_sensitivity_pass_equals_one_run() {
    let case = Case::light(Side::Left, 21);
    let setup = case.setup(&Settings::default());
    let theta = with_noise(&setup, near_truth(&case));
    for mode in [CostMode::Pem, CostMode::Paper] {
        let run = |split_from: usize| {
            let mut obj = MlObjective::new(&SkiEuler, &setup, mode, Sensitivities::Analytic)
                .with_split_from(split_from);
            if mode != CostMode::Pem {
                assert!(obj.relax_now(&theta));
            }
            obj.sensitivities(&theta)
        };
        let (one, split) = (run(usize::MAX), run(2));
        assert!(one.dres.iter().any(|v| *v != 0.0));
        assert!(
            one.dres == split.dres,
            "{mode:?}: residual sensitivities differ"
        );
        assert!(
            one.dcov == split.dcov,
            "{mode:?}: covariance sensitivities differ"
        );
        assert!(one.dxs == split.dxs, "{mode:?}: state sensitivities differ");
    }
}

/// Analytic vs central differences for every residual, innovation-covariance and smoothed-state
/// sensitivity of `mode`; most significant entries must be checked.
fn analytic_matches_central<M: Model + ?Sized>(
    model: &M,
    setup: &Setup,
    theta: &[f64],
    label: &str,
) {
    for mode in [CostMode::Pem, CostMode::Fem, CostMode::Paper] {
        let an = collected(model, setup, mode, Sensitivities::Analytic, theta);
        let fd = |rel_step| Sensitivities::FdCentral { rel_step };
        let c1 = collected(model, setup, mode, fd(1e-4), theta);
        let c3 = collected(model, setup, mode, fd(3e-4), theta);
        let (ny, nx, nt) = (an.ny, an.nx, an.nt);
        let mut arrays = vec![
            ("residual", &an.dres, &c1.dres, &c3.dres, ny),
            ("smoothed state", &an.dxs, &c1.dxs, &c3.dxs, nx),
        ];
        if mode == CostMode::Pem {
            arrays.push((
                "innovation covariance",
                &an.dcov,
                &c1.dcov,
                &c3.dcov,
                ny * ny,
            ));
        }
        for (what, a, x1, x3, block) in arrays {
            let label = format!("{label} {mode:?} {what}");
            let agr = compare_with_central(&label, a, x1, x3, &an.observed, block, nt);
            println!("{label}: {agr:?}");
            assert!(
                2 * agr.checked >= agr.nonzero,
                "{label}: only {} of {} series well conditioned",
                agr.checked,
                agr.nonzero
            );
        }
    }
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn analytic_sensitivities_equal_central_differences_on_both_skis() {
    for (side, seed) in [(Side::Left, 21), (Side::Right, 22)] {
        let case = Case::light(side, seed);
        let setup = case.setup(&Settings::default());
        let theta = with_noise(&setup, near_truth(&case));
        analytic_matches_central(&SkiEuler, &setup, &theta, &format!("{side:?}"));
    }
}

/// The same on a recording with bridged gaps and saturated samples: the extra input variance
/// of their intervals is carried exactly.
#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn analytic_sensitivities_equal_central_differences_across_bridged_gaps() {
    let case = Case::light_flawed(Side::Left, 27);
    let setup = case.setup(&Settings::default());
    let kinds: Vec<UnknownKind> = setup.bridged.iter().map(|r| r.kind).collect();
    assert!(
        kinds.contains(&UnknownKind::Gap) && kinds.contains(&UnknownKind::Saturated),
        "{kinds:?}"
    );
    assert!(setup.noise.base.input_extra_var.iter().any(|v| *v > 0.0));
    let theta = with_noise(&setup, near_truth(&case));
    analytic_matches_central(&SkiEuler, &setup, &theta, "bridged");
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn analytic_sensitivities_of_the_quaternion_model_equal_central_differences() {
    let case = Case::light(Side::Left, 23);
    let model = telemark_models::QuaternionAttitude;
    let setup = prepare(
        &model,
        &case.recording,
        &case.phases,
        &case.hill,
        &case.constants,
        &Settings::default(),
    )
    .unwrap();
    let euler = near_truth(&case);
    let (sr, cr) = (euler[0] / 2.0).sin_cos();
    let (sp, cp) = (euler[1] / 2.0).sin_cos();
    let (sy, cy) = (euler[2] / 2.0).sin_cos();
    let mut theta = vec![
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ];
    theta.extend_from_slice(&euler[3..]);
    let theta = with_noise(&setup, theta);
    analytic_matches_central(&model, &setup, &theta, "quaternion");
}

/// A model whose inputs are sampled as the mean before each sample (`imu_9d`'s gyro) gets exact
/// sensitivities too: the tangent pass holds its inputs over each interval as the smoother does.
#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn analytic_sensitivities_of_a_model_with_held_inputs_equal_central_differences() {
    let model = telemark_models::by_name("imu_9d").expect("compiled in");
    let held = |u: &telemark_models::Variable| u.sampled == telemark_models::Sampled::MeanBefore;
    assert!(model.inputs().iter().all(held));
    let case = Case::light(Side::Left, 5);
    let (_, setup) = without_a_hill(model, &case.recording, &case);
    let sensor_errors = model.nx() + model.np();
    let theta = setup.theta0[..sensor_errors]
        .iter()
        .enumerate()
        .map(|(i, v)| v + 1e-3 * [1.0, -2.0, 1.5][i % 3])
        .collect();
    analytic_matches_central(model, &setup, &with_noise(&setup, theta), "imu_9d");
}

/// The extended models of issue #11 get exact sensitivities with no estimator change.
#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn analytic_sensitivities_of_the_extended_models_equal_central_differences() {
    let mut config = JumpConfig::paper_like(Side::Right, 27).with_extra_errors(true, true);
    config.rate = 50.0;
    config.timeline.carry = 4.0;
    config.timeline.ground_static = 8.0;
    let case = Case::new(&config);
    let setup_of = |model: &dyn Model| {
        prepare(
            model,
            &case.recording,
            &case.phases,
            &case.hill,
            &case.constants,
            &Settings::default(),
        )
        .unwrap()
    };
    let euler = near_truth(&case);
    let acc = telemark_models::SkiEulerAcc;
    let setup = setup_of(&acc);
    let mut theta = euler.clone();
    theta.extend([0.1, -0.2, 0.15]);
    analytic_matches_central(&acc, &setup, &with_noise(&setup, theta), "ski_euler_acc");
    let scale = telemark_models::SkiEulerGyroScale;
    let setup = setup_of(&scale);
    let mut theta = euler[..6].to_vec();
    theta.extend([0.01, -0.02, 0.015]);
    theta.extend_from_slice(&euler[6..]);
    analytic_matches_central(
        &scale,
        &setup,
        &with_noise(&setup, theta),
        "ski_euler_gyro_scale",
    );
}

#[test]
fn analytic_gradient_of_each_cost_equals_central_difference_of_the_cost() {
    let case = Case::light(Side::Right, 24);
    assert_gradient_matches_cost_differences(&case, Sensitivities::Analytic, 2e-5, 1e-8);
    let bridged = Case::light_flawed(Side::Right, 28);
    assert_gradient_matches_cost_differences(&bridged, Sensitivities::Analytic, 2e-5, 1e-8);
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn analytic_estimate_converges_like_central_differences() {
    for (side, seed) in [(Side::Left, 25), (Side::Right, 26)] {
        let case = Case::light(side, seed);
        let run = |sens| {
            case.estimate(&Settings {
                sensitivities: sens,
                ..Settings::default()
            })
        };
        let a = run(Sensitivities::Analytic);
        let c = run(Sensitivities::FdCentral { rel_step: 1e-5 });
        assert!(a.converged && c.converged);
        assert!(
            a.iterations <= c.iterations,
            "{side:?}: analytic {} iterations, central {}",
            a.iterations,
            c.iterations
        );
        for i in 0..a.theta.len() {
            let rel = (a.theta[i] - c.theta[i]).abs() / c.theta[i].abs().max(1e-300);
            let Some(sigma) = c.sigma[i] else {
                assert_eq!(
                    a.theta[i], c.theta[i],
                    "{side:?} {}: at a bound",
                    a.names[i]
                );
                continue;
            };
            assert!(
                rel <= 1e-6 || (a.theta[i] - c.theta[i]).abs() <= 1e-6 * sigma,
                "{side:?} {}: analytic {} vs central {} (σ {sigma})",
                a.names[i],
                a.theta[i],
                c.theta[i]
            );
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Optimisation
// ---------------------------------------------------------------------------------------------

/// Accepted steps strictly decrease the cost, and (for the relaxed modes) re-estimating `R_i`
/// never increases it, so the costs of the accepted points form a decreasing sequence.
fn assert_monotone(r: &MlEstimate) {
    let accepted: Vec<&IterationRecord> = r.log.iter().filter(|l| l.accepted).collect();
    assert!(!accepted.is_empty(), "{}: no accepted step", r.mode.name());
    assert_eq!(accepted.len(), r.iterations);
    let mut last = f64::INFINITY;
    for rec in &accepted {
        assert!(
            rec.cost < rec.cost_before,
            "{}: accepted step raised the cost: {rec:?}",
            r.mode.name()
        );
        assert!(
            rec.cost_before <= last + 1e-9 * last.abs(),
            "{}: cost at an accepted point rose from {last} to {} (relaxation)",
            r.mode.name(),
            rec.cost_before
        );
        last = rec.cost;
    }
    assert!(r.cost <= last + 1e-9 * last.abs());
}

#[test]
fn all_modes_converge_and_accepted_steps_decrease_the_cost() {
    let case = Case::light(Side::Left, 7);
    let truth = case.truth();
    for mode in [CostMode::Pem, CostMode::Fem, CostMode::Paper] {
        let r = case.estimate(&Settings {
            mode,
            ..Settings::default()
        });
        assert!(r.converged, "{mode:?}: {:?} {:?}", r.status, r.warnings);
        assert_eq!(r.mode, mode);
        assert!(
            r.iterations >= 2,
            "{mode:?} must move from the initial guess"
        );
        assert_monotone(&r);
        // Coarse sanity of every mode: magnetometer biases recovered from 0 to within 2 µT.
        for i in 6..9 {
            assert!(
                (r.theta[i] - truth[i]).abs() < 2.0,
                "{mode:?} {}",
                r.names[i]
            );
        }
        assert!(
            r.sigma
                .iter()
                .zip(&r.at_bound)
                .all(|(s, &b)| b || s.is_some_and(|s| s > 0.0))
        );
        assert_eq!(r.states.len(), case.jump.time.len() * 3);
        assert!(
            r.achievable_std
                .iter()
                .zip(&r.state_std)
                .all(|(a, s)| a >= s)
        );
    }
}

#[test]
fn a_bound_inside_the_true_value_stops_the_estimate_and_is_flagged() {
    let case = Case::light(Side::Right, 8);
    let truth = case.truth();
    let i = 6; // mag_bias_x
    let (lo, hi) = if truth[i] > 0.0 {
        (-150.0, truth[i] - 3.0)
    } else {
        (truth[i] + 3.0, 150.0)
    };
    let settings = Settings {
        bounds: vec![("mag_bias_x".into(), lo, hi)],
        ..Settings::default()
    };
    let r = case.estimate(&settings);
    let bound = if truth[i] > 0.0 { hi } else { lo };
    assert_eq!(r.theta[i], bound, "estimate stops exactly at the bound");
    assert!(r.at_bound[i]);
    assert_eq!(r.sigma[i], None);
    assert_eq!(r.at_bound[..12].iter().filter(|b| **b).count(), 1);
    assert!(r.converged, "{:?}", r.status);
    let said = format!(
        "mag_bias_x ended at its {} bound",
        if truth[i] > 0.0 { "upper" } else { "lower" }
    );
    assert!(
        r.warnings
            .iter()
            .any(|w| w.starts_with(&said) && w.contains("has no σ")),
        "{:?}",
        r.warnings
    );
    // Without the bound the estimate lies beyond it.
    let free = case.estimate(&Settings::default());
    assert!(!free.at_bound[i]);
    assert!(!free.warnings.iter().any(|w| w.contains("on its bound")));
    assert!((free.theta[i] - truth[i]).abs() < 1.0);
}

// ---------------------------------------------------------------------------------------------
// Accuracy on simulated paper-like jumps (release)
// ---------------------------------------------------------------------------------------------

/// Hills of different gradients and azimuths.
fn hill(i: u64) -> crate::sim::Hill {
    let (gamma, alpha, azimuth) =
        [(35.0, 11.0, 200.0), (37.0, 10.5, 90.0), (33.0, 11.5, 315.0)][(i % 3) as usize];
    crate::sim::Hill {
        gamma: f64::to_radians(gamma),
        alpha: f64::to_radians(alpha),
        azimuth: f64::to_radians(azimuth),
        ..crate::sim::Hill::default()
    }
}

fn paper_case(side: Side, seed: u64) -> Case {
    let mut c = JumpConfig::paper_like(side, seed);
    c.hill = hill(seed);
    Case::new(&c)
}

/// The paper's table for one estimate: max attitude error (rad), max relative deviation of the
/// gyro biases and of the magnetometer parameters, with the largest Cramér-Rao relative σ of each
/// group (relative to the truth).
struct Table {
    /// Max attitude error from the start to the landing, rad, and the max achievable σ there.
    jump_attitude: f64,
    jump_bound: f64,
    attitude: f64,
    attitude_bound: f64,
    gyro: f64,
    gyro_bound: f64,
    mag: f64,
    mag_bound: f64,
}

fn table(case: &Case, r: &MlEstimate) -> Table {
    let truth = case.truth();
    let rel = |i: usize| ((r.theta[i] - truth[i]) / truth[i]).abs();
    let rel_sigma = |i: usize| r.sigma[i].unwrap() / truth[i].abs();
    let max = |it: &mut dyn Iterator<Item = f64>| it.fold(0.0, f64::max);
    let (_, attitude) = case.attitude_errors(r);
    let landing = case.jump.phases.landing;
    let mut jump_attitude: f64 = 0.0;
    let mut jump_bound: f64 = 0.0;
    for (k, truth) in case.jump.attitude.iter().enumerate() {
        if case.jump.time[k] > landing {
            break;
        }
        for s in 0..3 {
            jump_attitude = jump_attitude.max(wrap_angle(r.state(k)[s] - truth[s]).abs());
            jump_bound = jump_bound.max(r.achievable_std[k * 3 + s]);
        }
    }
    Table {
        jump_attitude,
        jump_bound,
        attitude,
        attitude_bound: max(&mut r.achievable_std.iter().copied()),
        gyro: max(&mut (3..6).map(rel)),
        gyro_bound: max(&mut (3..6).map(rel_sigma)),
        mag: max(&mut (6..12).map(rel)),
        mag_bound: max(&mut (6..12).map(rel_sigma)),
    }
}

/// The achievable limit of one case (issue #3, test 3): the Cramér-Rao σ of θ at the truth
/// (`pem` information) and the achievable attitude σ of the smoother run with the true θ
/// (`P^s_k + J_k Cov(θ) J_kᵀ`), `N × nx`, with the noise of `settings` (estimated noise at its
/// true σ).
/// The one pass that gives the Cramér-Rao bounds and the trajectory (what `finish` uses) gives
/// what the information of an evaluation and a separate trajectory pass give.
#[test]
fn bounds_and_trajectory_in_one_pass_equal_them_in_two() {
    let case = Case::light(Side::Right, 4);
    let setup = case.setup(&Settings::default());
    let theta = case.truth_with_noise(&setup);
    let settings = CramerRaoSettings::default();
    let two = limit_at(&SkiEuler, &setup, &theta, &settings).expect("regular information");
    let mut obj = MlObjective::new(&SkiEuler, &setup, CostMode::Pem, Sensitivities::Analytic);
    let pass = obj
        .bounds_and_trajectory(&theta, &setup.bounds, &settings, None, Vec::new())
        .expect("the smoother runs");
    let (cr, one) = (pass.cramer_rao, pass.trajectory);
    let cr = cr.expect("regular information");
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * a.abs().max(b.abs());
    assert_eq!(cr.sigma.len(), theta.len());
    for (a, b) in cr.sigma.iter().zip(&two.cramer_rao.sigma) {
        match (a, b) {
            (Some(a), Some(b)) => assert!(close(*a, *b), "{a} vs {b}"),
            (a, b) => assert_eq!(a, b, "σ given by one and not the other"),
        }
    }
    assert!(cr.sigma.iter().filter(|s| s.is_some()).count() >= 12);
    for (a, b) in one
        .achievable_std
        .iter()
        .zip(&two.achievable_std)
        .chain(one.output_std.iter().zip(&two.output_std))
    {
        assert!(close(*a, *b), "{a} vs {b}");
    }
}

fn limit(case: &Case, settings: &Settings) -> (Vec<f64>, Vec<f64>) {
    let setup = case.setup(settings);
    let truth = case.truth_with_noise(&setup);
    let l = limit_at(&SkiEuler, &setup, &truth, &CramerRaoSettings::default())
        .expect("information at the truth is regular");
    let sigma = l
        .cramer_rao
        .sigma
        .iter()
        .map(|s| s.unwrap_or(f64::NAN))
        .collect();
    (sigma, l.achievable_std)
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn paper_like_jumps_are_estimated_to_the_achievable_limit() {
    // The paper's noise reproduces the estimator before noise identification; estimated noise
    // must stay as good.
    for noise in [NoiseSettings::paper(), NoiseSettings::default()] {
        paper_like_jumps_at_the_limit(&Settings {
            noise,
            ..Settings::default()
        });
    }
}

fn paper_like_jumps_at_the_limit(settings: &Settings) {
    let mut worst_z: f64 = 0.0;
    let mut worst_z_truth: f64 = 0.0;
    let mut worst_ratio: f64 = 0.0;
    let mut worst_ratio_truth: f64 = 0.0;
    let mut jumps = 0;
    // Paper figures (gyro bias within 1 %, magnetometer parameters within 5.21 %) per parameter:
    // [reachable by the bound (3.5 σ_rel below the figure), met].
    let mut paper = [[0usize; 2]; 2];
    println!(
        "noise {}: jump | it | max att err ° up to landing (max achievable σ °) | whole recording | gyro bias max rel dev % (max CR rel σ %) | mag max rel dev % (max CR rel σ %)",
        settings.noise.mode.name()
    );
    for seed in 1..=6 {
        for side in [Side::Left, Side::Right] {
            let case = paper_case(side, seed);
            let r = case.estimate(settings);
            assert!(r.converged, "seed {seed} {side:?}: {:?}", r.status);
            // Each ν_kᵀ S_k⁻¹ ν_k is χ² with m_k degrees of freedom at a fit that explains the data.
            assert!(
                (0.8..1.25).contains(&r.innovation_consistency()),
                "seed {seed} {side:?}: innovation consistency {}",
                r.innovation_consistency()
            );
            let truth = case.truth();
            let (sigma_truth, achievable_truth) = limit(&case, settings);
            for i in 3..12 {
                let err = r.theta[i] - truth[i];
                let z = err / r.sigma[i].unwrap();
                let z_truth = err / sigma_truth[i];
                worst_z = worst_z.max(z.abs());
                worst_z_truth = worst_z_truth.max(z_truth.abs());
                assert!(
                    z.abs() <= 3.5 && z_truth.abs() <= 3.5,
                    "seed {seed} {side:?} {}: {} vs truth {} (σ {:?}, at the truth {})",
                    r.names[i],
                    r.theta[i],
                    truth[i],
                    r.sigma[i],
                    sigma_truth[i]
                );
                let (group, figure) = if i < 6 { (0, 0.01) } else { (1, 0.0521) };
                if 3.5 * sigma_truth[i] / truth[i].abs() < figure {
                    paper[group][0] += 1;
                    assert!((err / truth[i]).abs() < figure, "{}", r.names[i]);
                    paper[group][1] += 1;
                }
            }
            let (ratio, _) = case.attitude_errors(&r);
            let mut ratio_truth: f64 = 0.0;
            for (k, att) in case.jump.attitude.iter().enumerate() {
                for s in 0..3 {
                    let err = wrap_angle(r.state(k)[s] - att[s]).abs();
                    ratio_truth = ratio_truth.max(err / achievable_truth[k * 3 + s]);
                }
            }
            worst_ratio = worst_ratio.max(ratio);
            worst_ratio_truth = worst_ratio_truth.max(ratio_truth);
            assert!(
                ratio <= 4.0 && ratio_truth <= 4.0,
                "seed {seed} {side:?}: attitude error {ratio} × achievable σ ({ratio_truth} at the truth)"
            );
            let t = table(&case, &r);
            println!(
                "{seed} {side:?} | {} | {:.2} ({:.2}) | {:.2} ({:.2}) | {:.2} ({:.2}) | {:.2} ({:.2})",
                r.iterations,
                t.jump_attitude.to_degrees(),
                t.jump_bound.to_degrees(),
                t.attitude.to_degrees(),
                t.attitude_bound.to_degrees(),
                100.0 * t.gyro,
                100.0 * t.gyro_bound,
                100.0 * t.mag,
                100.0 * t.mag_bound
            );
            if 4.0 * t.jump_bound < 1f64.to_radians() {
                assert!(
                    t.jump_attitude < 1f64.to_radians(),
                    "attitude error below 1°"
                );
            }
            jumps += 1;
        }
    }
    println!(
        "worst |z| {worst_z:.2} (σ at the truth: {worst_z_truth:.2}), worst attitude error / \
         achievable σ {worst_ratio:.2} (at the truth: {worst_ratio_truth:.2})"
    );
    println!(
        "paper figures reachable by the bound and met: gyro biases {}/{} of {}, magnetometer {}/{} of {}",
        paper[0][1],
        paper[0][0],
        3 * jumps,
        paper[1][1],
        paper[1][0],
        6 * jumps
    );
    assert!(jumps >= 10);
}

/// Normalised errors `(θ̂ − θ)/σ` of every θ entry over seeds.
fn normalised_errors(
    mode: CostMode,
    noise: &NoiseSettings,
    seeds: std::ops::Range<u64>,
) -> (Vec<Vec<f64>>, Vec<MlEstimate>, Vec<Case>) {
    let mut z = vec![Vec::new(); 12];
    let mut results = Vec::new();
    let mut cases = Vec::new();
    for seed in seeds {
        let side = if seed % 2 == 0 {
            Side::Left
        } else {
            Side::Right
        };
        let case = paper_case(side, seed);
        let r = case.estimate(&Settings {
            mode,
            noise: noise.clone(),
            ..Settings::default()
        });
        let truth = case.truth();
        for i in 0..12 {
            z[i].push((r.theta[i] - truth[i]) / r.sigma[i].unwrap_or(f64::NAN));
        }
        results.push(r);
        cases.push(case);
    }
    (z, results, cases)
}

fn mean_square(v: &[f64]) -> f64 {
    v.iter().map(|z| z * z).sum::<f64>() / v.len() as f64
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn monte_carlo_normalised_errors_have_unit_mean_square() {
    for noise in [NoiseSettings::paper(), NoiseSettings::default()] {
        let (z, results, _) = normalised_errors(CostMode::Pem, &noise, 100..120);
        assert!(results.iter().all(|r| r.converged));
        let names = &results[0].names;
        let ms: Vec<f64> = z.iter().map(|v| mean_square(v)).collect();
        println!("noise {}:", noise.mode.name());
        for (name, m) in names.iter().zip(&ms) {
            println!("{name:14} mean square of (θ̂ − θ)/σ over 20 seeds: {m:.2}");
        }
        for (name, m) in names.iter().zip(&ms) {
            assert!((0.5..=2.0).contains(m), "{name}: mean square {m}");
        }
    }
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn cost_mode_comparison() {
    println!(
        "mode | converged | mean it | max att err ° | max gyro rel dev % | max mag rel dev % | MS z sensors (max over params)"
    );
    // The costs with the noise estimated (fem and paper keep its initial guess: they cannot
    // identify it), and pem with the paper's noise as before noise identification.
    let runs = [
        (CostMode::Pem, NoiseSettings::default()),
        (CostMode::Pem, NoiseSettings::paper()),
        (CostMode::Fem, NoiseSettings::default()),
        (CostMode::Paper, NoiseSettings::default()),
    ];
    for (mode, noise) in runs {
        let (z, results, cases) = normalised_errors(mode, &noise, 200..205);
        let tables: Vec<Table> = cases
            .iter()
            .zip(&results)
            .map(|(c, r)| table(c, r))
            .collect();
        let max = |f: &dyn Fn(&Table) -> f64| tables.iter().map(f).fold(0.0, f64::max);
        let ms: Vec<f64> = z[3..].iter().map(|v| mean_square(v)).collect();
        let ms_all = ms.iter().sum::<f64>() / ms.len() as f64;
        println!(
            "{} ({} noise) | {}/{} | {:.1} | {:.2} | {:.2} | {:.2} | {:.2} ({:.2})",
            mode.name(),
            noise.mode.name(),
            results.iter().filter(|r| r.converged).count(),
            results.len(),
            results.iter().map(|r| r.iterations as f64).sum::<f64>() / results.len() as f64,
            max(&|t| t.attitude).to_degrees(),
            100.0 * max(&|t| t.gyro),
            100.0 * max(&|t| t.mag),
            ms_all,
            ms.iter().copied().fold(0.0, f64::max),
        );
        for (r, seed) in results.iter().zip(200..) {
            if !r.converged {
                println!(
                    "{} seed {seed}: {:?} after {} iterations, cost {}",
                    mode.name(),
                    r.status,
                    r.iterations,
                    r.cost
                );
            }
        }
        // The paper's own cost may stall; the two likelihoods must converge.
        if mode != CostMode::Paper {
            assert!(results.iter().all(|r| r.converged), "{mode:?}");
        }
    }
}

/// Timing and agreement of the two finite-difference schemes on full-length jumps (a report, not
/// an assertion: `cargo test --release -p telemark-estimator sensitivity_schemes -- --ignored
/// --nocapture`).
#[test]
#[ignore = "report"]
fn sensitivity_schemes() {
    for seed in [1, 2] {
        let case = paper_case(Side::Left, seed);
        let mut results = Vec::new();
        for sens in [
            Sensitivities::FdCentral { rel_step: 1e-4 },
            Sensitivities::FdForward { rel_step: 1e-6 },
        ] {
            let t = std::time::Instant::now();
            let r = case.estimate(&Settings {
                sensitivities: sens,
                ..Settings::default()
            });
            println!(
                "seed {seed} {sens:?}: {:.2} s, {} iterations, {} evaluations, cost {:.6}",
                t.elapsed().as_secs_f64(),
                r.iterations,
                r.evaluations,
                r.cost
            );
            results.push(r);
        }
        let max_dz = (0..12)
            .map(|i| {
                ((results[0].theta[i] - results[1].theta[i]) / results[0].sigma[i].unwrap()).abs()
            })
            .fold(0.0, f64::max);
        let max_dsigma = (0..12)
            .map(|i| (results[0].sigma[i].unwrap() / results[1].sigma[i].unwrap() - 1.0).abs())
            .fold(0.0, f64::max);
        println!("seed {seed}: max |Δθ̂|/σ {max_dz:.2e}, max relative Δσ {max_dsigma:.2e}");
    }
}

/// With the pseudo attitude only from the simulator's physical in-run start (2 s in, after the
/// skis rested in the track), the recording does not start on the in-run: the initial attitude
/// starts at 0 (35° off in pitch) and is still recovered.
#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn recording_starting_before_the_inrun_is_estimated_from_a_zero_attitude() {
    for seed in [1, 2, 3] {
        let case = paper_case(Side::Left, seed);
        let mut phases = case.phases.clone();
        phases.inrun_start = case.jump.phases.inrun_start;
        assert!(phases.inrun_start > 1.0);
        let r = estimate(
            &SkiEuler,
            &case.recording,
            &phases,
            &case.hill,
            &case.constants,
            &Settings::default(),
        )
        .unwrap();
        assert_eq!(&r.theta0[..3], &[0.0; 3]);
        assert!(r.converged, "seed {seed}: {:?}", r.status);
        let truth = case.truth();
        for i in 0..12 {
            let z = (r.theta[i] - truth[i]) / r.sigma[i].unwrap();
            assert!(z.abs() <= 3.5, "seed {seed} {}: z = {z}", r.names[i]);
        }
        let (ratio, _) = case.attitude_errors(&r);
        assert!(ratio <= 4.0, "seed {seed}: {ratio}");
    }
}

/// Effect of the pseudo-attitude σ on accuracy and honesty (a report:
/// `cargo test --release -p telemark-estimator pseudo_std_report -- --ignored --nocapture`).
#[test]
#[ignore = "report"]
fn pseudo_std_report() {
    for deg in [0.25, 1.0, 3.0] {
        let settings = Settings {
            noise: NoiseSettings {
                mode: NoiseMode::Fixed,
                pseudo_std: PerClass::uniform(f64::to_radians(deg)),
                ..NoiseSettings::default()
            },
            ..Settings::default()
        };
        let mut z = vec![Vec::new(); 12];
        let mut jump_err: f64 = 0.0;
        let mut gyro: f64 = 0.0;
        for seed in 100..110u64 {
            let side = if seed.is_multiple_of(2) {
                Side::Left
            } else {
                Side::Right
            };
            let case = paper_case(side, seed);
            let r = case.estimate(&settings);
            let truth = case.truth();
            for i in 0..12 {
                z[i].push((r.theta[i] - truth[i]) / r.sigma[i].unwrap_or(f64::NAN));
            }
            let t = table(&case, &r);
            jump_err = jump_err.max(t.jump_attitude);
            gyro = gyro.max(t.gyro);
        }
        let ms: Vec<String> = z.iter().map(|v| format!("{:.2}", mean_square(v))).collect();
        println!(
            "pseudo σ {deg}°: max att err to landing {:.2}°, max gyro rel dev {:.2} %, MS z {ms:?}",
            jump_err.to_degrees(),
            100.0 * gyro
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Magnetometer calibration guess
// ---------------------------------------------------------------------------------------------

/// The ellipsoid fit finds the ski model's magnetometer from its derivatives and, on paper-like
/// jumps (both skis), gives a starting point whose cost is a small fraction of that of the
/// definition's zero biases and scale errors (the sensor errors drawn are 20-30 µT and 5-10 %);
/// readings of a sensor that never turns give no usable guess. The guess is rough: the ski's z axis
/// (through the sole) turns least, so its bias and scale are the least determined.
#[test]
fn magnetometer_guess_from_an_ellipsoid_fit_starts_near_the_optimum() {
    use super::calibration::{ellipsoid_guess, find_vector_sensor};
    for (side, seed) in [(Side::Left, 41), (Side::Right, 42), (Side::Left, 43)] {
        let case = paper_case(side, seed);
        let setup = case.setup(&Settings::default());
        let sensor = find_vector_sensor(&SkiEuler, &[0.0; 3], &[0.0; 9], &setup.constants)
            .expect("the ski model has a magnetometer");
        assert_eq!(sensor.outputs, [3, 4, 5]);
        assert_eq!((sensor.bias, sensor.scale), ([3, 4, 5], [6, 7, 8]));
        let field: f64 = setup.constants.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!((sensor.radius - field).abs() < 1e-9 * field);
        let (bias, scale) = ellipsoid_guess(&sensor, &setup.measurements, |_, _| true).unwrap();
        let e = &case.jump.errors;
        let mut ellipsoid = setup.theta0.clone();
        for a in 0..3 {
            assert!(
                (bias[a] - e.mag_bias[a]).abs() < 0.5 * e.mag_bias[a].abs(),
                "{side:?} {seed}: bias {a} {} vs {}",
                bias[a],
                e.mag_bias[a]
            );
            ellipsoid[6 + a] = bias[a];
            ellipsoid[9 + a] = scale[a];
        }
        let mut zeroed = setup.theta0.clone();
        zeroed[6..12].fill(0.0);
        let mut cost = CostFunction::new(&SkiEuler, &setup, CostMode::Pem, Sensitivities::Analytic);
        let (guessed, fitted, plain) = (
            cost.evaluate(&ellipsoid, false).cost,
            cost.evaluate(&setup.theta0, false).cost,
            cost.evaluate(&zeroed, false).cost,
        );
        let optimum = case.estimate(&Settings::default()).cost;
        println!(
            "{side:?} {seed}: cost at the ellipsoid's guess {guessed:.0}, at the initial guess \
             {fitted:.0}, at zero {plain:.0}, optimum {optimum:.0}"
        );
        assert!(
            guessed - optimum < 0.1 * (plain - optimum),
            "{side:?} {seed}: cost at the guess {guessed}, at zero {plain}, optimum {optimum}"
        );
        // The initial guess is this one or a nearer one (`dead_reckoned_start`).
        assert!(fitted <= guessed, "{side:?} {seed}: {fitted} vs {guessed}");
    }
    // A sensor that never turns: every reading the same up to 1 µT of white noise.
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    let case = Case::light(Side::Left, 44);
    let setup = case.setup(&Settings::default());
    let sensor = find_vector_sensor(&SkiEuler, &[0.0; 3], &[0.0; 9], &setup.constants).unwrap();
    let mut rng = rand::rngs::StdRng::seed_from_u64(44);
    let noise = Normal::new(0.0, 1.0).unwrap();
    let mut still = crate::smoother::Measurements::new(2000, 6);
    for k in 0..2000 {
        for (i, v) in [20.0, 1.0, 44.0].into_iter().enumerate() {
            still.set(k, 3 + i, v + noise.sample(&mut rng));
        }
    }
    // The noise ball is itself a small sphere, which the scale-factor bounds rule out.
    let b = &setup.bounds;
    let within = |j: usize, v: f64| v >= b.lower[3 + j] && v <= b.upper[3 + j];
    let fit = ellipsoid_guess(&sensor, &still, within);
    assert!(fit.is_err(), "{fit:?}");
}

/// On the bench's jump (`benches/estimate.rs`) the ellipsoid's guess of the axis through the
/// sole, which a jump turns least about, lies far from the estimate, and the calibration on the
/// attitude without the magnetometer near it: that is the start (`dead_reckoned_start`), and
/// the fit takes fewer steps. A guess the user gives for any of the six keeps the ellipsoid's.
#[test]
fn a_jump_starts_from_the_magnetometer_calibrated_on_the_attitude_without_it() {
    use super::calibration::{ellipsoid_guess, find_vector_sensor};
    let mut config = JumpConfig::paper_like(Side::Left, 3);
    config.timeline.ground_static = 15.0;
    let case = Case::new(&config);
    let setup = case.setup(&Settings::default());
    let sensor = find_vector_sensor(&SkiEuler, &[0.0; 3], &[0.0; 9], &setup.constants).unwrap();
    let (bias, scale) = ellipsoid_guess(&sensor, &setup.measurements, |_, _| true).unwrap();
    let est = case.estimate(&Settings::default());
    let off = |i: usize, v: f64| (v - est.theta[i]).abs() / est.sigma[i].unwrap();
    for a in 0..3 {
        let (ellipsoid, start) = (
            off(6 + a, bias[a]).max(off(9 + a, scale[a])),
            off(6 + a, setup.theta0[6 + a]).max(off(9 + a, setup.theta0[9 + a])),
        );
        println!("axis {a}: the ellipsoid's guess {ellipsoid:.0} σ off, the start {start:.0} σ");
        assert!(start < ellipsoid, "axis {a}: {start} σ vs {ellipsoid} σ");
    }
    let z = (off(8, bias[2]), off(8, setup.theta0[8]));
    assert!(z.1 < 0.25 * z.0, "z bias {} σ vs {} σ", z.1, z.0);
    println!("{} iterations", est.iterations);
    assert!(est.iterations <= 4, "{} iterations", est.iterations);
    let settings = Settings {
        initial: vec![("mag_scale_z".into(), 0.0)],
        ..Settings::default()
    };
    let given = case.setup(&settings);
    assert_eq!(&given.theta0[6..9], &bias);
    assert_eq!(&given.theta0[9..11], &scale[..2]);
    assert_eq!(given.theta0[11], 0.0);
}

/// A provisional end (`lm::Settings::provisional_end`) that the final pass does not confirm is
/// fitted on from there: a candidate moved 2 σ off its end in the z axis' magnetometer bias,
/// still marked provisional, ends where the estimate from the start does.
#[test]
fn a_provisional_end_the_final_pass_does_not_confirm_is_fitted_on() {
    let case = Case::light(Side::Left, 5);
    let setup = case.setup(&Settings::default());
    let settings = fit::fit_settings(&setup, &Settings::default());
    let reference = run(&SkiEuler, &setup, &settings).unwrap();
    let none = vec![false; setup.time.len()];
    let label = "the initial guess".to_owned();
    let mut moved =
        fit::robust_fit(&SkiEuler, &setup, (&setup.theta0, &none), &settings, label).unwrap();
    let i = setup.index("mag_bias_z").unwrap();
    moved.fit.theta[i] += 2.0 * reference.sigma[i].unwrap();
    (moved.fit.gradient, moved.fit.information) = (None, None);
    moved.fit.provisional = true;
    let iterations = moved.fit.iterations;
    let est = fit::finish(&SkiEuler, &setup, moved, Vec::new(), Vec::new(), &settings).unwrap();
    assert!(est.converged, "{:?}", est.warnings);
    assert!(est.iterations > iterations, "{} iterations", est.iterations);
    for (j, name) in setup.names.iter().enumerate() {
        let Some(sigma) = reference.sigma[j] else {
            continue;
        };
        let off = (est.theta[j] - reference.theta[j]).abs() / sigma;
        assert!(off < 0.2, "{name}: {off:.3} σ from the estimate");
    }
}

#[test]
fn a_gyro_axis_noisier_than_the_others_is_reported() {
    use rand::{Rng, SeedableRng, rngs::StdRng};
    use rand_distr::StandardNormal;
    let mut case = Case::light(Side::Left, 9);
    let mut rng = StdRng::seed_from_u64(9);
    let noisier: Vec<f64> = case
        .recording
        .channel("gyro_x")
        .unwrap()
        .iter()
        .map(|v| v + 0.15 * rng.sample::<f64, _>(StandardNormal))
        .collect();
    case.recording = case.recording.clone().with_channel("gyro_x", noisier);
    let setup = case.setup(&Settings::default());
    let note = setup
        .warnings
        .iter()
        .find(|w| w.contains("white noise of the gyro axes differs"))
        .expect("a note on the noisier axis");
    assert!(
        note.contains("noise class `still`") || note.contains("noise class `ground`"),
        "{note}"
    );
    assert!(note.contains("gyro_x 0.15"), "{note}");
    // Without the extra noise, no note.
    let plain = Case::light(Side::Left, 9).setup(&Settings::default());
    assert!(!plain.warnings.iter().any(|w| w.contains("differs")));
}

#[test]
fn output_sigma_is_the_state_sigma_for_an_angle_output() {
    let case = Case::light(Side::Left, 11);
    let r = case.estimate(&Settings::default());
    for k in (0..r.time.len()).step_by(37) {
        for s in 0..3 {
            let (a, b) = (r.output_std[k * r.ny + s], r.achievable_std[k * r.nx + s]);
            assert!(
                (a - b).abs() <= 1e-9 * b,
                "sample {k} state {s}: {a} vs {b}"
            );
            assert_eq!(r.output(k)[s], r.state(k)[s]);
        }
    }
}

/// The quaternion model from its pseudo-attitude start: the same attitude as the Euler model,
/// with a σ of its angle outputs close to the Euler model's.
#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn the_quaternion_model_estimates_the_same_attitude() {
    let case = paper_case(Side::Left, 2);
    let euler = case.estimate(&Settings::default());
    let q = estimate(
        &telemark_models::QuaternionAttitude,
        &case.recording,
        &case.phases,
        &case.hill,
        &case.constants,
        &Settings::default(),
    )
    .unwrap();
    assert!(q.converged, "{} {:?}", q.status, q.warnings);
    let (mut worst_diff, mut worst_ratio): (f64, f64) = (0.0, 1.0);
    for k in 0..q.time.len() {
        for s in 0..3 {
            let d = wrap_angle(q.output(k)[s] - euler.state(k)[s]).abs();
            worst_diff = worst_diff.max(d / euler.achievable_std[k * 3 + s]);
            let ratio = q.output_std[k * q.ny + s] / euler.achievable_std[k * 3 + s];
            if (ratio - 1.0).abs() > (worst_ratio - 1.0).abs() {
                worst_ratio = ratio;
            }
        }
    }
    println!("quaternion vs Euler: attitude within {worst_diff:.3} σ, σ ratio {worst_ratio:.3}");
    assert!(worst_diff < 0.5, "{worst_diff}");
    assert!((worst_ratio - 1.0).abs() < 0.25, "{worst_ratio}");
}

#[test]
fn a_smoother_failure_is_told_once_in_an_error_chain() {
    let e = EstimateError::from(crate::smoother::SmootherError::NotPositiveDefinite {
        what: "predicted covariance",
        k: 7,
        t: 0.07,
    });
    let shown = e.to_string();
    assert_eq!(
        shown,
        "smoother failed at the initial guess: predicted covariance not positive definite at \
         sample 7 (t = 0.07 s)"
    );
    assert!(std::error::Error::source(&e).is_none(), "{shown} twice");
}

/// The magnetometer's innovation along its predicted reading (the σ correction's floor for κ)
/// on white readings at the true θ: standard normal and uncorrelated, so its mean square is
/// about 1 and its κ about 1; with the magnetometer's σ taken twice the truth, a quarter
/// (the normalisation is by the predicted variance along the reading); none for the gyro's
/// noise, an input's.
#[test]
fn the_innovation_along_a_white_reading_is_standard_normal_and_uncorrelated() {
    let case = Case::light(Side::Right, 4);
    let setup = case.setup(&Settings::default());
    let theta = case.truth_with_noise(&setup);
    let mut doubled = theta.clone();
    for (a, p) in setup.noise.parameters.iter().enumerate() {
        if p.name.starts_with("mag") {
            doubled[setup.noise.first + a] += 2f64.ln();
        }
    }
    let mut obj = MlObjective::new(&SkiEuler, &setup, CostMode::Pem, Sensitivities::Analytic);
    for (theta, expected) in [(&theta, 0.9..1.1), (&doubled, 0.22..0.28)] {
        let series = obj.along_reading_series(theta).expect("the filter runs");
        let mut magnetometer = 0;
        for (p, s) in setup.noise.parameters.iter().zip(&series) {
            match (p.name.starts_with("mag"), s) {
                (true, Some(s)) => {
                    magnetometer += 1;
                    let mean_square = s.iter().map(|v| v * v).sum::<f64>() / s.len() as f64;
                    let kappa = super::correlation::integrated_autocorrelation(s);
                    assert!(s.len() > 1000, "{}: {} values", p.name, s.len());
                    assert!(expected.contains(&mean_square), "{}: {mean_square}", p.name);
                    assert!(kappa < 1.3, "{}: κ {kappa}", p.name);
                }
                (false, None) => {}
                (_, s) => panic!(
                    "{}: along-reading series {:?}",
                    p.name,
                    s.as_ref().map(Vec::len)
                ),
            }
        }
        assert_eq!(magnetometer, 3, "one series per magnetometer axis");
    }
}
