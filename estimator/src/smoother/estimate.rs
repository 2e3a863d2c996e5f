//! What one smoother run leaves: the filtered, predicted and smoothed quantities of every
//! sample, read through accessors by the costs and the sensitivity passes.

use super::linalg;

/// Result of a smoother run: everything the RTS pass, the costs and a later sensitivity pass
/// need, for all `N` samples. Matrices are row-major.
///
/// Innovation quantities use only the `m_k` observed outputs of sample `k`, in increasing output
/// index (see [`Estimate::observed`]); each accessor returns exactly the `m_k`-sized block, and
/// they are stored packed (a model of many outputs measures few of them at most samples: ten
/// states and twelve outputs would otherwise take a fifth of the memory for unused slots).
/// The covariances `P_{k|k-1}`, `P_{k|k}` and `P^s_k`, symmetric to the last bit (every pass
/// symmetrises them), are stored as their lower triangles and written out whole by their
/// accessors: 55 % of the numbers for ten states, 71 MB instead of 129 MB for 53 000 samples.
/// Interval quantities (`Φ_k`, `Γ_k`) exist for `k < N - 1`. The RTS gain `K^s_k` is not
/// stored ([`Estimate::smoother_gain_into`]): only the final pass's sensitivities read it again.
#[derive(Debug, Clone, Default)]
pub struct Estimate {
    pub(super) n: usize,
    pub(super) nx: usize,
    pub(super) nu: usize,
    pub(super) np: usize,
    pub(super) ny: usize,
    /// The RTS pass ran: the smoothed quantities are this run's.
    pub(super) smoothed: bool,
    pub(super) angles: u64,
    pub(super) mask: Vec<u64>,
    /// `Σ_{j<k} m_j` and `Σ_{j<k} m_j²`, `N + 1` each: where sample `k`'s packed blocks start.
    rows_before: Vec<usize>,
    squares_before: Vec<usize>,
    pub(super) x_pred: Vec<f64>,
    pub(super) p_pred: Vec<f64>,
    pub(super) x_filt: Vec<f64>,
    pub(super) p_filt: Vec<f64>,
    pub(super) x_smooth: Vec<f64>,
    pub(super) p_smooth: Vec<f64>,
    pub(super) phi: Vec<f64>,
    pub(super) gamma: Vec<f64>,
    pub(super) innovation: Vec<f64>,
    pub(super) innovation_cov: Vec<f64>,
    pub(super) gain: Vec<f64>,
    pub(super) y_pred: Vec<f64>,
    pub(super) y_smooth: Vec<f64>,
    pub(super) nll: Vec<f64>,
}

fn block(v: &[f64], k: usize, size: usize) -> &[f64] {
    &v[k * size..(k + 1) * size]
}

