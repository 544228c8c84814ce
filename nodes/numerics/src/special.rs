//! Special functions shared by the changepoint detectors (BOCPD's Student-t predictive) and the
//! report's statistics (the regularised incomplete beta of Welch's t), so that both use one
//! implementation.

/// `ln Gamma(x)` for x > 0 (and by reflection below 0.5): Lanczos' approximation (g = 7, 9
/// terms), relative error about 1e-15. The series is summed as `a += G[i] / (x + i)` for i = 1..8
/// in that order: BOCPD's detections, and so a run's changepoint files, depend on its last bits.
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
        // Reflection: Gamma(x) Gamma(1 - x) = pi / sin(pi x).
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let t = x + 7.5;
    let mut a = G[0];
    for (i, g) in G.iter().enumerate().skip(1) {
        a += g / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ln_gamma_at_known_points() {
        // Gamma(1) = Gamma(2) = 1, Gamma(0.5) = sqrt(pi), Gamma(5) = 24, Gamma(0.25) by
        // reflection = 3.625609908221908 (Abramowitz and Stegun, table 6.1).
        assert!(ln_gamma(1.0).abs() < 1e-12);
        assert!(ln_gamma(2.0).abs() < 1e-12);
        assert!((ln_gamma(0.5) - std::f64::consts::PI.sqrt().ln()).abs() < 1e-12);
        assert!((ln_gamma(5.0) - 24f64.ln()).abs() < 1e-12);
        assert!((ln_gamma(0.25) - 3.625_609_908_221_908_f64.ln()).abs() < 1e-12);
    }
}
