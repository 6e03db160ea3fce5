//! Chi-square quantiles for innovation gates.
//!
//! Written by hand because the gate needs only a handful of quantiles of small degrees of
//! freedom; the statistics crates that offer them pull in a second linear-algebra stack.

/// Inverse of the standard normal CDF (Acklam's rational approximation, |error| < 1.2e-9).
pub fn normal_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.383577518672690e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    const B: [f64; 5] = [
        -5.447609879822406e1,
        1.615858368580409e2,
        -1.556989798598866e2,
        6.680131188771972e1,
        -1.328068155288572e1,
    ];
    const C: [f64; 6] = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    const D: [f64; 4] = [
        7.784695709041462e-3,
        3.224671290700398e-1,
        2.445134137142996,
        3.754408661907416,
    ];
    let p = p.clamp(1e-300, 1.0 - 1e-16);
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    if p < 0.02425 {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - 0.02425 {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

/// Chi-square quantile for `dof` degrees of freedom (Wilson-Hilferty; within about 1% for
/// dof >= 2 at the probabilities used for gating, exact formula for dof 1 and 2).
pub fn chi2_quantile(p: f64, dof: usize) -> f64 {
    match dof {
        0 => 0.0,
        1 => normal_quantile(0.5 + 0.5 * p).powi(2),
        2 => -2.0 * (1.0 - p).ln(),
        _ => {
            let k = dof as f64;
            let z = normal_quantile(p);
            let c = 2.0 / (9.0 * k);
            k * (1.0 - c + z * c.sqrt()).powi(3)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_quantiles() {
        assert!((normal_quantile(0.975) - 1.959964).abs() < 1e-6);
        assert!((chi2_quantile(0.95, 1) - 3.841459).abs() < 1e-5);
        assert!((chi2_quantile(0.95, 2) - 5.991465).abs() < 1e-5);
        // Table values: chi2(0.95, 3) = 7.814728, chi2(0.99, 6) = 16.811894, chi2(0.95, 45) = 61.656233.
        assert!((chi2_quantile(0.95, 3) / 7.814728 - 1.0).abs() < 0.01);
        assert!((chi2_quantile(0.99, 6) / 16.811894 - 1.0).abs() < 0.01);
        assert!((chi2_quantile(0.95, 45) / 61.656233 - 1.0).abs() < 0.002);
        assert!((chi2_quantile(0.025, 45) / 28.366 - 1.0).abs() < 0.003);
    }
}
