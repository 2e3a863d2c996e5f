//! Small dense kernels on row-major slices, allocation free.
//!
//! The blocks the smoother handles are tiny (a handful of states and outputs), so plain loops
//! over slices beat any general-purpose routine and never allocate. Every function overwrites its
//! output completely; inputs and outputs must not alias.

/// `c = a b` with `a` `m × k`, `b` `k × n`, `c` `m × n`.
#[inline]
pub(crate) fn mul(a: &[f64], b: &[f64], c: &mut [f64], m: usize, k: usize, n: usize) {
    debug_assert!(a.len() >= m * k && b.len() >= k * n && c.len() >= m * n);
    products(a, b, c, m, k, n, None);
}

/// `c += α a b` with `a` `m × k`, `b` `k × n`, `c` `m × n`.
#[inline]
pub(crate) fn mul_add(
    a: &[f64],
    b: &[f64],
    c: &mut [f64],
    m: usize,
    k: usize,
    n: usize,
    alpha: f64,
) {
    debug_assert!(a.len() >= m * k && b.len() >= k * n && c.len() >= m * n);
    products(a, b, c, m, k, n, Some(alpha));
}

/// `c = a b`, or `c += α a b` with `Some(α)`, by the kernels compiled for this processor.
///
/// The tangent's products are small matrices times wide blocks (`nθ` directions or a multiple
/// per row), so what they cost is loop overhead and vector width, not arithmetic: the inner
/// dimension is a compile-time constant ([`rows_times`]), the columns go four at a time, and
/// with AVX2 those four are one instruction. Both builds perform the same operations in the
/// same order (no fused multiply-add), so they give the same results.
#[inline]
fn products(
    a: &[f64],
    b: &[f64],
    c: &mut [f64],
    m: usize,
    k: usize,
    n: usize,
    accumulate: Option<f64>,
) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the processor has AVX2, checked just above.
        return unsafe { products_avx2(a, b, c, m, k, n, accumulate) };
    }
    products_any(a, b, c, m, k, n, accumulate);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn products_avx2(
    a: &[f64],
    b: &[f64],
    c: &mut [f64],
    m: usize,
    k: usize,
    n: usize,
    accumulate: Option<f64>,
) {
    products_any(a, b, c, m, k, n, accumulate);
}

/// Dispatches on the inner dimension: a constant up to 10 (states, inputs, outputs), a loop
/// beyond.
#[inline(always)]
fn products_any(
    a: &[f64],
    b: &[f64],
    c: &mut [f64],
    m: usize,
    k: usize,
    n: usize,
    accumulate: Option<f64>,
) {
    macro_rules! dispatch {
        ($($k:literal)*) => {
            match k {
                $($k => rows_times::<$k>(a, b, c, m, n, accumulate),)*
                _ => rows_times_any(a, b, c, m, k, n, accumulate),
            }
        };
    }
    dispatch!(1 2 3 4 5 6 7 8 9 10);
}

/// [`products`] with the inner dimension `K` known: each block of four columns of a row of `c`
/// is summed in registers over the `K` rows of `b` and stored once.
#[inline(always)]
fn rows_times<const K: usize>(
    a: &[f64],
    b: &[f64],
    c: &mut [f64],
    m: usize,
    n: usize,
    accumulate: Option<f64>,
) {
    let quads = n / 4;
    let rows: [&[f64]; K] = std::array::from_fn(|l| &b[l * n..(l + 1) * n]);
    let blocks: [&[[f64; 4]]; K] = std::array::from_fn(|l| &rows[l].as_chunks::<4>().0[..quads]);
    for (ci, ai) in c[..m * n].chunks_exact_mut(n).zip(a.chunks_exact(K)) {
        let s: [f64; K] = std::array::from_fn(|l| match accumulate {
            Some(alpha) => alpha * ai[l],
            None => ai[l],
        });
        let (c4, tail) = ci.as_chunks_mut::<4>();
        // Indexing by `q < quads` into slices of exactly `quads` blocks lets the bounds checks
        // go.
        let c4 = &mut c4[..quads];
        for q in 0..quads {
            let cq = &mut c4[q];
            let mut acc = match accumulate {
                Some(_) => *cq,
                None => [0.0; 4],
            };
            for (sl, bl) in s.iter().zip(&blocks) {
                for (x, y) in acc.iter_mut().zip(&bl[q]) {
                    *x += sl * y;
                }
            }
            *cq = acc;
        }
        for (t, cj) in tail.iter_mut().enumerate() {
            let j = quads * 4 + t;
            let mut acc = if accumulate.is_some() { *cj } else { 0.0 };
            for (sl, row) in s.iter().zip(&rows) {
                acc += sl * row[j];
            }
            *cj = acc;
        }
    }
}

