//! Initial guess of a vector sensor's biases and scale-factor errors (the magnetometer) from
//! the readings alone, by fitting an axis-aligned ellipsoid to them.
//!
//! A calibrated reading of a constant reference vector lies on a sphere whatever the attitude;
//! with bias `b` and scale-factor error `s` per axis it lies on the ellipsoid
//! `Σ_i ((z_i − b_i) / (1 + s_i))² = r²`. Written as `Σ_i α_i z_i² + δ_i z_i = 1` this is linear
//! in `(α, δ)`, so one least-squares solve over all samples gives `b_i = −δ_i / (2 α_i)` and,
//! with `G = 1 + Σ_i α_i b_i²`, `1 + s_i = sqrt(G / (α_i r²))`. Without it the optimiser starts
//! from zero bias and scale and the first steps cross a cost surface tens of µT wide, where it
//! can settle in a local minimum; with it, it starts next to the answer. The guess is used only
//! when the fit is well conditioned (the ski turned enough during the recording) and lands
//! inside the parameters' bounds.
//!
//! Which outputs and parameters form such a sensor is read off the model's derivatives, not its
//! names: a bias parameter `b` of output `i` has `∂g/∂b = e_i`, a scale parameter `s` has
//! `∂g/∂s = e_i (g_i − b) / (1 + s)`, and the three outputs' calibrated value
//! `h = (g − b) / (1 + s)` has the same norm `r` at every state.

use nalgebra::{Matrix6, Vector6};
use telemark_models::{Model, Point};

use super::objective::MlObjective;
use super::{CostMode, Sensitivities, Setup};
use crate::lm::Objective;
use crate::smoother::Measurements;

/// The outputs of a three-axis sensor of a constant reference vector and their calibration
/// parameters (indices into the model's parameters).
#[derive(Debug, Clone, PartialEq)]
pub(super) struct VectorSensor {
    pub outputs: [usize; 3],
    pub bias: [usize; 3],
    pub scale: [usize; 3],
    /// Norm of the reference vector in the output's unit.
    pub radius: f64,
}

/// Largest standard error of a fitted bias, as a fraction of the reference vector's norm (5 µT
/// of a 48 µT field), and of a fitted scale-factor error, for the fit to be used: well inside
/// the tens of µT and percent of an uncalibrated sensor that the definition's zero guess is off
/// by, and a fit less certain than that is left out rather than trusted.
const MAX_BIAS_ERROR: f64 = 0.1;
const MAX_SCALE_ERROR: f64 = 0.05;

