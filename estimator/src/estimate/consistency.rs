//! The consistency check of an estimate (issue #10): per noise class, the normalised innovation
//! squared of the sensors' outputs against its χ² band, and the pseudo attitude's on its own.
//!
//! At a fit that explains the data, each `ν_kᵀ S_k⁻¹ ν_k` is χ² with `m_k` degrees of freedom
//! and the innovations are independent, so a class's sum is χ² with `Σ m_k` degrees of freedom.
//! Outside the central 99.9 % of that distribution the class's noise model does not fit the
//! data: too large, the innovations are bigger than the filter expects (a magnetic disturbance,
//! a vibration the noise does not cover, a wrong phase); too small, they are smaller (the noise
//! is overestimated and the reported σ are too pessimistic).

use super::noise::NoiseClass;

/// The central probability of the band.
pub const BAND_PROBABILITY: f64 = 0.999;
/// The standard normal quantile of `(1 + BAND_PROBABILITY) / 2`.
const BAND_Z: f64 = 3.290_526_731_491_926;

/// `χ²_d` quantile at the standard normal quantile `z` (Wilson–Hilferty: `(χ²/d)^(1/3)` is
/// nearly normal with mean `1 − 2/(9d)` and variance `2/(9d)`; within 1 % of the exact quantile
/// for `d ≥ 30` in the 99.9 % tails, within 10 % for `d ≥ 3`).
pub fn chi2_quantile(dof: f64, z: f64) -> f64 {
    let v = 2.0 / (9.0 * dof);
    dof * (1.0 - v + z * v.sqrt()).max(0.0).powi(3)
}

/// `ln Γ(a)`, `a > 0` (Lanczos, g = 7, 9 terms: about 15 significant digits).
fn ln_gamma(a: f64) -> f64 {
    const G: f64 = 7.0;
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if a < 0.5 {
        // Reflection.
        let pi = std::f64::consts::PI;
        return (pi / (pi * a).sin()).ln() - ln_gamma(1.0 - a);
    }
    let x = a - 1.0;
    let t = x + G + 0.5;
    let sum = C[1..]
        .iter()
        .enumerate()
        .fold(C[0], |s, (i, c)| s + c / (x + i as f64 + 1.0));
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + sum.ln()
}

/// The regularised upper incomplete gamma function `Q(a, x)`: the series of `P` below
/// `x = a + 1`, the continued fraction of `Q` (modified Lentz) above, so that tiny tails keep
/// their relative precision.
fn gamma_q(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 1.0;
    }
    let prefix = (a * x.ln() - x - ln_gamma(a)).exp();
    if x < a + 1.0 {
        let (mut term, mut sum, mut n) = (1.0 / a, 1.0 / a, a);
        while term.abs() > 1e-16 * sum.abs() {
            n += 1.0;
            term *= x / n;
            sum += term;
        }
        return (1.0 - prefix * sum).max(0.0);
    }
    let tiny = 1e-300;
    let mut b = x + 1.0 - a;
    let mut c = 1.0 / tiny;
    let mut d = 1.0 / b;
    let mut h = d;
    for i in 1..10_000 {
        let an = -(i as f64) * (i as f64 - a);
        b += 2.0;
        d = an * d + b;
        if d.abs() < tiny {
            d = tiny;
        }
        c = b + an / c;
        if c.abs() < tiny {
            c = tiny;
        }
        d = 1.0 / d;
        let delta = d * c;
        h *= delta;
        if (delta - 1.0).abs() < 1e-16 {
            break;
        }
    }
    prefix * h
}

/// `P(χ²_dof > x)`.
pub fn chi2_survival(dof: f64, x: f64) -> f64 {
    gamma_q(0.5 * dof, 0.5 * x)
}