/// [`products`] for any inner dimension, skipping the zero entries of `a`.
fn rows_times_any(
    a: &[f64],
    b: &[f64],
    c: &mut [f64],
    m: usize,
    k: usize,
    n: usize,
    accumulate: Option<f64>,
) {
    if k == 0 {
        if accumulate.is_none() {
            c[..m * n].fill(0.0);
        }
        return;
    }
    for (ci, ai) in c[..m * n].chunks_exact_mut(n).zip(a.chunks_exact(k)) {
        if accumulate.is_none() {
            ci.fill(0.0);
        }
        for (al, bl) in ai.iter().zip(b.chunks_exact(n)) {
            let s = accumulate.unwrap_or(1.0) * al;
            if s != 0.0 {
                for (cj, bj) in ci.iter_mut().zip(bl) {
                    *cj += s * bj;
                }
            }
        }
    }
}

/// `c = a bᵀ` with `a` `m × k`, `b` `n × k`, `c` `m × n`.
pub(crate) fn mul_bt(a: &[f64], b: &[f64], c: &mut [f64], m: usize, k: usize, n: usize) {
    debug_assert!(a.len() >= m * k && b.len() >= n * k && c.len() >= m * n);
    for i in 0..m {
        let ai = &a[i * k..(i + 1) * k];
        for j in 0..n {
            let bj = &b[j * k..(j + 1) * k];
            c[i * n + j] = ai.iter().zip(bj).map(|(x, y)| x * y).sum();
        }
    }
}

/// `c = a diag(d) aᵀ` with `a` `m × k`, `c` `m × m` (exactly symmetric).
pub(crate) fn mul_adat(a: &[f64], d: &[f64], c: &mut [f64], m: usize, k: usize) {
    debug_assert!(a.len() >= m * k && d.len() >= k && c.len() >= m * m);
    for i in 0..m {
        let ai = &a[i * k..(i + 1) * k];
        for j in 0..=i {
            let aj = &a[j * k..(j + 1) * k];
            let s: f64 = (0..k).map(|l| ai[l] * d[l] * aj[l]).sum();
            c[i * m + j] = s;
            c[j * m + i] = s;
        }
    }
}

/// `b = aᵀ` with `a` `m × n`, `b` `n × m`.
pub(crate) fn transpose(a: &[f64], b: &mut [f64], m: usize, n: usize) {
    for i in 0..m {
        for j in 0..n {
            b[j * m + i] = a[i * n + j];
        }
    }
}

/// Entries of the lower triangle of an `n × n` matrix, diagonal included.
pub(crate) fn triangle_len(n: usize) -> usize {
    n * (n + 1) / 2
}

/// Writes the lower triangle of the `n × n` matrix `a` row by row into `packed`
/// ([`triangle_len`] entries).
pub(crate) fn pack_lower(a: &[f64], n: usize, packed: &mut [f64]) {
    let mut at = 0;
    for i in 0..n {
        packed[at..at + i + 1].copy_from_slice(&a[i * n..i * n + i + 1]);
        at += i + 1;
    }
}

/// The symmetric `n × n` matrix whose lower triangle [`pack_lower`] packed, written into `a`.
pub(crate) fn unpack_symmetric(packed: &[f64], n: usize, a: &mut [f64]) {
    let mut at = 0;
    for i in 0..n {
        for j in 0..=i {
            a[i * n + j] = packed[at];
            a[j * n + i] = packed[at];
            at += 1;
        }
    }
}

/// Replaces the `n × n` matrix by `(a + aᵀ) / 2`.
pub(crate) fn symmetrize(a: &mut [f64], n: usize) {
    for i in 0..n {
        for j in 0..i {
            let s = 0.5 * (a[i * n + j] + a[j * n + i]);
            a[i * n + j] = s;
            a[j * n + i] = s;
        }
    }
}

/// In-place Cholesky factorisation `a = L Lᵀ` of the symmetric `n × n` matrix `a` (only its lower
/// triangle is read). On success the lower triangle holds `L` (the strict upper triangle is
/// zeroed) and `ln |a| = 2 Σ ln L_ii` is returned; `None` if `a` is not numerically positive
/// definite or not finite.
pub(crate) fn cholesky(a: &mut [f64], n: usize) -> Option<f64> {
    let mut logdet = 0.0;
    for j in 0..n {
        let mut d = a[j * n + j];
        for l in 0..j {
            d -= a[j * n + l] * a[j * n + l];
        }
        // `!(d > 0)` also rejects NaN.
        if !(d > 0.0 && d.is_finite()) {
            return None;
        }
        let ljj = d.sqrt();
        a[j * n + j] = ljj;
        logdet += 2.0 * ljj.ln();
        for i in j + 1..n {
            let mut s = a[i * n + j];
            for l in 0..j {
                s -= a[i * n + l] * a[j * n + l];
            }
            a[i * n + j] = s / ljj;
        }
        for i in 0..j {
            a[i * n + j] = 0.0;
        }
    }
    Some(logdet)
}

