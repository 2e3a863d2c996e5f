//! Initial states of a model whose states are not Euler angles (a quaternion, say) from the
//! pseudo attitude. The states whose angle outputs (`roll`, `pitch`, `yaw`) are all zero are
//! found by Gauss-Newton on those outputs; the model's own kinematics then turn them by the
//! z-y-x rotation (yaw, then pitch, then roll about the body axes), so that the result is a
//! state the dynamics could reach (a unit quaternion, where Gauss-Newton alone would stop at
//! any quaternion with the right angles, whatever its norm).

use nalgebra::{DMatrix, DVector};
use telemark_models::{Model, Point};

use crate::smoother::{stage_input, wrap_angle};

/// Gauss-Newton steps before giving up.
const MAX_STEPS: usize = 50;
/// Largest residual, rad, of an accepted solution.
const TOLERANCE: f64 = 1e-10;
/// RK4 steps of each of the three rotations.
const ROTATION_STEPS: usize = 200;

/// The model's state with the angle outputs `targets` (`(output index, value)`, the values
/// z-y-x Euler angles in the order roll, pitch, yaw by name), or `None` if the model's angle
/// outputs cannot be brought to zero or its inputs are not three body rates `*_x`, `*_y`,
/// `*_z` in rad/s. `p`, `c` are the parameters (without input biases) and constants.
pub(super) fn states_with_outputs<M: Model + ?Sized>(
    model: &M,
    targets: &[(usize, f64)],
    p: &[f64],
    c: &[f64],
) -> Option<Vec<f64>> {
    let identity = identity_state(model, targets, p, c)?;
    let angle = |name: &str| {
        targets
            .iter()
            .find(|&&(i, _)| model.outputs()[i].name == name)
            .map_or(0.0, |&(_, v)| v)
    };
    turned(
        model,
        &identity,
        [angle("roll"), angle("pitch"), angle("yaw")],
        p,
        c,
    )
}

/// The state whose angle outputs `targets` (their indices; the values are ignored) are all
/// zero, or `None` (see [`states_with_outputs`]).
fn identity_state<M: Model + ?Sized>(
    model: &M,
    targets: &[(usize, f64)],
    p: &[f64],
    c: &[f64],
) -> Option<Vec<f64>> {
    body_rate_inputs(model)?;
    let zero: Vec<(usize, f64)> = targets.iter().map(|&(i, _)| (i, 0.0)).collect();
    solve(model, &zero, &vec![0.0; model.nu()], p, c)
}