/// The `x` with `P(χ²_dof > x) = p` (bisection to 1e-12 relative), for the small tail
/// probabilities of gating where the Wilson–Hilferty approximation is not good enough.
pub fn chi2_upper_quantile(dof: f64, p: f64) -> f64 {
    let (mut lo, mut hi) = (0.0f64, dof.max(1.0));
    while chi2_survival(dof, hi) > p {
        hi *= 2.0;
    }
    while hi - lo > 1e-12 * hi {
        let mid = 0.5 * (lo + hi);
        if chi2_survival(dof, mid) > p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// One class's check.
#[derive(Debug, Clone, PartialEq)]
pub struct ClassConsistency {
    pub class: NoiseClass,
    /// Samples of the class with at least one measurement.
    pub samples: usize,
    /// `Σ m_k`.
    pub dof: usize,
    /// `Σ ν_kᵀ S_k⁻¹ ν_k`.
    pub nis: f64,
    /// The 99.9 % band of `nis`.
    pub lower: f64,
    pub upper: f64,
}

impl ClassConsistency {
    pub fn new(class: NoiseClass, samples: usize, nis: f64, dof: usize) -> Self {
        let d = dof as f64;
        Self {
            class,
            samples,
            dof,
            nis,
            lower: chi2_quantile(d, -BAND_Z),
            upper: chi2_quantile(d, BAND_Z),
        }
    }

    /// `nis / dof`: about 1 at a consistent fit.
    pub fn mean(&self) -> f64 {
        self.nis / self.dof as f64
    }

    pub fn within(&self) -> bool {
        self.nis >= self.lower && self.nis <= self.upper
    }

    /// A sentence for a class outside its band.
    pub fn warning(&self) -> Option<String> {
        if self.within() {
            return None;
        }
        let (side, meaning) = if self.nis > self.upper {
            (
                "above",
                "the innovations are larger than the filter expects (a disturbance, vibration \
                 or motion the model does not cover)",
            )
        } else {
            (
                "below",
                "the innovations are smaller than the filter expects (the noise is \
                 overestimated, so the reported σ are pessimistic)",
            )
        };
        Some(format!(
            "noise class `{}`: the normalised innovations average {:.2} per degree of freedom, \
             {side} their 99.9 % band [{:.2}, {:.2}]: {meaning}",
            self.class,
            self.mean(),
            self.lower / self.dof as f64,
            self.upper / self.dof as f64,
        ))
    }
}

/// The check of every class that has measurements.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Consistency {
    /// The measured outputs (the sensors), per noise class.
    pub classes: Vec<ClassConsistency>,
    /// The pseudo attitude, all its samples together. Its σ is at least a conservative 1°, so it
    /// normally lies below its band; above it the skis did not follow the hill's geometry as the
    /// phases and the hill say.
    pub pseudo: Option<ClassConsistency>,
    /// A definition's pseudo readings (`#[observed(pseudo(...))]`, such as `imu_9d_nav`'s
    /// position) with the outputs' names: above its band, the state they bound strays further
    /// than their declared σ allows.
    pub declared: Option<(ClassConsistency, Vec<&'static str>)>,
}

impl Consistency {
    /// A sentence for every class outside its band, and for a pseudo attitude above its band.
    pub fn warnings(&self) -> Vec<String> {
        let mut w: Vec<String> = self.classes.iter().filter_map(|c| c.warning()).collect();
        if let Some(p) = &self.pseudo
            && p.nis > p.upper
        {
            w.push(format!(
                "the pseudo attitude: the normalised innovations average {:.2} per degree of \
                 freedom, above their 99.9 % band [{:.2}, {:.2}]: the skis did not follow the \
                 hill's geometry as assumed (check γ and α of the hill and the phases)",
                p.mean(),
                p.lower / p.dof as f64,
                p.upper / p.dof as f64
            ));
        }
        if let Some((p, names)) = &self.declared
            && p.nis > p.upper
        {
            w.push(format!(
                "the model's pseudo readings of {}: the normalised innovations average {:.2} per \
                 degree of freedom, above their 99.9 % band [{:.2}, {:.2}]: what they bound \
                 strays further than the σ the model declares for them",
                names.join(", "),
                p.mean(),
                p.lower / p.dof as f64,
                p.upper / p.dof as f64
            ));
        }
        w
    }

    /// `Σ nis / Σ dof` over all classes of the sensors.
    pub fn overall(&self) -> f64 {
        let (nis, dof) = self
            .classes
            .iter()
            .fold((0.0, 0usize), |(n, d), c| (n + c.nis, d + c.dof));
        if dof == 0 { 1.0 } else { nis / dof as f64 }
    }

    pub fn all_within(&self) -> bool {
        self.classes.iter().all(ClassConsistency::within)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Exact quantiles from `scipy.stats.chi2.ppf`.
    #[test]
    fn wilson_hilferty_matches_exact_quantiles() {
        // (dof, p, exact quantile)
        let table = [
            (30.0, 0.9995, 62.162),
            (30.0, 0.0005, 10.804),
            (100.0, 0.9995, 153.167),
            (100.0, 0.0005, 59.896),
            (13500.0, 0.9995, 14047.249),
            (13500.0, 0.0005, 12965.854),
            (10.0, 0.9995, 31.420),
        ];
        for (d, p, exact) in table {
            let z = if p > 0.5 { BAND_Z } else { -BAND_Z };
            let q = chi2_quantile(d, z);
            let tol = if d >= 30.0 { 0.01 } else { 0.02 };
            assert!(
                (q / exact - 1.0).abs() < tol,
                "χ²({p}, {d}): {q} vs {exact}"
            );
        }
    }

    /// Against closed forms (two degrees of freedom: `e^{−x/2}`) and `scipy.stats.chi2`.
    #[test]
    fn chi2_tails_match_closed_forms_and_tables() {
        for x in [0.1, 2.0, 30.0, 200.0] {
            let exact = (-0.5f64 * x).exp();
            assert!((chi2_survival(2.0, x) / exact - 1.0).abs() < 1e-12, "{x}");
        }
        assert!((chi2_upper_quantile(2.0, 1e-7) / (-2.0 * 1e-7f64.ln()) - 1.0).abs() < 1e-10);
        // (dof, p, scipy.stats.chi2.isf(p, dof))
        for (d, p, exact) in [
            (1.0, 1e-7, 28.373_987_361_779_154),
            (3.0, 1e-3, 16.266_236_196_238_13),
            (3.0, 1e-2, 11.344_866_730_144_368),
            (3.0, 1e-7, 35.405_751_579_937_27),
            (6.0, 1e-3, 22.457_744_484_825_323),
        ] {
            let q = chi2_upper_quantile(d, p);
            assert!(
                (q / exact - 1.0).abs() < 1e-9,
                "χ²_{d} upper {p}: {q} vs {exact}"
            );
        }
    }

    /// A definition's pseudo readings above their band are named in their own sentence, not as
    /// the pseudo attitude of a hill; within it, nothing is said.
    #[test]
    fn pseudo_readings_above_their_band_are_reported_by_name() {
        let within = ClassConsistency::new(NoiseClass::Track, 60, 182.0, 180);
        let above = ClassConsistency::new(NoiseClass::Track, 60, 400.0, 180);
        let names = vec!["pos_n", "pos_e", "pos_d"];
        let check = |c: ClassConsistency| Consistency {
            declared: Some((c, names.clone())),
            ..Consistency::default()
        };
        assert!(check(within).warnings().is_empty());
        let w = check(above).warnings();
        assert_eq!(w.len(), 1);
        assert!(
            w[0].starts_with("the model's pseudo readings of pos_n, pos_e, pos_d: the normalised innovations average 2.22 per degree of freedom"),
            "{}",
            w[0]
        );
        assert!(!w[0].contains("hill"));
    }

    #[test]
    fn a_class_far_above_its_band_is_reported() {
        let ok = ClassConsistency::new(NoiseClass::Flight, 300, 905.0, 900);
        assert!(ok.within() && ok.warning().is_none());
        let high = ClassConsistency::new(NoiseClass::Track, 600, 2400.0, 1800);
        assert!(!high.within());
        let w = high.warning().unwrap();
        assert!(
            w.contains("`track`") && w.contains("1.33") && w.contains("above"),
            "{w}"
        );
        let low = ClassConsistency::new(NoiseClass::Still, 2000, 3000.0, 6000);
        assert!(low.warning().unwrap().contains("below"));
    }
}