/// The model's vector sensor, if it has exactly one (see the module docs).
pub(super) fn find_vector_sensor<M: Model + ?Sized>(
    model: &M,
    u: &[f64],
    p: &[f64],
    c: &[f64],
) -> Option<VectorSensor> {
    let (nx, np, ny) = (model.nx(), model.np(), model.ny());
    let points: [Vec<f64>; 2] = [
        (0..nx).map(|i| 0.3 - 0.17 * i as f64).collect(),
        (0..nx).map(|i| -0.5 + 0.23 * i as f64).collect(),
    ];
    let mut g = [vec![0.0; ny], vec![0.0; ny]];
    let mut dgdp = [vec![0.0; ny * np], vec![0.0; ny * np]];
    for (k, x) in points.iter().enumerate() {
        let at = Point { x, u, p, c };
        model.g(&at, &mut g[k]);
        model.dgdp(&at, &mut dgdp[k]);
    }
    // Column j of ∂g/∂p at point k: its single non-zero row, if it has exactly one.
    let single_row = |k: usize, j: usize| -> Option<usize> {
        let rows: Vec<usize> = (0..ny).filter(|&i| dgdp[k][i * np + j] != 0.0).collect();
        (rows.len() == 1).then(|| rows[0])
    };
    let mut bias = vec![None; ny];
    for j in 0..np {
        if let (Some(i), Some(i2)) = (single_row(0, j), single_row(1, j))
            && i == i2
            && (0..2).all(|k| dgdp[k][i * np + j] == 1.0)
        {
            bias[i] = Some(j);
        }
    }
    let mut scale = vec![None; ny];
    for j in 0..np {
        if let (Some(i), Some(i2)) = (single_row(0, j), single_row(1, j))
            && i == i2
            && let Some(b) = bias[i]
        {
            let fits = (0..2).all(|k| {
                let h = (g[k][i] - p[b]) / (1.0 + p[j]);
                (dgdp[k][i * np + j] - h).abs() <= 1e-12 * h.abs().max(1e-300)
            });
            if fits && bias[i] != Some(j) {
                scale[i] = Some(j);
            }
        }
    }
    let outputs: Vec<usize> = (0..ny)
        .filter(|&i| bias[i].is_some() && scale[i].is_some())
        .collect();
    if outputs.len() != 3 {
        return None;
    }
    let outputs = [outputs[0], outputs[1], outputs[2]];
    let norm = |k: usize| {
        outputs
            .iter()
            .map(|&i| {
                let h = (g[k][i] - p[bias[i].unwrap()]) / (1.0 + p[scale[i].unwrap()]);
                h * h
            })
            .sum::<f64>()
            .sqrt()
    };
    let (r0, r1) = (norm(0), norm(1));
    if !(r0 > 0.0 && (r0 - r1).abs() <= 1e-9 * r0) {
        return None;
    }
    Some(VectorSensor {
        outputs,
        bias: outputs.map(|i| bias[i].unwrap()),
        scale: outputs.map(|i| scale[i].unwrap()),
        radius: r0,
    })
}

/// Biases and scale-factor errors of `sensor` from its readings in `z`, or why there is no
/// trustworthy guess. `within(parameter, value)` says whether a value lies in its bounds.
pub(super) fn ellipsoid_guess(
    sensor: &VectorSensor,
    z: &Measurements,
    within: impl Fn(usize, f64) -> bool,
) -> Result<([f64; 3], [f64; 3]), String> {
    let mut normal = Matrix6::<f64>::zeros();
    let mut rhs = Vector6::<f64>::zeros();
    let mut count = 0usize;
    // Centre and scale the readings so that the normal equations are well conditioned.
    let mut mean = [0.0; 3];
    for k in 0..z.len() {
        if let Some(v) = reading(sensor, z, k) {
            for a in 0..3 {
                mean[a] += v[a];
            }
            count += 1;
        }
    }
    if count < 100 {
        return Err(format!("only {count} complete readings"));
    }
    let mean = mean.map(|m| m / count as f64);
    let unit = sensor.radius;
    for k in 0..z.len() {
        if let Some(v) = reading(sensor, z, k) {
            let w = [0, 1, 2].map(|a| (v[a] - mean[a]) / unit);
            let row = Vector6::new(w[0] * w[0], w[1] * w[1], w[2] * w[2], w[0], w[1], w[2]);
            normal += row * row.transpose();
            rhs += row;
        }
    }
    let chol = normal
        .cholesky()
        .ok_or("the readings do not span the ellipsoid: the sensor did not turn enough")?;
    let sol = chol.solve(&rhs);
    // Standard errors of the fit from its residuals: Cov = σ² (AᵀA)⁻¹.
    let mut sse = 0.0;
    for k in 0..z.len() {
        if let Some(v) = reading(sensor, z, k) {
            let w = [0, 1, 2].map(|a| (v[a] - mean[a]) / unit);
            let row = Vector6::new(w[0] * w[0], w[1] * w[1], w[2] * w[2], w[0], w[1], w[2]);
            sse += (row.dot(&sol) - 1.0).powi(2);
        }
    }
    let cov = chol.inverse() * (sse / (count - 6) as f64);
    let (alpha, delta) = ([sol[0], sol[1], sol[2]], [sol[3], sol[4], sol[5]]);
    if alpha.iter().any(|a| a.is_nan() || *a <= 0.0) {
        return Err("the readings do not lie on an ellipsoid".into());
    }
    let centre = [0, 1, 2].map(|a| -delta[a] / (2.0 * alpha[a]));
    let g = 1.0
        + (0..3)
            .map(|a| alpha[a] * centre[a] * centre[a])
            .sum::<f64>();
    let mut bias = [0.0; 3];
    let mut scale = [0.0; 3];
    for a in 0..3 {
        // In the scaled units the reference vector's norm is 1.
        bias[a] = mean[a] + unit * centre[a];
        scale[a] = (g / alpha[a]).sqrt() - 1.0;
        // First-order standard errors of centre and scale from those of α_a and δ_a.
        let (va, vd, cad) = (cov[(a, a)], cov[(a + 3, a + 3)], cov[(a, a + 3)]);
        let (dc_da, dc_dd) = (
            delta[a] / (2.0 * alpha[a] * alpha[a]),
            -1.0 / (2.0 * alpha[a]),
        );
        let sigma_bias =
            unit * (dc_da * dc_da * va + dc_dd * dc_dd * vd + 2.0 * dc_da * dc_dd * cad).sqrt();
        let sigma_scale = 0.5 * (1.0 + scale[a]) * va.sqrt() / alpha[a];
        if !(sigma_bias <= MAX_BIAS_ERROR * unit && sigma_scale <= MAX_SCALE_ERROR) {
            return Err(format!(
                "axis {a} poorly determined (σ {sigma_bias:.2} in bias, {sigma_scale:.3} in \
                 scale): the sensor did not turn enough"
            ));
        }
        if !(within(sensor.bias[a], bias[a]) && within(sensor.scale[a], scale[a])) {
            return Err(format!(
                "fitted bias {:.3} or scale-factor error {:.4} of axis {a} outside its bounds",
                bias[a], scale[a]
            ));
        }
    }
    Ok((bias, scale))
}

