//! What an objective tells about a fit beyond its cost: the normalised innovations (the
//! consistency check and the gating), the measurement variance by moments (a noise guess), and
//! the smoothed trajectory with its achievable covariance.

use telemark_models::{Model, Point};

use super::*;
use crate::estimate::NoiseTarget;
use crate::lm::{Bounds, CramerRao, CramerRaoError, CramerRaoSettings};
use crate::smoother::{Noise, linalg};

impl<M: Model + ?Sized> MlObjective<'_, M> {
    /// Per class (`class_of[k]` below `classes`): `(Σ_k ν_kᵀ S_k⁻¹ ν_k, Σ_k m_k)` at θ over the
    /// outputs in `outputs` (a bit set; the marginal of their rows of `ν_k` and `S_k`). Each
    /// term is χ² with `m_k` degrees of freedom when the model, the noise and θ explain the
    /// data, so the sum is about its degrees of freedom, and far above where they do not.
    pub fn normalised_innovations(
        &mut self,
        theta: &[f64],
        outputs: u64,
        class_of: &[usize],
        classes: usize,
    ) -> Result<Vec<(f64, usize)>, EstimateError> {
        let ny = self.ctx.ny();
        let est = self.run_at(theta)?;
        let mut sums = vec![(0.0, 0usize); classes];
        let mut chol = vec![0.0; ny * ny];
        let mut white = vec![0.0; ny];
        let mut rows = Vec::with_capacity(ny);
        for k in 0..est.len() {
            let mask = est.observed(k);
            let m = mask.count_ones() as usize;
            rows.clear();
            rows.extend(
                observed(mask)
                    .enumerate()
                    .filter(|&(_, i)| outputs >> i & 1 == 1)
                    .map(|(r, _)| r),
            );
            let q = rows.len();
            if q == 0 {
                continue;
            }
            let (s, nu) = (est.innovation_cov(k), est.innovation(k));
            let l = &mut chol[..q * q];
            for (a, &ra) in rows.iter().enumerate() {
                for (b, &rb) in rows.iter().enumerate() {
                    l[a * q + b] = s[ra * m + rb];
                }
            }
            let entry = &mut sums[class_of[k]];
            if cholesky(l, q).is_none() {
                entry.0 = f64::INFINITY;
                continue;
            }
            let w = &mut white[..q];
            for (a, &ra) in rows.iter().enumerate() {
                w[a] = nu[ra];
            }
            solve_lower(l, q, w, 1);
            entry.0 += w.iter().map(|v| v * v).sum::<f64>();
            entry.1 += q;
        }
        Ok(sums)
    }

    /// Per noise parameter, the innovations of the measured outputs whose σ it is, each
    /// normalised by its own variance, `ν_{k,i} / √S_{k,ii}`, in time order (empty for an
    /// input's noise and the pseudo attitude's, and without noise parameters): the series
    /// whose autocorrelation tells whether the readings' errors are white (see
    /// [`super::super::correlation`]).
    pub fn innovation_series(&mut self, theta: &[f64]) -> Result<Vec<Vec<f64>>, EstimateError> {
        let ny = self.ctx.ny();
        let layout = &self.ctx.setup.noise;
        let mut series = vec![Vec::new(); layout.parameters.len()];
        if layout.parameters.is_empty() {
            return Ok(series);
        }
        let noise = layout.noise_at(theta);
        let directions: Vec<Option<usize>> = layout
            .directions
            .output
            .iter()
            .map(|d| d.filter(|&a| layout.parameters[a].target.is_measured_output()))
            .collect();
        let est = self.run_at(theta)?;
        for at in sample_innovations(est, &noise) {
            for (r, i) in observed(at.mask).enumerate() {
                if let Some(a) = directions[at.class * ny + i] {
                    series[a].push(at.nu[r] / at.s[r * at.m + r].sqrt());
                }
            }
        }
        Ok(series)
    }

    /// Per noise parameter of one axis of a three-axis sensor (measured outputs named
    /// `<sensor>_<axis>` with one unit, grouped as the inputs are), that sensor's innovation
    /// along its predicted reading, `ĥᵀ ν_k / √(ĥᵀ S_k ĥ)` with `ĥ` the unit prediction, in
    /// time order over the samples of the parameter's classes where all three axes are read;
    /// `None` for every other parameter. A rotation does not change a reading's norm, so the
    /// filter cannot follow this part of a slow error into its attitude, and its
    /// autocorrelation is the readings' own (see [`super::super::correlation`]).
    pub fn along_reading_series(
        &mut self,
        theta: &[f64],
    ) -> Result<Vec<Option<Vec<f64>>>, EstimateError> {
        let ny = self.ctx.ny();
        let (model, setup) = (self.ctx.model, self.ctx.setup);
        let layout = &setup.noise;
        let measured = super::super::fit::sensor_outputs(model);
        let triads: Vec<[usize; 3]> = super::super::noise::sensors(model.outputs())
            .into_iter()
            .filter_map(|(_, axes)| <[usize; 3]>::try_from(axes).ok())
            .filter(|axes| axes.iter().all(|&i| measured >> i & 1 == 1))
            .collect();
        let triad_of = |i: usize| triads.iter().find(|t| t.contains(&i));
        let mut series: Vec<Option<Vec<f64>>> = layout
            .parameters
            .iter()
            .map(|p| match &p.target {
                NoiseTarget::Output { output } | NoiseTarget::OutputInClasses { output, .. } => {
                    triad_of(*output).map(|_| Vec::new())
                }
                NoiseTarget::Inputs { .. } | NoiseTarget::Pseudo { .. } => None,
            })
            .collect();
        if series.iter().all(Option::is_none) {
            return Ok(series);
        }
        let noise = layout.noise_at(theta);
        let est = self.run_at(theta)?;
        for at in sample_innovations(est, &noise) {
            let values = setup.measurements.values(at.k);
            let row = |i: usize| observed(at.mask).position(|j| j == i);
            for triad in &triads {
                let (Some(r0), Some(r1), Some(r2)) = (row(triad[0]), row(triad[1]), row(triad[2]))
                else {
                    continue;
                };
                let rows = [r0, r1, r2];
                let predicted: [f64; 3] =
                    std::array::from_fn(|a| values[triad[a]] - at.nu[rows[a]]);
                let norm = predicted.iter().map(|v| v * v).sum::<f64>().sqrt();
                if norm == 0.0 {
                    continue;
                }
                let unit = predicted.map(|v| v / norm);
                let along: f64 = (0..3).map(|a| unit[a] * at.nu[rows[a]]).sum();
                let variance: f64 = (0..3)
                    .flat_map(|a| (0..3).map(move |b| (a, b)))
                    .map(|(a, b)| unit[a] * at.s[rows[a] * at.m + rows[b]] * unit[b])
                    .sum();
                for &i in triad {
                    if let Some(a) = layout.directions.output[at.class * ny + i]
                        && let Some(out) = series[a].as_mut()
                    {
                        out.push(along / variance.sqrt());
                    }
                }
            }
        }
        Ok(series)
    }

    /// Per sample, `(ν_kᵀ S_k⁻¹ ν_k, m_k)` of the readings in `z` of `outputs` (a bit set)
    /// against the filter's prediction at θ, `S_k = H P_{k|k−1} Hᵀ + R`, also where this
    /// objective's setup leaves them out; `None` where `z` has none of them.
    pub fn prediction_nis(
        &mut self,
        theta: &[f64],
        z: &crate::smoother::Measurements,
        outputs: u64,
    ) -> Result<Vec<Option<(f64, usize)>>, EstimateError> {
        let noise = self.ctx.noise_at(theta);
        let (model, setup) = (self.ctx.model, self.ctx.setup);
        let (nx, nu, ny) = (model.nx(), model.nu(), model.ny());
        let np = model.np();
        let est = self.run_at(theta)?;
        let angles = est.angle_outputs();
        let mut dgdx = vec![0.0; ny * nx];
        let mut s = vec![0.0; ny * ny];
        let mut w = vec![0.0; ny];
        let mut hp = vec![0.0; ny * nx];
        let mut p = vec![0.0; nx * nx];
        let mut out = Vec::with_capacity(est.len());
        for k in 0..est.len() {
            let rows: Vec<usize> = observed(z.mask(k) & outputs).collect();
            let m = rows.len();
            if m == 0 {
                out.push(None);
                continue;
            }
            let at = telemark_models::Point {
                x: est.x_predicted(k),
                u: &setup.inputs[k * nu..(k + 1) * nu],
                p: &theta[nx..nx + np],
                c: &setup.constants,
            };
            model.dgdx(&at, &mut dgdx);
            est.p_predicted(k, &mut p);
            let class = noise.class_of(k);
            for (a, &i) in rows.iter().enumerate() {
                let hi = &dgdx[i * nx..(i + 1) * nx];
                for c in 0..nx {
                    hp[a * nx + c] = (0..nx).map(|r| hi[r] * p[r * nx + c]).sum();
                }
            }
            for (a, _) in rows.iter().enumerate() {
                for (b, &j) in rows.iter().enumerate() {
                    let hj = &dgdx[j * nx..(j + 1) * nx];
                    s[a * m + b] = (0..nx).map(|c| hp[a * nx + c] * hj[c]).sum();
                }
                s[a * m + a] += noise.output_std[class * ny + rows[a]].powi(2);
            }
            let y = est.y_predicted(k);
            for (a, &i) in rows.iter().enumerate() {
                let r = z.values(k)[i] - y[i];
                w[a] = if angles >> i & 1 == 1 {
                    crate::smoother::wrap_angle(r)
                } else {
                    r
                };
            }
            let l = &mut s[..m * m];
            if cholesky(l, m).is_none() {
                out.push(Some((f64::INFINITY, m)));
                continue;
            }
            let w = &mut w[..m];
            solve_lower(l, m, w, 1);
            out.push(Some((w.iter().map(|v| v * v).sum(), m)));
        }
        Ok(out)
    }

    /// The variance of the measurement noise of `outputs` by moments of the innovations at θ:
    /// `mean(ν_r² − (S_rr − R_rr))` over their observed rows (not positive where the
    /// innovations are smaller than the state uncertainty alone predicts), `None` if they are
    /// never observed; only in the noise `classes` given, if any.
    pub fn measurement_variance_by_moments(
        &mut self,
        theta: &[f64],
        outputs: &[usize],
        classes: Option<&[NoiseClass]>,
    ) -> Result<Option<f64>, EstimateError> {
        let noise = self.ctx.noise_at(theta);
        let ny = self.ctx.ny();
        let class_of = self.ctx.setup.noise.class_of.clone();
        let est = self.run_at(theta)?;
        let (mut sum, mut count) = (0.0, 0usize);
        for (k, class_k) in class_of.iter().enumerate().take(est.len()) {
            if classes.is_some_and(|c| !c.contains(class_k)) {
                continue;
            }
            let mask = est.observed(k);
            let m = mask.count_ones() as usize;
            let class = noise.class_of(k);
            for (r, i) in observed(mask).enumerate() {
                if outputs.contains(&i) {
                    let nu = est.innovation(k)[r];
                    let r_var = noise.output_std[class * ny + i].powi(2);
                    sum += nu * nu - (est.innovation_cov(k)[r * m + r] - r_var);
                    count += 1;
                }
            }
        }
        Ok((count > 0).then(|| sum / count as f64))
    }

    /// Smoothed states, their σ and the achievable σ (`P^s_k + J_k C J_kᵀ`) at θ, `N × nx` each,
    /// for the parameters' covariance `cov`.
    pub fn trajectory(&mut self, theta: &[f64], cov: &[f64]) -> Result<Trajectory, EstimateError> {
        self.trajectory_adding(theta, cov, Vec::new())
    }

    /// [`Self::trajectory`] with `added` (each sample's lower triangle, or empty) added to every
    /// sample's achievable covariance: a share of `P^s_k` that this θ's noise does not describe
    /// (see [`super::super::correlation`]).
    pub fn trajectory_adding(
        &mut self,
        theta: &[f64],
        cov: &[f64],
        added: Vec<f64>,
    ) -> Result<Trajectory, EstimateError> {
        let mut spread = Spread::new(&self.ctx, cov.to_vec(), added);
        let have_sens = self.visit_sensitivities(theta, true, &mut spread).is_ok();
        self.assemble(theta, spread.extra, have_sens)
    }

    /// The Cramér-Rao bounds at θ from this objective's information, the entries of
    /// `at_bound` excluded ([`CramerRaoError::NonFinite`] where the information is not finite).
    pub fn bounds_at(
        &mut self,
        theta: &[f64],
        at_bound: &[bool],
        settings: &CramerRaoSettings,
    ) -> Result<CramerRao, CramerRaoError> {
        let e = crate::lm::Objective::evaluate(self, theta, true)
            .unwrap_or_else(|never| match never {});
        match e.information {
            Some(info) => crate::lm::cramer_rao(theta, &info, at_bound, settings),
            None => Err(CramerRaoError::NonFinite),
        }
    }

    /// `P^s_k` of every sample at θ, each its lower triangle ([`linalg::pack_lower`]).
    pub fn smoothed_covariances(&mut self, theta: &[f64]) -> Result<Vec<f64>, EstimateError> {
        let est = self.smoothed_at(theta)?;
        Ok((0..est.len())
            .flat_map(|k| est.p_smoothed_packed(k).iter().copied())
            .collect())
    }

    /// The Cramér-Rao bounds at θ and the trajectory with the covariance they give, from one
    /// sensitivity pass: its forward part gives the information, its backward part the states'
    /// sensitivities. `pem` with exact sensitivities only (see [`AfterDerivatives`]).
    /// The states are spread with `cov` instead of the bounds' covariance if it is given, and
    /// `added` is added as in [`Self::trajectory_adding`].
    pub fn bounds_and_trajectory(
        &mut self,
        theta: &[f64],
        bounds: &Bounds,
        settings: &CramerRaoSettings,
        cov: Option<Vec<f64>>,
        added: Vec<f64>,
    ) -> Result<FinalPass, EstimateError> {
        let mut then = BoundsThenSpread {
            theta,
            at_bound: bounds.at_bound(theta),
            settings,
            cramer_rao: None,
            spread_cov: cov,
            spread: Spread::new(&self.ctx, Vec::new(), added),
        };
        let derivatives = self.derivatives_pass(theta, Some(&mut then));
        let cramer_rao = then.cramer_rao.unwrap_or(Err(CramerRaoError::NonFinite));
        let trajectory = self.assemble(theta, then.spread.extra, derivatives.is_some())?;
        Ok(FinalPass {
            cramer_rao,
            trajectory,
            derivatives,
        })
    }

    /// The trajectory at θ from `J C Jᵀ` of every sample (`extra`, lower triangles).
    fn assemble(
        &mut self,
        theta: &[f64],
        extra: Vec<f64>,
        have_sens: bool,
    ) -> Result<Trajectory, EstimateError> {
        let n = self.ctx.n();
        let (nx, nu, ny) = (self.ctx.setup.nx, self.ctx.model.nu(), self.ctx.ny());
        let model = self.ctx.model;
        let setup = self.ctx.setup;
        let est = self.smoothed_at(theta)?;
        // J C Jᵀ becomes the achievable covariance in place (one buffer, not two).
        let mut t = Trajectory {
            states: vec![0.0; n * nx],
            state_std: vec![0.0; n * nx],
            achievable_std: vec![0.0; n * nx],
            achievable_cov: extra,
            outputs: vec![0.0; n * ny],
            output_std: vec![0.0; n * ny],
        };
        let p = &theta[nx..nx + model.np()];
        let (mut sigma, mut ps) = (vec![0.0; nx * nx], vec![0.0; nx * nx]);
        let triangle = linalg::triangle_len(nx);
        let mut dgdx = vec![0.0; ny * nx];
        for k in 0..n {
            t.states[k * nx..(k + 1) * nx].copy_from_slice(est.x_smoothed(k));
            t.outputs[k * ny..(k + 1) * ny].copy_from_slice(est.y_smoothed(k));
            // The achievable covariance P^s_k + J_k C J_kᵀ.
            est.p_smoothed(k, &mut ps);
            let cov_k = &mut t.achievable_cov[k * triangle..(k + 1) * triangle];
            linalg::unpack_symmetric(cov_k, nx, &mut sigma);
            for (v, p) in sigma.iter_mut().zip(&ps) {
                *v = p + if have_sens { *v } else { f64::NAN };
            }
            linalg::pack_lower(&sigma, nx, cov_k);
            for s in 0..nx {
                t.state_std[k * nx + s] = ps[s * nx + s].max(0.0).sqrt();
                t.achievable_std[k * nx + s] = sigma[s * nx + s].max(0.0).sqrt();
            }
            let at = Point {
                x: est.x_smoothed(k),
                u: &setup.inputs[k * nu..(k + 1) * nu],
                p,
                c: &setup.constants,
            };
            model.dgdx(&at, &mut dgdx);
            for i in 0..ny {
                let g = &dgdx[i * nx..(i + 1) * nx];
                let var: f64 = (0..nx)
                    .map(|a| g[a] * (0..nx).map(|b| sigma[a * nx + b] * g[b]).sum::<f64>())
                    .sum();
                t.output_std[k * ny + i] = var.max(0.0).sqrt();
            }
        }
        Ok(t)
    }
}