/// `identity` turned by the model's own kinematics through z-y-x angles `[roll, pitch, yaw]`:
/// yaw about the body z axis, then pitch about y, then roll about x.
fn turned<M: Model + ?Sized>(
    model: &M,
    identity: &[f64],
    [roll, pitch, yaw]: [f64; 3],
    p: &[f64],
    c: &[f64],
) -> Option<Vec<f64>> {
    let rates = body_rate_inputs(model)?;
    let mut x = identity.to_vec();
    let mut u = vec![0.0; model.nu()];
    for (axis, value) in [(2, yaw), (1, pitch), (0, roll)] {
        u.fill(0.0);
        u[rates[axis]] = value;
        rotate(model, &mut x, &u, p, c);
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// Degrees of the coarse search of [`states_at_rest`]: every z-y-x attitude on this grid.
const COARSE_STEP_DEG: f64 = 30.0;
/// Finest step of its refinement, rad.
const FINE_STEP: f64 = 1e-5;

/// The state whose outputs best match `mean` (the measured outputs' means over a rest window,
/// `None` where an output is not measured there), each residual in units of `scale`, or `None`
/// if the model has no angle outputs or nothing is measured. Without a pseudo attitude (a
/// recording without a hill) this is the attitude the accelerometer's gravity and the
/// magnetometer's field give, whatever the sensors: every z-y-x attitude on a
/// [`COARSE_STEP_DEG`] grid is tried (turned into the model's states as in
/// [`states_with_outputs`]), and the best is refined by coordinate search with halving steps.
pub(super) fn states_at_rest<M: Model + ?Sized>(
    model: &M,
    mean: &[Option<f64>],
    scale: &[f64],
    p: &[f64],
    c: &[f64],
) -> Option<Vec<f64>> {
    let angle = |name: &str| model.outputs().iter().position(|o| o.name == name);
    let angles = [angle("roll")?, angle("pitch")?, angle("yaw")?];
    if mean.iter().all(Option::is_none) {
        return None;
    }
    let u = vec![0.0; model.nu()];
    let mut g = vec![0.0; model.ny()];
    // Found once: every candidate is this state turned.
    let angle_targets: Vec<(usize, f64)> = angles.iter().map(|&i| (i, 0.0)).collect();
    let identity = identity_state(model, &angle_targets, p, c)?;
    let mut misfit = |e: &[f64; 3]| -> Option<(f64, Vec<f64>)> {
        let x = turned(model, &identity, *e, p, c)?;
        model.g(&Point { x: &x, u: &u, p, c }, &mut g);
        let cost = mean
            .iter()
            .zip(scale)
            .zip(&g)
            .filter_map(|((m, s), gi)| m.map(|m| ((gi - m) / s).powi(2)))
            .sum::<f64>();
        cost.is_finite().then_some((cost, x))
    };
    let step = COARSE_STEP_DEG.to_radians();
    let n = (std::f64::consts::PI / step).round() as i32;
    let mut best: Option<(f64, [f64; 3], Vec<f64>)> = None;
    for i in -n..n {
        for j in -n / 2..=n / 2 {
            for k in -n..n {
                let e = [i as f64 * step, j as f64 * step, k as f64 * step];
                if let Some((cost, x)) = misfit(&e)
                    && best.as_ref().is_none_or(|b| cost < b.0)
                {
                    best = Some((cost, e, x));
                }
            }
        }
    }
    let (mut cost, mut e, mut x) = best?;
    let mut h = step / 2.0;
    while h > FINE_STEP {
        let mut improved = false;
        for axis in 0..3 {
            for sign in [1.0, -1.0] {
                let mut trial = e;
                trial[axis] += sign * h;
                if let Some((c_trial, x_trial)) = misfit(&trial)
                    && c_trial < cost
                {
                    (cost, e, x) = (c_trial, trial, x_trial);
                    improved = true;
                }
            }
        }
        if !improved {
            h /= 2.0;
        }
    }
    Some(x)
}

/// `rest`, the state at the last of `time`'s samples, carried back to the first by the model's
/// own kinematics driven by the recorded `inputs` (row-major, `nu` per sample), or `None` if the
/// model has no angle outputs or its integration leaves the finite numbers.
///
/// A body-rate model turns any start by the same body-fixed rotation `ΔR` over an interval:
/// `R(t) = R(t0) ΔR(t)`. So the model is integrated forward (where a quaternion's norm
/// correction is stable; backward it is not) from the identity to find `ΔR`, and the start is
/// `R(t0) = R(t) ΔRᵀ`, turned into states as in [`states_with_outputs`]. `p_turn` are the
/// parameters for that turn, without input biases; `p` those of the motion, with them.
pub(super) fn carried_back<M: Model + ?Sized>(
    model: &M,
    rest: &[f64],
    (time, inputs): (&[f64], &[f64]),
    (p, p_turn): (&[f64], &[f64]),
    c: &[f64],
) -> Option<Vec<f64>> {
    let angle = |name: &str| model.outputs().iter().position(|o| o.name == name);
    let angles = [angle("roll")?, angle("pitch")?, angle("yaw")?];
    let targets: Vec<(usize, f64)> = angles.iter().map(|&i| (i, 0.0)).collect();
    let identity = identity_state(model, &targets, p_turn, c)?;
    let (nx, nu) = (model.nx(), model.nu());
    let mut x = identity.clone();
    let mut rk4 = Rk4Step::new(nx, nu);
    for k in 0..time.len().saturating_sub(1) {
        let (u0, u1) = (
            &inputs[k * nu..(k + 1) * nu],
            &inputs[(k + 1) * nu..(k + 2) * nu],
        );
        rk4.advance(model, &mut x, (u0, u1), time[k + 1] - time[k], (p, c));
        if !x.iter().all(|v| v.is_finite()) {
            return None;
        }
    }
    let mut g = vec![0.0; model.ny()];
    let mut rotation_of = |state: &[f64]| {
        model.g(
            &Point {
                x: state,
                u: &vec![0.0; nu],
                p,
                c,
            },
            &mut g,
        );
        body_to_reference(angles.map(|i| g[i]))
    };
    let (turn, at_rest) = (rotation_of(&x), rotation_of(rest));
    let start = at_rest * turn.transpose();
    turned(model, &identity, euler_of(&start), p_turn, c)
}

/// The body-to-reference rotation of z-y-x Euler angles `[roll, pitch, yaw]`.
fn body_to_reference([roll, pitch, yaw]: [f64; 3]) -> nalgebra::Matrix3<f64> {
    let rz = nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::z_axis(), yaw);
    let ry = nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::y_axis(), pitch);
    let rx = nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::x_axis(), roll);
    (rz * ry * rx).into_inner()
}