/// The sensor's three readings at sample `k`, if all are measured.
fn reading(sensor: &VectorSensor, z: &Measurements, k: usize) -> Option<[f64; 3]> {
    let v = sensor.outputs.map(|i| z.get(k, i));
    Some([v[0]?, v[1]?, v[2]?])
}

/// Biases and scale-factor errors of `sensor` given the attitude without it: the smoother run
/// at `theta` (θ in full) on `setup` without the sensor's readings follows the gyro from the
/// initial attitude, held by the pseudo attitude on the in-run, and each axis' readings then
/// are a line in its calibrated value, `z_i = (1 + s_i) h_i(x^s_k) + b_i`: one weighted least-
/// squares solve per axis, each sample weighted by `1 / (R_i + H_i P^s_k H_iᵀ)`, so that the
/// attitude's drift after take-off counts for what it is worth. This needs no turning of the
/// sensor beyond what the recording has, which is why it is the first restart when the
/// ellipsoid fit was refused.
pub(super) fn dead_reckoned_guess<M: Model + ?Sized>(
    model: &M,
    setup: &Setup,
    theta: &[f64],
    sensor: &VectorSensor,
    within: impl Fn(usize, f64) -> bool,
) -> Result<([f64; 3], [f64; 3]), String> {
    let (nx, nu, np, ny) = (model.nx(), model.nu(), model.np(), model.ny());
    let mut z = setup.measurements.clone();
    for k in 0..z.len() {
        for &i in &sensor.outputs {
            z.unset(k, i);
        }
    }
    let noise = setup.noise.noise_at(theta);
    let p = &theta[nx..nx + np];
    let problem = crate::smoother::Problem {
        t: &setup.time,
        u: &setup.inputs,
        z: &z,
        x0: &theta[..nx],
        p,
        c: &setup.constants,
        noise: &noise,
        noise_directions: None,
    };
    let mut smoother = crate::smoother::Smoother::new();
    let est = smoother
        .run(model, &problem)
        .map_err(|e| format!("the smoother without the sensor failed: {e}"))?;
    // Per axis the normal equations of (1 + s, b).
    let mut normal = [[0.0f64; 3]; 3];
    let mut rhs = [[0.0f64; 2]; 3];
    let (mut g, mut dgdx) = (vec![0.0; ny], vec![0.0; ny * nx]);
    let (mut hp, mut ps) = (vec![0.0; nx], vec![0.0; nx * nx]);
    for k in 0..setup.time.len() {
        let Some(v) = reading(sensor, &setup.measurements, k) else {
            continue;
        };
        let at = Point {
            x: est.x_smoothed(k),
            u: &setup.inputs[k * nu..(k + 1) * nu],
            p,
            c: &setup.constants,
        };
        model.g(&at, &mut g);
        model.dgdx(&at, &mut dgdx);
        est.p_smoothed(k, &mut ps);
        let class = noise.class_of(k);
        for a in 0..3 {
            let i = sensor.outputs[a];
            let h = (g[i] - p[sensor.bias[a]]) / (1.0 + p[sensor.scale[a]]);
            let row = &dgdx[i * nx..(i + 1) * nx];
            for (c, out) in hp.iter_mut().enumerate() {
                *out = (0..nx).map(|r| ps[c * nx + r] * row[r]).sum();
            }
            let var = noise.output_std[class * ny + i].powi(2)
                + row.iter().zip(&hp).map(|(a, b)| a * b).sum::<f64>();
            let w = 1.0 / var;
            if !(w.is_finite() && h.is_finite()) {
                continue;
            }
            let n = &mut normal[a];
            n[0] += w * h * h;
            n[1] += w * h;
            n[2] += w;
            rhs[a][0] += w * h * v[a];
            rhs[a][1] += w * v[a];
        }
    }
    let mut bias = [0.0; 3];
    let mut scale = [0.0; 3];
    for a in 0..3 {
        let [shh, sh, s1] = normal[a];
        let det = shh * s1 - sh * sh;
        if det.is_nan() || det <= 1e-12 * shh * s1 {
            return Err(format!(
                "axis {a}: its calibrated value did not vary enough to tell bias from scale"
            ));
        }
        let gain = (rhs[a][0] * s1 - rhs[a][1] * sh) / det;
        bias[a] = (shh * rhs[a][1] - sh * rhs[a][0]) / det;
        scale[a] = gain - 1.0;
        if !(within(sensor.bias[a], bias[a]) && within(sensor.scale[a], scale[a])) {
            return Err(format!(
                "fitted bias {:.3} or scale-factor error {:.4} of axis {a} outside its bounds",
                bias[a], scale[a]
            ));
        }
    }
    Ok((bias, scale))
}