/// `J_k C J_kᵀ` of the smoothed states: the spread the parameters' covariance `C` adds.
struct Spread {
    /// `C`, `nθ × nθ` (empty until known).
    cov: Vec<f64>,
    nt: usize,
    nx: usize,
    /// `J_k C J_kᵀ` plus what was added, each sample's lower triangle: summed into the added
    /// share's own buffer, so that the final pass does not hold two (24 MB each for ten states
    /// and 53 000 samples).
    extra: Vec<f64>,
    /// `C J_kᵀ` scratch, `nx × nt` (row `r` is `C` times row `r` of `J_k`).
    cj: Vec<f64>,
}

impl Spread {
    /// The spread of `cov` to be summed onto `added` (lower triangles, or empty for none).
    fn new<M: Model + ?Sized>(ctx: &Context<M>, cov: Vec<f64>, added: Vec<f64>) -> Self {
        let (nt, nx) = (ctx.n_theta(), ctx.setup.nx);
        let extra = if added.is_empty() {
            vec![0.0; ctx.n() * linalg::triangle_len(nx)]
        } else {
            added
        };
        Self {
            cov,
            nt,
            nx,
            extra,
            cj: vec![0.0; nx * nt],
        }
    }
}

impl Visit for Spread {
    fn residual(&mut self, _k: usize, _dres: &[f64], _dcov: &[f64]) {}