/// The z-y-x Euler angles `[roll, pitch, yaw]` of a body-to-reference rotation.
fn euler_of(r: &nalgebra::Matrix3<f64>) -> [f64; 3] {
    [
        r[(2, 1)].atan2(r[(2, 2)]),
        (-r[(2, 0)]).clamp(-1.0, 1.0).asin(),
        r[(1, 0)].atan2(r[(0, 0)]),
    ]
}

/// The inputs that are the body rates about x, y and z.
fn body_rate_inputs<M: Model + ?Sized>(model: &M) -> Option<[usize; 3]> {
    let find = |suffix: &str| {
        model
            .inputs()
            .iter()
            .position(|v| v.unit == "rad/s" && v.name.ends_with(suffix))
    };
    Some([find("_x")?, find("_y")?, find("_z")?])
}

/// Integrates `x' = f(x, u)` over one second (RK4): with `u` a rate, a rotation by it.
fn rotate<M: Model + ?Sized>(model: &M, x: &mut [f64], u: &[f64], p: &[f64], c: &[f64]) {
    let h = 1.0 / ROTATION_STEPS as f64;
    let mut rk4 = Rk4Step::new(x.len(), u.len());
    for _ in 0..ROTATION_STEPS {
        rk4.advance(model, x, (u, u), h, (p, c));
    }
}

/// RK4 steps of `x' = f(x, u)`, the input over each step as the smoother's (linear, or held if
/// sampled as the mean before), with their buffers.
struct Rk4Step {
    k: [Vec<f64>; 4],
    xs: Vec<f64>,
    us: Vec<f64>,
}

impl Rk4Step {
    fn new(nx: usize, nu: usize) -> Self {
        Self {
            k: std::array::from_fn(|_| vec![0.0; nx]),
            xs: vec![0.0; nx],
            us: vec![0.0; nu],
        }
    }

    /// Advances `x` over `h` with the input going from `u0` to `u1`.
    fn advance<M: Model + ?Sized>(
        &mut self,
        model: &M,
        x: &mut [f64],
        (u0, u1): (&[f64], &[f64]),
        h: f64,
        (p, c): (&[f64], &[f64]),
    ) {
        let Self { k, xs, us } = self;
        for (stage, a) in [0.0, 0.5, 0.5, 1.0].into_iter().enumerate() {
            if stage == 0 {
                xs.copy_from_slice(x);
            } else {
                for ((s, xi), d) in xs.iter_mut().zip(x.iter()).zip(&k[stage - 1]) {
                    *s = xi + a * h * d;
                }
            }
            for (j, u) in us.iter_mut().enumerate() {
                *u = stage_input(u0[j], u1[j], stage, model.inputs()[j].sampled);
            }
            model.f(&Point { x: xs, u: us, p, c }, &mut k[stage]);
        }
        for (i, xi) in x.iter_mut().enumerate() {
            *xi += h / 6.0 * (k[0][i] + 2.0 * k[1][i] + 2.0 * k[2][i] + k[3][i]);
        }
    }
}