/// Biases of `sensor` from its readings alone with the scale-factor errors taken as zero: the
/// centre of the sphere of the reference vector's known norm through them (least squares in
/// `| |z − b| − r |`, Gauss-Newton from the mean reading). Three unknowns instead of the
/// ellipsoid's six, so it needs less turning; the scale factors are left to the fit.
pub(super) fn sphere_guess(
    sensor: &VectorSensor,
    z: &Measurements,
    within: impl Fn(usize, f64) -> bool,
) -> Result<[f64; 3], String> {
    let readings: Vec<[f64; 3]> = (0..z.len()).filter_map(|k| reading(sensor, z, k)).collect();
    if readings.len() < 100 {
        return Err(format!("only {} complete readings", readings.len()));
    }
    let r = sensor.radius;
    // Start from the algebraic sphere (any radius), `2 z·b − c = |z|²`, linear in (b, c);
    // from zero bias if the readings do not determine it.
    let mut normal4 = nalgebra::Matrix4::<f64>::zeros();
    let mut rhs4 = nalgebra::Vector4::<f64>::zeros();
    for v in &readings {
        let row = nalgebra::Vector4::new(2.0 * v[0], 2.0 * v[1], 2.0 * v[2], -1.0);
        normal4 += row * row.transpose();
        rhs4 += row * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    }
    let mut b = normal4
        .cholesky()
        .map(|c| c.solve(&rhs4))
        .filter(|s| s.iter().all(|v| v.is_finite()))
        .map_or([0.0; 3], |s| [s[0], s[1], s[2]]);
    for _ in 0..50 {
        let mut normal = nalgebra::Matrix3::<f64>::zeros();
        let mut rhs = nalgebra::Vector3::<f64>::zeros();
        for v in &readings {
            let d = nalgebra::Vector3::new(v[0] - b[0], v[1] - b[1], v[2] - b[2]);
            let norm = d.norm();
            if norm == 0.0 {
                continue;
            }
            // Residual |z − b| − r, its gradient −d/|d|.
            let jac = -d / norm;
            normal += jac * jac.transpose();
            rhs -= jac * (norm - r);
        }
        let step = normal
            .cholesky()
            .ok_or("the readings do not determine a centre")?
            .solve(&rhs);
        for a in 0..3 {
            b[a] += step[a];
        }
        if step.norm() < 1e-9 * r {
            break;
        }
    }
    if !(0..3).all(|a| b[a].is_finite() && within(sensor.bias[a], b[a])) {
        return Err("the fitted centre lies outside the biases' bounds".into());
    }
    Ok(b)
}