    fn state(&mut self, k: usize, dxs: &[f64]) {
        let (nt, nx) = (self.nt, self.nx);
        for r in 0..nx {
            let j = &dxs[r * nt..(r + 1) * nt];
            for a in 0..nt {
                self.cj[r * nt + a] = (0..nt).map(|b| self.cov[a * nt + b] * j[b]).sum();
            }
        }
        let mut at = k * linalg::triangle_len(nx);
        for s in 0..nx {
            let j = &dxs[s * nt..(s + 1) * nt];
            for r in 0..=s {
                let cj = &self.cj[r * nt..(r + 1) * nt];
                self.extra[at] += j.iter().zip(cj).map(|(a, b)| a * b).sum::<f64>();
                at += 1;
            }
        }
    }
}

/// The Cramér-Rao bounds from the information of a pass, then the spread of its states with
/// the covariance they give (zero where a bound is not finite, as for the fit's own bounds),
/// or with `spread_cov` if it is given.
struct BoundsThenSpread<'a> {
    theta: &'a [f64],
    at_bound: Vec<bool>,
    settings: &'a CramerRaoSettings,
    cramer_rao: Option<Result<CramerRao, CramerRaoError>>,
    spread_cov: Option<Vec<f64>>,
    spread: Spread,
}

impl AfterDerivatives for BoundsThenSpread<'_> {
    fn derivatives(&mut self, derivatives: Option<(&[f64], &[f64])>) {
        let nt = self.theta.len();
        let cr = match derivatives {
            Some((_, information)) => {
                crate::lm::cramer_rao(self.theta, information, &self.at_bound, self.settings)
            }
            None => Err(CramerRaoError::NonFinite),
        };
        self.spread.cov = match self.spread_cov.take() {
            Some(cov) => cov,
            None => crate::estimate::covariance_or_zero(cr.as_ref().ok(), nt),
        };
        self.cramer_rao = Some(cr);
    }

    fn state(&mut self, k: usize, dxs: &[f64]) {
        self.spread.state(k, dxs);
    }
}

