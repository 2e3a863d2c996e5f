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
