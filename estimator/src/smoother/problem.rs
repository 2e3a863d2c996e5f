//! What one smoother run is given (the measurements, the noise settings, the [`Problem`] that
//! gathers them with the inputs and parameters) and the checks that they fit the model before a
//! run starts, so that the passes can index without checking.

use telemark_models::Model;

use super::{MAX_OUTPUTS, SmootherError};

/// Measurements of a recording: per sample a bit set of observed outputs (bit `i` = output `i`
/// of the model) and an `N × ny` row-major array of values. Unobserved values are `NaN`.
#[derive(Debug, Clone, PartialEq)]
pub struct Measurements {
    ny: usize,
    pub(super) mask: Vec<u64>,
    values: Vec<f64>,
}

impl Measurements {
    /// `len` samples of `ny` outputs, none observed. Panics if `ny > MAX_OUTPUTS`.
    pub fn new(len: usize, ny: usize) -> Self {
        assert!(
            ny <= MAX_OUTPUTS,
            "at most {MAX_OUTPUTS} outputs are supported"
        );
        Self {
            ny,
            mask: vec![0; len],
            values: vec![f64::NAN; len * ny],
        }
    }

    pub fn len(&self) -> usize {
        self.mask.len()
    }

    pub fn is_empty(&self) -> bool {
        self.mask.is_empty()
    }

    pub fn ny(&self) -> usize {
        self.ny
    }

    /// Marks output `i` observed at sample `k` with `value`.
    pub fn set(&mut self, k: usize, i: usize, value: f64) {
        assert!(i < self.ny);
        self.mask[k] |= 1 << i;
        self.values[k * self.ny + i] = value;
    }

    /// Marks output `i` unobserved at sample `k`.
    pub fn unset(&mut self, k: usize, i: usize) {
        assert!(i < self.ny);
        self.mask[k] &= !(1 << i);
        self.values[k * self.ny + i] = f64::NAN;
    }

    /// Observed outputs at sample `k`.
    pub fn mask(&self, k: usize) -> u64 {
        self.mask[k]
    }

    /// The value of output `i` at sample `k`, if observed.
    pub fn get(&self, k: usize, i: usize) -> Option<f64> {
        (self.mask[k] >> i & 1 == 1).then(|| self.values[k * self.ny + i])
    }

    /// All `ny` values at sample `k` (`NaN` where unobserved).
    pub fn values(&self, k: usize) -> &[f64] {
        &self.values[k * self.ny..(k + 1) * self.ny]
    }
}

/// Noise and prior-uncertainty settings of the smoother.
///
/// The input and output noise may differ between *noise classes* (parts of a recording such as
/// the in-run or the flight, where vibration differs): sample `k` belongs to class
/// `class[k]`, whose row of `input_std` drives the process noise of the interval `k → k+1` and
/// whose row of `output_std` is the measurement noise of sample `k`.
#[derive(Debug, Clone, PartialEq)]
pub struct Noise {
    /// Diagonal of the initial covariance `P_{0|-1}` (variances), `nx` entries.
    pub p0_diag: Vec<f64>,
    /// Noise class of every sample (`N` entries, each below the number of classes); empty puts
    /// every sample in class 0.
    pub class: Vec<u8>,
    /// Standard deviation `σ_u` of the white noise on each input per sample, `classes × nu`
    /// (row-major); `Q_k = Γ_k diag(σ_u²) Γ_kᵀ` with the row of sample `k`'s class.
    pub input_std: Vec<f64>,
    /// Standard deviation `σ_y` of the measurement noise of each output, `classes × ny`;
    /// `R_k = diag(σ_y²)` with the row of sample `k`'s class.
    pub output_std: Vec<f64>,
    /// Extra variance of each input's noise on each interval, `N × nu` (row `k` is the interval
    /// `k → k+1`), added to `σ_u²` of its class: what is not known about an input that was not
    /// measured there (a bridged gap, a saturated sample; see `estimate::bridge`). It does not
    /// depend on θ. Empty: none.
    pub input_extra_var: Vec<f64>,
}

impl Noise {
    /// One noise class for the whole recording.
    pub fn uniform(p0_diag: Vec<f64>, input_std: Vec<f64>, output_std: Vec<f64>) -> Self {
        Self {
            p0_diag,
            class: Vec::new(),
            input_std,
            output_std,
            input_extra_var: Vec::new(),
        }
    }

    /// The class of sample `k`.
    pub fn class_of(&self, k: usize) -> usize {
        self.class.get(k).map_or(0, |&c| c as usize)
    }

    /// The input noise variances of the interval `k → k+1` into `out` (`nu`): `var_u` (the
    /// squared `input_std` of every class) of the interval's class plus its extra variance.
    pub(crate) fn interval_input_var(&self, var_u: &[f64], k: usize, out: &mut [f64]) {
        let nu = out.len();
        let class = self.class_of(k);
        out.copy_from_slice(&var_u[class * nu..(class + 1) * nu]);
        if let Some(extra) = self.input_extra_var.get(k * nu..(k + 1) * nu) {
            for (v, e) in out.iter_mut().zip(extra) {
                *v += e;
            }
        }
    }
}

/// Which θ entries are noise parameters `η = ln σ` (issue #10): for every class and input, and
/// every class and output, the index of the `η` that sets its σ, or `None` where the σ of
/// [`Noise`] is fixed. The tangent-linear smoother differentiates along these directions, which
/// follow the `nx + np` directions of the initial states and the model parameters.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct NoiseDirections {
    /// Number of noise parameters.
    pub count: usize,
    /// `classes × nu`.
    pub input: Vec<Option<usize>>,
    /// `classes × ny`.
    pub output: Vec<Option<usize>>,
}

