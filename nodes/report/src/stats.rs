//! The statistics of the paper's evaluation (SPEC section 5).

/// The result of a two-sided Wilcoxon rank-sum test.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RankSum {
    /// The standardised rank sum of the first sample (positive: the first sample is larger).
    pub statistic: f64,
    /// Two-sided p-value.
    pub p_value: f64,
}

/// Ranks from 1, ties sharing their average rank.
pub fn ranks(values: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..values.len()).collect();
    order.sort_by(|&a, &b| values[a].total_cmp(&values[b]));
    let mut r = vec![0.0; values.len()];
    let mut i = 0;
    while i < order.len() {
        let mut j = i;
        while j + 1 < order.len() && values[order[j + 1]] == values[order[i]] {
            j += 1;
        }
        let average = (i + j) as f64 / 2.0 + 1.0;
        for &k in &order[i..=j] {
            r[k] = average;
        }
        i = j + 1;
    }
    r
}

/// SciPy's `scipy.stats.ranksums(x, y)`: the rank sum of `x` in the pooled sample, standardised
/// with the normal approximation `(s - n1 (n1 + n2 + 1) / 2) / sqrt(n1 n2 (n1 + n2 + 1) / 12)`
/// (ties get average ranks; no tie or continuity correction, as SciPy), two-sided p-value.
/// `None` when a sample is empty.
pub fn rank_sum(x: &[f64], y: &[f64]) -> Option<RankSum> {
    let (n1, n2) = (x.len() as f64, y.len() as f64);
    if x.is_empty() || y.is_empty() {
        return None;
    }
    let pooled: Vec<f64> = x.iter().chain(y).copied().collect();
    let r = ranks(&pooled);
    let s: f64 = r[..x.len()].iter().sum();
    let expected = n1 * (n1 + n2 + 1.0) / 2.0;
    let z = (s - expected) / (n1 * n2 * (n1 + n2 + 1.0) / 12.0).sqrt();
    Some(RankSum {
        statistic: z,
        p_value: 2.0 * normal_sf(z.abs()),
    })
}

/// `P(Z > z)` for a standard normal: `erfc(z / sqrt 2) / 2`.
pub fn normal_sf(z: f64) -> f64 {
    0.5 * erfc(z / std::f64::consts::SQRT_2)
}

/// The complementary error function: Chebyshev fit of Numerical Recipes' `erfcc`, fractional
/// error below 1.2e-7 everywhere (enough for p-values of any size).
pub fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let poly = -z * z - 1.265_512_23
        + t * (1.000_023_68
            + t * (0.374_091_96
                + t * (0.096_784_18
                    + t * (-0.186_288_06
                        + t * (0.278_868_07
                            + t * (-1.135_203_98
                                + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77))))))));
    let r = t * poly.exp();
    if x >= 0.0 { r } else { 2.0 - r }
}

/// The `q`-quantile (0..=1) with linear interpolation between order statistics (NumPy's
/// default); NaN for no values.
pub fn quantile(values: &[f64], q: f64) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let pos = q.clamp(0.0, 1.0) * (v.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    v[lo] + (v[hi] - v[lo]) * (pos - lo as f64)
}

/// Median.
pub fn median(values: &[f64]) -> f64 {
    quantile(values, 0.5)
}

/// Exponential moving average with weight `alpha` on each new value: `m_0 = x_0`,
/// `m_t = alpha x_t + (1 - alpha) m_t-1`.
pub fn ema(values: &[f64], alpha: f64) -> Vec<f64> {
    let mut out = Vec::with_capacity(values.len());
    for &x in values {
        let next = match out.last() {
            None => x,
            Some(&m) => alpha * x + (1.0 - alpha) * m,
        };
        out.push(next);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * b.abs()
    }

    #[test]
    fn rank_sum_equals_scipy() {
        // scipy.stats.ranksums (SciPy 1.17.1) on these samples.
        let r = rank_sum(&[1.0, 2.0, 3.0, 4.0, 5.0], &[3.0, 4.0, 5.0, 6.0, 7.0, 8.0]).unwrap();
        assert!(close(r.statistic, -1.917_028_951_268_081_4, 1e-12), "{r:?}");
        assert!(close(r.p_value, 0.055_234_253_718_063_83, 1e-6), "{r:?}");
        // With ties (0.15 three times, across both samples).
        let r = rank_sum(
            &[0.12, 0.15, 0.15, 0.20, 0.11, 0.30, 0.25],
            &[0.05, 0.15, 0.02, 0.01, 0.08],
        )
        .unwrap();
        assert!(close(r.statistic, 2.354_794_034_529_335_4, 1e-12), "{r:?}");
        assert!(close(r.p_value, 0.018_532_974_877_026_55, 1e-6), "{r:?}");
        assert!(rank_sum(&[], &[1.0]).is_none());
    }

    #[test]
    fn ranks_share_ties() {
        assert_eq!(ranks(&[3.0, 1.0, 3.0, 2.0]), vec![3.5, 1.0, 3.5, 2.0]);
    }

    #[test]
    fn erfc_at_known_points() {
        assert!((erfc(0.0) - 1.0).abs() < 1e-7);
        // erfc(1) = 0.157299207050285, erfc(-1) = 1.842700792949715, erfc(5) = 1.5375e-12.
        assert!(close(erfc(1.0), 0.157_299_207_050_285, 2e-7));
        assert!(close(erfc(-1.0), 1.842_700_792_949_715, 2e-7));
        assert!(close(erfc(5.0), 1.537_459_794_428_035e-12, 2e-7));
    }

    #[test]
    fn quartiles_and_ema_by_hand() {
        let v = [4.0, 1.0, 3.0, 2.0];
        assert_eq!(median(&v), 2.5);
        // Positions 0.75 and 2.25 of [1, 2, 3, 4].
        assert_eq!(quantile(&v, 0.25), 1.75);
        assert_eq!(quantile(&v, 0.75), 3.25);
        assert!(median(&[]).is_nan());
        assert_eq!(ema(&[1.0, 3.0, 3.0], 0.5), vec![1.0, 2.0, 2.5]);
    }
}