/// `setup`'s initial guess with its magnetometer calibrated on the attitude without it
/// ([`dead_reckoned_guess`]), if that start has the lower exact negative log-likelihood, and
/// `None` if it has not, cannot be made, or the user gave any of the sensor's six guesses
/// (`user_guess(name)`).
///
/// The ellipsoid fit ([`ellipsoid_guess`]) determines an axis only as far as the sensor turned
/// about the others, and a jump turns the ski mostly about y: on the bench's jump
/// (`benches/estimate.rs`) its z bias was 27 µT from the estimate, and the fit spent five
/// steps (each a sensitivity pass) walking along that valley. The dead-reckoned calibration
/// needs no turning, since the in-run's pseudo attitude holds the attitude it reads the field
/// along; the fit from it took two. Which start is nearer is decided by the cost (two smoother
/// runs besides the one the calibration takes), not assumed: a recording whose gyro drifts
/// far from the initial attitude keeps the ellipsoid's.
pub(super) fn dead_reckoned_start<M: Model + ?Sized>(
    model: &M,
    setup: &Setup,
    user_guess: impl Fn(&str) -> bool,
) -> Option<Vec<f64>> {
    let (nx, nu, np) = (model.nx(), model.nu(), model.np());
    let theta0 = &setup.theta0;
    let sensor = find_vector_sensor(
        model,
        &setup.inputs[..nu],
        &theta0[nx..nx + np],
        &setup.constants,
    )?;
    let parameters = || sensor.bias.iter().chain(&sensor.scale).map(|&j| nx + j);
    if parameters().any(|i| user_guess(&setup.names[i])) {
        return None;
    }
    let (lower, upper) = (&setup.bounds.lower, &setup.bounds.upper);
    let within = |j: usize, v: f64| v >= lower[nx + j] && v <= upper[nx + j];
    let (bias, scale) = dead_reckoned_guess(model, setup, theta0, &sensor, within).ok()?;
    let mut start = theta0.clone();
    for a in 0..3 {
        start[nx + sensor.bias[a]] = bias[a];
        start[nx + sensor.scale[a]] = scale[a];
    }
    let mut objective = MlObjective::new(model, setup, CostMode::Pem, Sensitivities::Analytic);
    let mut cost = |theta: &[f64]| {
        let Ok(e) = objective.evaluate(theta, false);
        e.cost
    };
    let (before, after) = (cost(theta0), cost(&start));
    (after < before || (before.is_nan() && after.is_finite())).then_some(start)
}