/// Everything one smoother run needs. Slices are row-major and sample-major.
#[derive(Debug, Clone, Copy)]
pub struct Problem<'a> {
    /// Sample times in seconds, strictly increasing, `N` entries.
    pub t: &'a [f64],
    /// Inputs, `N × nu`.
    pub u: &'a [f64],
    /// Measurements, `N` samples of `ny` outputs.
    pub z: &'a Measurements,
    /// Prior mean of the state at `t_0`, `nx`.
    pub x0: &'a [f64],
    /// Model parameters, `np`.
    pub p: &'a [f64],
    /// Model constants, `nc`.
    pub c: &'a [f64],
    pub noise: &'a Noise,
    /// The noise parameters among the sensitivity directions (none if `None`); only the
    /// tangent-linear smoother reads it.
    pub noise_directions: Option<&'a NoiseDirections>,
}

/// Number of noise classes of `noise` (the rows of its input σ; at least one).
pub(crate) fn noise_classes<M: Model + ?Sized>(model: &M, noise: &Noise) -> usize {
    noise
        .input_std
        .len()
        .checked_div(model.nu())
        .unwrap_or(noise.output_std.len() / model.ny().max(1))
        .max(1)
}

fn invalid(msg: String) -> SmootherError {
    SmootherError::Invalid(msg)
}

pub(super) fn validate<M: Model + ?Sized>(model: &M, pr: &Problem) -> Result<(), SmootherError> {
    let (nx, nu, np, nc, ny) = (model.nx(), model.nu(), model.np(), model.nc(), model.ny());
    let n = pr.t.len();
    if n == 0 {
        return Err(invalid("no samples".into()));
    }
    if ny > MAX_OUTPUTS {
        return Err(invalid(format!(
            "{ny} outputs, at most {MAX_OUTPUTS} supported"
        )));
    }
    let check_len = |what: &str, got: usize, want: usize| {
        if got == want {
            Ok(())
        } else {
            Err(invalid(format!(
                "{what} has {got} entries, expected {want}"
            )))
        }
    };
    check_len("u", pr.u.len(), n * nu)?;
    check_len("measurements", pr.z.len(), n)?;
    check_len("measurement outputs", pr.z.ny(), ny)?;
    check_len("x0", pr.x0.len(), nx)?;
    check_len("p", pr.p.len(), np)?;
    check_len("c", pr.c.len(), nc)?;
    let classes = noise_classes(model, pr.noise);
    check_len("noise.p0_diag", pr.noise.p0_diag.len(), nx)?;
    check_len("noise.input_std", pr.noise.input_std.len(), classes * nu)?;
    check_len("noise.output_std", pr.noise.output_std.len(), classes * ny)?;
    if !pr.noise.class.is_empty() {
        check_len("noise.class", pr.noise.class.len(), n)?;
        if let Some(k) = pr.noise.class.iter().position(|&c| c as usize >= classes) {
            return Err(invalid(format!(
                "noise class {} of sample {k} is not below the {classes} classes",
                pr.noise.class[k]
            )));
        }
    }
    if let Some(d) = pr.noise_directions {
        check_len(
            "noise directions of the inputs",
            d.input.len(),
            classes * nu,
        )?;
        check_len(
            "noise directions of the outputs",
            d.output.len(),
            classes * ny,
        )?;
        if let Some(a) = d
            .input
            .iter()
            .chain(&d.output)
            .flatten()
            .find(|&&a| a >= d.count)
        {
            return Err(invalid(format!(
                "noise direction {a} is not below the {} noise parameters",
                d.count
            )));
        }
    }
    for (what, v) in [("x0", pr.x0), ("p", pr.p), ("c", pr.c)] {
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(invalid(format!("{what}[{i}] is not finite")));
        }
    }
    if !pr.noise.input_extra_var.is_empty() {
        check_len(
            "noise.input_extra_var",
            pr.noise.input_extra_var.len(),
            n * nu,
        )?;
    }
    for (what, v) in [
        ("noise.p0_diag", &pr.noise.p0_diag),
        ("noise.input_std", &pr.noise.input_std),
        ("noise.output_std", &pr.noise.output_std),
        ("noise.input_extra_var", &pr.noise.input_extra_var),
    ] {
        if let Some(i) = v.iter().position(|x| !(x.is_finite() && *x >= 0.0)) {
            return Err(invalid(format!("{what}[{i}] is negative or not finite")));
        }
    }
    for k in 0..n {
        let t = pr.t[k];
        if !t.is_finite() || (k > 0 && t <= pr.t[k - 1]) {
            return Err(invalid(format!(
                "sample times must be finite and strictly increasing (sample {k}, t = {t})"
            )));
        }
        if let Some(j) = pr.u[k * nu..(k + 1) * nu]
            .iter()
            .position(|x| !x.is_finite())
        {
            return Err(invalid(format!(
                "input {j} at sample {k} (t = {t} s) is not finite"
            )));
        }
        let mask = pr.z.mask(k);
        let vals = pr.z.values(k);
        if let Some(i) = (0..ny).find(|&i| mask >> i & 1 == 1 && !vals[i].is_finite()) {
            return Err(invalid(format!(
                "measurement of output {i} at sample {k} (t = {t} s) is not finite"
            )));
        }
    }
    Ok(())
}
