//! Small statistics used by the workflow: χ² tail probabilities, AICc, batch means, weighted fits.

use statrs::distribution::{ChiSquared, ContinuousCDF};

/// Serde for f64 values that may be infinite or NaN (an undetermined σ, an AICc with too few points):
/// JSON has no such numbers, so they are written as `null` and read back as NaN.
pub mod non_finite_as_null {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        if v.is_finite() { s.serialize_f64(*v) } else { s.serialize_none() }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }
}

/// P(χ²_dof ≥ x): the probability that noise alone gives a misfit at least this large.
pub fn chi2_p_value(x: f64, dof: usize) -> f64 {
    if dof == 0 {
        return if x <= 1e-12 { 1.0 } else { 0.0 };
    }
    match ChiSquared::new(dof as f64) {
        Ok(d) => 1.0 - d.cdf(x.max(0.0)),
        Err(_) => f64::NAN,
    }
}

/// Small-sample Akaike criterion for a Gaussian likelihood with known σ: χ² + 2k + 2k(k+1)/(n−k−1);
/// infinite when there are too few points for k parameters.
pub fn aicc(chi2: f64, k: usize, n: usize) -> f64 {
    if k + 1 >= n {
        return f64::INFINITY;
    }
    chi2 + 2.0 * k as f64 + 2.0 * (k * (k + 1)) as f64 / (n - k - 1) as f64
}

/// Means of `batches` contiguous, equal batches of `x` (the last one takes the remainder).
pub fn batch_means(x: &[f64], batches: usize) -> Vec<f64> {
    if x.is_empty() || batches == 0 {
        return Vec::new();
    }
    let b = batches.min(x.len());
    let len = x.len() / b;
    (0..b)
        .map(|k| {
            let s = &x[k * len..if k + 1 == b { x.len() } else { (k + 1) * len }];
            s.iter().sum::<f64>() / s.len() as f64
        })
        .collect()
}

/// Standard error of the mean from batch means: sd(batch means)/√B (0 with fewer than two batches).
pub fn standard_error(batch_means: &[f64]) -> f64 {
    let n = batch_means.len();
    if n < 2 {
        return 0.0;
    }
    let m = batch_means.iter().sum::<f64>() / n as f64;
    let var = batch_means.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (n - 1) as f64;
    (var / n as f64).sqrt()
}

/// Weighted least squares of y on the columns of `x` (σ per point); returns (coefficients, χ²).
/// Solved by the normal equations (at most 2 columns here).
pub fn weighted_lsq(x: &[Vec<f64>], y: &[f64], sigma: &[f64]) -> (Vec<f64>, f64) {
    let k = x.len();
    let n = y.len();
    let mut a = vec![vec![0.0; k]; k];
    let mut b = vec![0.0; k];
    for i in 0..n {
        let w = 1.0 / (sigma[i] * sigma[i]);
        for r in 0..k {
            b[r] += w * x[r][i] * y[i];
            for c in 0..k {
                a[r][c] += w * x[r][i] * x[c][i];
            }
        }
    }
    let coef = match k {
        1 => vec![if a[0][0] != 0.0 { b[0] / a[0][0] } else { 0.0 }],
        2 => {
            let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
            if det == 0.0 { vec![0.0, 0.0] } else { vec![(b[0] * a[1][1] - b[1] * a[0][1]) / det, (a[0][0] * b[1] - a[1][0] * b[0]) / det] }
        }
        _ => panic!("weighted_lsq supports 1 or 2 columns"),
    };
    let chi2 = (0..n)
        .map(|i| {
            let f: f64 = (0..k).map(|r| coef[r] * x[r][i]).sum();
            ((y[i] - f) / sigma[i]).powi(2)
        })
        .sum();
    (coef, chi2)
}

/// Golden-section minimisation of `f` on \[lo, hi\].
pub fn golden_min(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64, iters: usize) -> f64 {
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let mut c = hi - g * (hi - lo);
    let mut d = lo + g * (hi - lo);
    let (mut fc, mut fd) = (f(c), f(d));
    for _ in 0..iters {
        if fc < fd {
            hi = d;
            d = c;
            fd = fc;
            c = hi - g * (hi - lo);
            fc = f(c);
        } else {
            lo = c;
            c = d;
            fc = fd;
            d = lo + g * (hi - lo);
            fd = f(d);
        }
    }
    0.5 * (lo + hi)
}

/// `v` to `digits` significant digits (the fitted values written into scenes and probed).
pub fn round_sig(v: f64, digits: i32) -> f64 {
    if v == 0.0 || !v.is_finite() {
        return v;
    }
    let scale = 10f64.powi(digits - 1 - v.abs().log10().floor() as i32);
    (v * scale).round() / scale
}

/// Mean of |x| (NaN for no values).
pub fn mean_abs(x: &[f64]) -> f64 {
    x.iter().map(|v| v.abs()).sum::<f64>() / x.len() as f64
}

/// Cosine of the angle between two vectors (0 if either is zero).
pub fn cosine(a: &[f64], b: &[f64]) -> f64 {
    let ab: f64 = a.iter().zip(b).map(|(x, y)| x * y).sum();
    let aa: f64 = a.iter().map(|x| x * x).sum();
    let bb: f64 = b.iter().map(|x| x * x).sum();
    if aa == 0.0 || bb == 0.0 { 0.0 } else { ab / (aa * bb).sqrt() }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_abs_averages_magnitudes() {
        assert_eq!(mean_abs(&[1.0, -3.0, 0.5, -0.5]), 1.25);
        assert!(mean_abs(&[]).is_nan());
    }

    #[test]
    fn chi2_tail_matches_known_quantiles() {
        // χ²_5 at 11.0705 has upper tail 0.05; χ²_1 at 3.8415 too
        assert!((chi2_p_value(11.0705, 5) - 0.05).abs() < 1e-4);
        assert!((chi2_p_value(3.8415, 1) - 0.05).abs() < 1e-4);
    }

    #[test]
    fn weighted_lsq_recovers_a_line_and_golden_finds_a_parabola_minimum() {
        let x0 = vec![1.0; 4];
        let x1 = vec![0.0, 1.0, 2.0, 3.0];
        let y: Vec<f64> = x1.iter().map(|x| 2.0 + 0.5 * x).collect();
        let (c, chi2) = weighted_lsq(&[x0, x1], &y, &[1.0; 4]);
        assert!((c[0] - 2.0).abs() < 1e-12 && (c[1] - 0.5).abs() < 1e-12 && chi2 < 1e-20);
        let m = golden_min(|x| (x - 0.3).powi(2), 0.0, 1.0, 60);
        assert!((m - 0.3).abs() < 1e-9);
        assert_eq!(aicc(1.0, 1, 2), f64::INFINITY);
        assert!((aicc(1.0, 1, 5) - (1.0 + 2.0 + 4.0 / 3.0)).abs() < 1e-12);
    }

    #[test]
    fn batch_means_and_standard_error() {
        let x = [1.0, 3.0, 2.0, 4.0, 3.0, 5.0];
        assert_eq!(batch_means(&x, 3), vec![2.0, 3.0, 4.0]);
        assert!((standard_error(&[2.0, 3.0, 4.0]) - (1.0f64 / 3.0).sqrt()).abs() < 1e-12);
    }
}