/// Solves `L y = b` in place (`L` from [`cholesky`]) for the vector `b` of length `n`.
pub(crate) fn solve_lower(l: &[f64], n: usize, b: &mut [f64]) {
    for i in 0..n {
        let mut s = b[i];
        for j in 0..i {
            s -= l[i * n + j] * b[j];
        }
        b[i] = s / l[i * n + i];
    }
}

/// Solves `(L Lᵀ) X = B` in place, `B` being `n × ncols` row-major.
pub(crate) fn chol_solve(l: &[f64], n: usize, b: &mut [f64], ncols: usize) {
    // Forward substitution L Y = B, all columns at once (row operations).
    for i in 0..n {
        for j in 0..i {
            let lij = l[i * n + j];
            if lij == 0.0 {
                continue;
            }
            let (head, tail) = b.split_at_mut(i * ncols);
            let bj = &head[j * ncols..(j + 1) * ncols];
            for (bi, bjc) in tail[..ncols].iter_mut().zip(bj) {
                *bi -= lij * bjc;
            }
        }
        let inv = 1.0 / l[i * n + i];
        for v in &mut b[i * ncols..(i + 1) * ncols] {
            *v *= inv;
        }
    }
    // Back substitution Lᵀ X = Y.
    for i in (0..n).rev() {
        for j in i + 1..n {
            let lji = l[j * n + i];
            if lji == 0.0 {
                continue;
            }
            let (head, tail) = b.split_at_mut(j * ncols);
            let bj = &tail[..ncols];
            for (bi, bjc) in head[i * ncols..(i + 1) * ncols].iter_mut().zip(bj) {
                *bi -= lji * bjc;
            }
        }
        let inv = 1.0 / l[i * n + i];
        for v in &mut b[i * ncols..(i + 1) * ncols] {
            *v *= inv;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_solve_recovers_rhs() {
        let a = [4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 2.0];
        let mut l = a;
        let logdet = cholesky(&mut l, 3).unwrap();
        let det = 4.0 * (3.0 * 2.0 - 0.04) - 1.0 * (2.0 - 0.1) + 0.5 * (0.2 - 1.5);
        assert!((logdet - f64::ln(det)).abs() < 1e-14);
        let x = [1.0, -2.0, 0.5, 3.0, 0.25, -1.0];
        let mut b = [0.0; 6];
        mul(&a, &x, &mut b, 3, 3, 2);
        chol_solve(&l, 3, &mut b, 2);
        for (bi, xi) in b.iter().zip(&x) {
            assert!((bi - xi).abs() < 1e-14);
        }
        let mut not_pd = [1.0, 2.0, 2.0, 1.0];
        assert!(cholesky(&mut not_pd, 2).is_none());
    }

    /// A symmetrised matrix comes back from its packed lower triangle bit for bit, and the
    /// triangle is all that is stored.
    #[test]
    fn a_symmetric_matrix_survives_packing() {
        for n in 1..=10 {
            let mut a: Vec<f64> = (0..n * n).map(|i| (i as f64 * 0.7).sin() / 3.0).collect();
            symmetrize(&mut a, n);
            let mut packed = vec![f64::NAN; triangle_len(n) + 1];
            pack_lower(&a, n, &mut packed);
            assert!(
                packed[triangle_len(n)].is_nan(),
                "n = {n}: wrote past the triangle"
            );
            let mut back = vec![f64::NAN; n * n];
            unpack_symmetric(&packed[..triangle_len(n)], n, &mut back);
            assert_eq!(back, a, "n = {n}");
        }
    }

    /// Against the textbook triple loop, in the order the kernels keep (terms in increasing
    /// inner index): every inner dimension of the constant kernels and beyond, column counts
    /// with and without a tail of fewer than four, zeros in `a`, both `mul` and `mul_add`.
    #[test]
    fn products_equal_the_triple_loop_bit_for_bit() {
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let v = (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
            // A quarter of the entries zero, as in the structured Jacobians.
            if state.is_multiple_of(4) { 0.0 } else { v }
        };
        for k in 0..=13 {
            for n in [1, 3, 4, 7, 8, 12, 20, 61] {
                let m = 3;
                let a: Vec<f64> = (0..m * k).map(|_| next()).collect();
                let b: Vec<f64> = (0..k * n).map(|_| next()).collect();
                let c0: Vec<f64> = (0..m * n).map(|_| next()).collect();
                let alpha = -0.75;
                let (mut c, mut d) = (c0.clone(), c0.clone());
                mul(&a, &b, &mut c, m, k, n);
                mul_add(&a, &b, &mut d, m, k, n, alpha);
                for i in 0..m {
                    for j in 0..n {
                        let (mut s, mut t) = (0.0, c0[i * n + j]);
                        for l in 0..k {
                            s += a[i * k + l] * b[l * n + j];
                            t += alpha * a[i * k + l] * b[l * n + j];
                        }
                        let at = format!("k = {k}, n = {n}, ({i}, {j})");
                        assert_eq!(c[i * n + j], s, "mul, {at}");
                        assert_eq!(d[i * n + j], t, "mul_add, {at}");
                    }
                }
            }
        }
    }
}