/// States `x` with `g_i(x) = value` for every `(i, value)` of `targets` (angle outputs,
/// residuals wrapped), by Gauss-Newton with minimum-norm steps from the first of the starts
/// 0, e_1, …, e_nx that converges (a unit quaternion needs a non-zero start).
fn solve<M: Model + ?Sized>(
    model: &M,
    targets: &[(usize, f64)],
    u: &[f64],
    p: &[f64],
    c: &[f64],
) -> Option<Vec<f64>> {
    let (nx, ny) = (model.nx(), model.ny());
    let mut g = vec![0.0; ny];
    let mut dgdx = vec![0.0; ny * nx];
    let residual = |x: &[f64], g: &mut [f64]| -> DVector<f64> {
        model.g(&Point { x, u, p, c }, g);
        DVector::from_iterator(
            targets.len(),
            targets.iter().map(|&(i, v)| wrap_angle(v - g[i])),
        )
    };
    let starts = (0..=nx).map(|s| {
        let mut x = vec![0.0; nx];
        if s > 0 {
            x[s - 1] = 1.0;
        }
        x
    });
    for mut x in starts {
        for _ in 0..MAX_STEPS {
            let r = residual(&x, &mut g);
            if !r.iter().all(|v| v.is_finite()) {
                break;
            }
            model.dgdx(&Point { x: &x, u, p, c }, &mut dgdx);
            let j = DMatrix::from_fn(targets.len(), nx, |row, col| {
                dgdx[targets[row].0 * nx + col]
            });
            // An SVD of non-finite entries does not terminate.
            if !j.iter().all(|v| v.is_finite()) {
                break;
            }
            if r.amax() <= TOLERANCE {
                // A solution where the angles do not move with the state (the zero
                // quaternion) is degenerate.
                let sv = j.singular_values();
                if sv.min() > 1e-6 * sv.max() {
                    return Some(x);
                }
                break;
            }
            let Ok(step) = j.pseudo_inverse(1e-12) else {
                break;
            };
            let dx = step * r;
            if !dx.iter().all(|v| v.is_finite()) {
                break;
            }
            for (xi, d) in x.iter_mut().zip(dx.iter()) {
                *xi += d;
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use telemark_models::QuaternionAttitude;

    #[test]
    fn the_attitude_at_rest_is_found_from_gravity_and_the_field() {
        // Independent reference: outputs made from a known attitude; the search must return a
        // state with the same outputs (the attitude is unique: gravity and a dipping field are
        // not parallel), far from any grid point.
        let m = telemark_models::by_name("imu_9d").expect("compiled in");
        let p: Vec<f64> = m.parameters().iter().map(|p| p.initial).collect();
        let c: Vec<f64> = m.constants().iter().map(|c| c.default).collect();
        let angles = [2.1, -0.37, -1.9];
        let targets: Vec<(usize, f64)> = ["roll", "pitch", "yaw"]
            .iter()
            .zip(angles)
            .map(|(n, a)| (m.outputs().iter().position(|o| o.name == *n).unwrap(), a))
            .collect();
        let x = states_with_outputs(m, &targets, &p, &c).expect("a state");
        let mut g = vec![0.0; m.ny()];
        let u = [0.0; 3];
        m.g(
            &Point {
                x: &x,
                u: &u,
                p: &p,
                c: &c,
            },
            &mut g,
        );
        // Only the sensors are "measured"; the angles are what is sought.
        let mean: Vec<Option<f64>> = m
            .outputs()
            .iter()
            .zip(&g)
            .map(|(o, v)| (!["roll", "pitch", "yaw"].contains(&o.name)).then_some(*v))
            .collect();
        let scale: Vec<f64> = m.outputs().iter().map(|_| 0.05).collect();
        let found = states_at_rest(m, &mean, &scale, &p, &c).expect("found");
        let mut h = vec![0.0; m.ny()];
        m.g(
            &Point {
                x: &found,
                u: &u,
                p: &p,
                c: &c,
            },
            &mut h,
        );
        // An initial guess for Levenberg-Marquardt: the coordinate search ends within a few
        // 1e-4 rad where the valley of the misfit runs diagonally; a grid point is 0.26 rad away.
        for &(i, a) in &targets {
            assert!(wrap_angle(h[i] - a).abs() < 1e-3, "{} vs {a}", h[i]);
        }
    }

    /// The outputs `roll`, `pitch`, `yaw` of state `x`.
    fn angles_of(m: &dyn Model, x: &[f64], p: &[f64], c: &[f64]) -> [f64; 3] {
        let mut g = vec![0.0; m.ny()];
        let u = vec![0.0; m.nu()];
        m.g(&Point { x, u: &u, p, c }, &mut g);
        ["roll", "pitch", "yaw"].map(|n| g[m.outputs().iter().position(|o| o.name == n).unwrap()])
    }

    #[test]
    fn the_attitude_at_a_later_rest_is_carried_back_to_the_start() {
        // Independent reference: a constant body rate ω for T turns the start R0 into
        // R0 exp([ω]× T) (Rodrigues); the gyro reads ω plus a bias the model subtracts.
        let m = telemark_models::by_name("imu_9d").expect("compiled in");
        let c: Vec<f64> = m.constants().iter().map(|c| c.default).collect();
        let mut p: Vec<f64> = m.parameters().iter().map(|p| p.initial).collect();
        let p_turn = p.clone();
        let (w, bias) = ([0.5, -0.8, 1.1], [0.01, -0.02, 0.005]);
        for (axis, b) in ["x", "y", "z"].iter().zip(bias) {
            let name = format!("gyro_bias_{axis}");
            p[m.parameters().iter().position(|q| q.name == name).unwrap()] = b;
        }
        let (rate, seconds) = (100.0, 3.0);
        let time: Vec<f64> = (0..=(rate * seconds) as usize)
            .map(|k| k as f64 / rate)
            .collect();
        let inputs: Vec<f64> = time
            .iter()
            .flat_map(|_| (0..3).map(|i| w[i] + bias[i]))
            .collect();
        let start = [0.4, -0.3, 2.0];
        let turn = nalgebra::Rotation3::new(nalgebra::Vector3::from(w) * seconds);
        let end = body_to_reference(start) * turn.into_inner();
        let targets: Vec<(usize, f64)> = ["roll", "pitch", "yaw"]
            .iter()
            .zip(euler_of(&end))
            .map(|(n, a)| (m.outputs().iter().position(|o| o.name == *n).unwrap(), a))
            .collect();
        let rest = states_with_outputs(m, &targets, &p_turn, &c).expect("the end state");
        let back =
            carried_back(m, &rest, (&time, &inputs), (&p, &p_turn), &c).expect("carried back");
        let found = angles_of(m, &back, &p, &c);
        for (a, b) in found.iter().zip(start) {
            assert!(
                wrap_angle(a - b).abs() < 1e-6,
                "{found:?} against {start:?}"
            );
        }
        // Without the bias the model would subtract, the start would be off by |b| T ≈ 4°.
        let unbiased =
            carried_back(m, &rest, (&time, &inputs), (&p_turn, &p_turn), &c).expect("carried back");
        let off = angles_of(m, &unbiased, &p, &c);
        assert!(
            off.iter()
                .zip(start)
                .any(|(a, b)| wrap_angle(a - b).abs() > 0.02)
        );
    }

    #[test]
    fn a_quaternion_is_found_for_the_ramps_attitude() {
        let m = QuaternionAttitude;
        let p: Vec<f64> = m.parameters().iter().map(|p| p.initial).collect();
        let c: Vec<f64> = m.constants().iter().map(|c| c.default).collect();
        let gamma = 35f64.to_radians();
        let targets = [(0, 0.0), (1, -gamma), (2, 0.0)];
        let q = states_with_outputs(&m, &targets, &p, &c).expect("a solution");
        // The closed form: a pitch rotation by −γ, q = (cos(−γ/2), 0, sin(−γ/2), 0).
        let expected = [(-gamma / 2.0).cos(), 0.0, (-gamma / 2.0).sin(), 0.0];
        for (a, b) in q.iter().zip(expected) {
            assert!((a - b).abs() < 1e-9, "{q:?}");
        }
        // And a general attitude: its outputs are the angles.
        let angles = [0.3, -0.4, 1.2];
        let targets = [(0, angles[0]), (1, angles[1]), (2, angles[2])];
        let q = states_with_outputs(&m, &targets, &p, &c).expect("a solution");
        let mut g = vec![0.0; m.ny()];
        m.g(
            &Point {
                x: &q,
                u: &[0.0; 3],
                p: &p,
                c: &c,
            },
            &mut g,
        );
        for (i, a) in angles.iter().enumerate() {
            assert!((g[i] - a).abs() < 1e-9, "{g:?}");
        }
        let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!((norm - 1.0).abs() < 1e-9, "{norm}");
    }
}