/// What [`MlObjective::bounds_and_trajectory`]'s one pass gives.
pub(crate) struct FinalPass {
    pub cramer_rao: Result<CramerRao, CramerRaoError>,
    pub trajectory: Trajectory,
    /// The cost's gradient and information at θ (`None` if the pass failed).
    pub derivatives: Option<(Vec<f64>, Vec<f64>)>,
}

/// The smoothed trajectory at θ with its uncertainties, every series sample-major.
pub(crate) struct Trajectory {
    /// `N × nx`.
    pub states: Vec<f64>,
    /// From `P^s_k` alone.
    pub state_std: Vec<f64>,
    /// From `P^s_k + J_k C J_kᵀ`.
    pub achievable_std: Vec<f64>,
    /// `P^s_k + J_k C J_kᵀ` itself, each sample's lower triangle.
    pub achievable_cov: Vec<f64>,
    /// `g(x^s_k)`, `N × ny`.
    pub outputs: Vec<f64>,
    /// Achievable σ of every output, `sqrt(diag(G_k (P^s_k + J_k C J_kᵀ) G_kᵀ))`.
    pub output_std: Vec<f64>,
}

/// One sample's filter innovation: the sample, its noise class, the outputs observed (a bit
/// set, `m` of them), the innovation covariance `S_k` (`m × m`) and the innovation `ν_k`.
struct SampleInnovation<'a> {
    k: usize,
    class: usize,
    mask: u64,
    m: usize,
    s: &'a [f64],
    nu: &'a [f64],
}

/// The innovations of `est`, sample by sample, with the classes of `noise`.
fn sample_innovations<'a>(
    est: &'a Estimate,
    noise: &'a Noise,
) -> impl Iterator<Item = SampleInnovation<'a>> + 'a {
    (0..est.len()).map(move |k| {
        let mask = est.observed(k);
        SampleInnovation {
            k,
            class: noise.class_of(k),
            mask,
            m: mask.count_ones() as usize,
            s: est.innovation_cov(k),
            nu: est.innovation(k),
        }
    })
}
