//! The distributions the learner and the evaluation need: the regularised
//! incomplete beta function, Beta quantiles, and Student's t for paired tests.

/// The regularised incomplete beta function I_x(a, b), by the continued
/// fraction of Numerical Recipes (Lentz's method), for a, b > 0.
pub fn incomplete_beta(a: f64, b: f64, x: f64) -> f64 {
    if !(a > 0.0 && b > 0.0) || x.is_nan() {
        return f64::NAN;
    }
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let ln_front = ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln();
    let front = ln_front.exp();
    // The fraction converges fast on this side of the mean; use the symmetry on the other.
    if x < (a + 1.0) / (a + b + 2.0) {
        front * beta_fraction(a, b, x) / a
    } else {
        1.0 - front * beta_fraction(b, a, 1.0 - x) / b
    }
}

fn beta_fraction(a: f64, b: f64, x: f64) -> f64 {
    const TINY: f64 = 1e-300;
    let floor = |v: f64| if v.abs() < TINY { TINY } else { v };
    // One step of the modified Lentz method: c and d updated by the coefficient, the factor for h returned.
    let lentz = |aa: f64, c: &mut f64, d: &mut f64| -> f64 {
        *d = 1.0 / floor(1.0 + aa * *d);
        *c = floor(1.0 + aa / *c);
        *d * *c
    };
    let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
    let mut c = 1.0;
    let mut d = 1.0 / floor(1.0 - qab * x / qap);
    let mut h = d;
    for m in 1..10_000 {
        let m = f64::from(m);
        let m2 = 2.0 * m;
        h *= lentz(m * (b - m) * x / ((qam + m2) * (a + m2)), &mut c, &mut d);
        let del = lentz(-(a + m) * (qab + m) * x / ((a + m2) * (qap + m2)), &mut c, &mut d);
        h *= del;
        if (del - 1.0).abs() < 1e-15 {
            break;
        }
    }
    h
}

/// ln Γ(x) for x > 0 (Lanczos, g = 7, nine terms: some 15 digits).
pub fn ln_gamma(x: f64) -> f64 {
    const G: [f64; 9] = [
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
    if x < 0.5 {
        // Reflection.
        return (std::f64::consts::PI / (std::f64::consts::PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut sum = G[0];
    for (i, g) in G.iter().enumerate().skip(1) {
        sum += g / (x + i as f64);
    }
    let t = x + 7.5;
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + sum.ln()
}

/// The `q` quantile of Beta(a, b), by bisection on the incomplete beta function.
pub fn beta_quantile(a: f64, b: f64, q: f64) -> f64 {
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if incomplete_beta(a, b, mid) < q {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// P(T > t) for Student's t with `dof` degrees of freedom.
pub fn t_upper_tail(t: f64, dof: f64) -> f64 {
    if !t.is_finite() {
        return if t > 0.0 { 0.0 } else { 1.0 };
    }
    let tail = 0.5 * incomplete_beta(dof / 2.0, 0.5, dof / (dof + t * t));
    if t >= 0.0 { tail } else { 1.0 - tail }
}

/// The two-sided 95 % critical value of Student's t with `dof` degrees of freedom.
pub fn t_critical_95(dof: f64) -> f64 {
    let (mut lo, mut hi) = (0.0, 100.0);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if t_upper_tail(mid, dof) > 0.025 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// A paired comparison of two samples on the same seeds.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PairedTest {
    /// Pairs.
    pub n: usize,
    /// Mean of the differences (first minus second).
    pub mean_difference: f64,
    /// Its 95 % interval (Student's t).
    pub mean_difference_ci95: (f64, f64),
    /// The t statistic.
    pub t: f64,
    /// P(a difference this large or larger | no difference): the one-sided p-value for "first beats second".
    pub p_one_sided: f64,
    /// The two-sided p-value.
    pub p_two_sided: f64,
}

/// Student's paired t-test of `first` against `second` (same length, same seeds).
pub fn paired_t_test(first: &[f64], second: &[f64]) -> PairedTest {
    let diffs: Vec<f64> = first.iter().zip(second).map(|(a, b)| a - b).collect();
    let n = diffs.len();
    let nf = n as f64;
    let mean = if n > 0 { diffs.iter().sum::<f64>() / nf } else { 0.0 };
    let var = if n > 1 { diffs.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / (nf - 1.0) } else { 0.0 };
    let se = (var / nf.max(1.0)).sqrt();
    let dof = (nf - 1.0).max(1.0);
    let t = if se > 0.0 {
        mean / se
    } else if mean > 0.0 {
        f64::INFINITY
    } else if mean < 0.0 {
        f64::NEG_INFINITY
    } else {
        0.0
    };
    let half = t_critical_95(dof) * se;
    let p_one_sided = if n > 1 { t_upper_tail(t, dof) } else { 1.0 };
    let p_two_sided = if n > 1 { (2.0 * t_upper_tail(t.abs(), dof)).min(1.0) } else { 1.0 };
    PairedTest {
        n,
        mean_difference: mean,
        mean_difference_ci95: (mean - half, mean + half),
        t,
        p_one_sided,
        p_two_sided,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Known values: I_x(1, 1) = x, I_0.5(a, a) = 0.5, I_x(2, 1) = x², ln Γ(5) = ln 24.
    #[test]
    fn incomplete_beta_known_values() {
        assert!((incomplete_beta(1.0, 1.0, 0.3) - 0.3).abs() < 1e-12);
        assert!((incomplete_beta(7.5, 7.5, 0.5) - 0.5).abs() < 1e-12);
        assert!((incomplete_beta(2.0, 1.0, 0.6) - 0.36).abs() < 1e-12);
        assert!((ln_gamma(5.0) - 24f64.ln()).abs() < 1e-12);
        assert!((beta_quantile(2.0, 1.0, 0.25) - 0.5).abs() < 1e-9);
    }

    /// Student's t: the 95 % critical values of 10 and 1000 degrees of freedom from the tables.
    #[test]
    fn t_critical_values_match_the_tables() {
        assert!((t_critical_95(10.0) - 2.228).abs() < 1e-3);
        assert!((t_critical_95(1000.0) - 1.962).abs() < 1e-3);
        assert!((t_upper_tail(0.0, 5.0) - 0.5).abs() < 1e-12);
    }

    /// A constant improvement of one with some spread is significant; identical samples are not.
    #[test]
    fn paired_test_cases() {
        let a = [3.0, 1.0, 2.0, 4.0, 2.0, 3.0];
        let b = [2.0, 0.5, 0.5, 3.0, 1.0, 2.5];
        let t = paired_t_test(&a, &b);
        assert!((t.mean_difference - 0.9166666666666666).abs() < 1e-12);
        assert!(t.p_one_sided < 0.01 && t.mean_difference_ci95.0 > 0.0, "{t:?}");
        let same = paired_t_test(&a, &a);
        assert_eq!((same.mean_difference, same.p_one_sided), (0.0, 0.5));
    }
}