impl Estimate {
    /// Number of samples `N`.
    pub fn len(&self) -> usize {
        self.n
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// `(nx, nu, np, ny)` of the model the estimate belongs to.
    pub fn dims(&self) -> (usize, usize, usize, usize) {
        (self.nx, self.nu, self.np, self.ny)
    }

    /// Outputs whose residuals are wrapped to `(-π, π]` (bit set, see [`angle_outputs`]).
    pub fn angle_outputs(&self) -> u64 {
        self.angles
    }

    /// Outputs observed at sample `k` (bit set); `m_k` is its population count.
    pub fn observed(&self, k: usize) -> u64 {
        self.mask[k]
    }

    /// `x_{k|k-1}` (`x_{0|-1} = x0`), `nx`.
    pub fn x_predicted(&self, k: usize) -> &[f64] {
        block(&self.x_pred, k, self.nx)
    }

    /// Writes `P_{k|k-1}` (`nx × nx`) into `out`.
    pub fn p_predicted(&self, k: usize, out: &mut [f64]) {
        self.unpack(&self.p_pred, k, out);
    }

    fn unpack(&self, packed: &[f64], k: usize, out: &mut [f64]) {
        let nx = self.nx;
        linalg::unpack_symmetric(block(packed, k, linalg::triangle_len(nx)), nx, out);
    }

    fn pack(packed: &mut [f64], nx: usize, k: usize, full: &[f64]) {
        let size = linalg::triangle_len(nx);
        linalg::pack_lower(full, nx, &mut packed[k * size..(k + 1) * size]);
    }

    /// Stores `P_{k|k-1}`, `P_{k|k}` or `P^s_k` from the whole symmetric `full`.
    pub(super) fn store_p_predicted(&mut self, k: usize, full: &[f64]) {
        Self::pack(&mut self.p_pred, self.nx, k, full);
    }

    pub(super) fn store_p_filtered(&mut self, k: usize, full: &[f64]) {
        Self::pack(&mut self.p_filt, self.nx, k, full);
    }

    pub(super) fn store_p_smoothed(&mut self, k: usize, full: &[f64]) {
        Self::pack(&mut self.p_smooth, self.nx, k, full);
    }

    /// `x_{k|k}`, `nx`.
    pub fn x_filtered(&self, k: usize) -> &[f64] {
        block(&self.x_filt, k, self.nx)
    }

    /// Writes the Cholesky factor `L` of `P_{k|k-1}` (lower, row-major) into `out` (`nx × nx`),
    /// `k ≥ 1`: factored again rather than stored, which costs `nx³/6` operations against
    /// `nx²` numbers per sample, and gives the forward pass's factor exactly (the same
    /// operations on the same matrix).
    pub(crate) fn p_predicted_cholesky(&self, k: usize, out: &mut [f64]) {
        self.p_predicted(k, out);
        linalg::cholesky(out, self.nx)
            .expect("the forward pass factored every predicted covariance");
    }

    /// Writes `P_{k|k}` (`nx × nx`) into `out`.
    pub fn p_filtered(&self, k: usize, out: &mut [f64]) {
        self.unpack(&self.p_filt, k, out);
    }

    /// Smoothed state `x^s_k`, `nx`.
    pub fn x_smoothed(&self, k: usize) -> &[f64] {
        self.check_smoothed();
        block(&self.x_smooth, k, self.nx)
    }

    /// Writes the smoothed covariance `P^s_k` (`nx × nx`) into `out`.
    pub fn p_smoothed(&self, k: usize, out: &mut [f64]) {
        self.check_smoothed();
        self.unpack(&self.p_smooth, k, out);
    }

    /// `P^s_k` as stored, its lower triangle row by row ([`linalg::pack_lower`]).
    pub(crate) fn p_smoothed_packed(&self, k: usize) -> &[f64] {
        self.check_smoothed();
        block(&self.p_smooth, k, linalg::triangle_len(self.nx))
    }

    /// Whether the RTS pass ran ([`Smoother::filter`] runs without it).
    pub fn is_smoothed(&self) -> bool {
        self.smoothed
    }

    /// A smoothed quantity of a filter-only run would be an earlier run's: a bug, not data.
    fn check_smoothed(&self) {
        assert!(
            self.smoothed,
            "a smoothed quantity of a run without the RTS pass"
        );
    }

    /// `Φ_k = ∂x_{k+1}/∂x_k` of the discrete map at `x_{k|k}`, `nx × nx`, `k < N - 1`.
    pub fn phi(&self, k: usize) -> &[f64] {
        block(&self.phi, k, self.nx * self.nx)
    }

    /// `Γ_k = ∂x_{k+1}/∂w` (input noise over the interval), `nx × nu`, `k < N - 1`.
    pub fn gamma(&self, k: usize) -> &[f64] {
        block(&self.gamma, k, self.nx * self.nu)
    }

    /// Writes the RTS gain `K^s_k = P_{k|k} Φ_kᵀ P_{k+1|k}⁻¹` (`nx × nx`, `k < N - 1`) into
    /// `out`, from `chol`, the factor [`Self::p_predicted_cholesky`] of `P_{k+1|k}`, with
    /// `work` (`nx × nx`) as scratch. Recomputed rather than stored: `2 nx³` operations against
    /// `nx²` numbers a sample (43 MB for ten states and 53 000 samples), and the same
    /// operations as the RTS pass's, so the same gain to the last bit.
    pub(crate) fn smoother_gain_into(
        &self,
        k: usize,
        chol: &[f64],
        work: &mut [f64],
        out: &mut [f64],
    ) {
        let nx = self.nx;
        self.p_filtered(k, out);
        linalg::mul(self.phi(k), out, work, nx, nx, nx);
        linalg::chol_solve(chol, nx, work, nx);
        linalg::transpose(work, out, nx, nx);
    }

    /// Innovation `ν_k = z_k − g(x_{k|k-1})` on the observed outputs (angles wrapped), `m_k`.
    pub fn innovation(&self, k: usize) -> &[f64] {
        &self.innovation[self.innovation_range(k)]
    }

    /// Innovation covariance `S_k = H_k P_{k|k-1} H_kᵀ + R_k`, `m_k × m_k`.
    pub fn innovation_cov(&self, k: usize) -> &[f64] {
        &self.innovation_cov[self.innovation_cov_range(k)]
    }

    /// Kalman gain `K_k = P_{k|k-1} H_kᵀ S_k⁻¹`, `nx × m_k`.
    pub fn gain(&self, k: usize) -> &[f64] {
        &self.gain[self.gain_range(k)]
    }

    pub(super) fn innovation_range(&self, k: usize) -> std::ops::Range<usize> {
        self.rows_before[k]..self.rows_before[k + 1]
    }

    pub(super) fn innovation_cov_range(&self, k: usize) -> std::ops::Range<usize> {
        self.squares_before[k]..self.squares_before[k + 1]
    }

    pub(super) fn gain_range(&self, k: usize) -> std::ops::Range<usize> {
        self.nx * self.rows_before[k]..self.nx * self.rows_before[k + 1]
    }

    /// All outputs at the prediction, `g(x_{k|k-1}, u_k)`, `ny`.
    pub fn y_predicted(&self, k: usize) -> &[f64] {
        block(&self.y_pred, k, self.ny)
    }

    /// All outputs at the smoothed state, `ŷ_k = g(x^s_k, u_k)`, `ny`.
    pub fn y_smoothed(&self, k: usize) -> &[f64] {
        self.check_smoothed();
        block(&self.y_smooth, k, self.ny)
    }

    /// `½ (ν_kᵀ S_k⁻¹ ν_k + ln |S_k|)`; zero where nothing is observed. The `½ m_k ln 2π` term is
    /// not included.
    pub fn nll_term(&self, k: usize) -> f64 {
        self.nll[k]
    }

    /// `Σ_k` [`nll_term`](Self::nll_term): the negative log-likelihood of all measurements up to
    /// the constant `½ (Σ_k m_k) ln 2π`.
    pub fn nll(&self) -> f64 {
        self.nll.iter().sum()
    }

    /// Total number of observed scalar measurements `Σ_k m_k`.
    pub fn n_measurements(&self) -> usize {
        self.mask.iter().map(|m| m.count_ones() as usize).sum()
    }

    /// Sizes every array for `mask.len()` samples observed as `mask` says.
    pub(super) fn resize(&mut self, mask: &[u64], nx: usize, nu: usize, np: usize, ny: usize) {
        let n = mask.len();
        let ni = n.saturating_sub(1);
        (self.n, self.nx, self.nu, self.np, self.ny) = (n, nx, nu, np, ny);
        self.mask.clear();
        self.mask.extend_from_slice(mask);
        self.rows_before.clear();
        self.squares_before.clear();
        let (mut rows, mut squares) = (0, 0);
        for m in mask.iter().map(|m| m.count_ones() as usize) {
            self.rows_before.push(rows);
            self.squares_before.push(squares);
            rows += m;
            squares += m * m;
        }
        self.rows_before.push(rows);
        self.squares_before.push(squares);
        let triangles = n * linalg::triangle_len(nx);
        for (v, len) in [
            (&mut self.x_pred, n * nx),
            (&mut self.p_pred, triangles),
            (&mut self.x_filt, n * nx),
            (&mut self.p_filt, triangles),
            (&mut self.x_smooth, n * nx),
            (&mut self.p_smooth, triangles),
            (&mut self.phi, ni * nx * nx),
            (&mut self.gamma, ni * nx * nu),
            (&mut self.innovation, rows),
            (&mut self.innovation_cov, squares),
            (&mut self.gain, nx * rows),
            (&mut self.y_pred, n * ny),
            (&mut self.y_smooth, n * ny),
            (&mut self.nll, n),
        ] {
            v.resize(len, 0.0);
        }
    }
}
