//! The statistics of the evaluation: the paper's pooled Wilcoxon rank-sum test (its method, kept
//! for comparison), and what a reviewer asks for beside it: tests on per-seed means (exact
//! Mann-Whitney U, exact permutation test), the effect with intervals (percentile bootstrap over
//! seeds, Welch's t), and how far the pooled samples are from independent (lag-1
//! autocorrelation, effective sample size).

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

/// Arithmetic mean; NaN for no values.
pub fn mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len() as f64
}

/// Sample variance (divisor n - 1); NaN for fewer than two values.
pub fn variance(values: &[f64]) -> f64 {
    let m = mean(values);
    values.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (values.len() as f64 - 1.0)
}

/// How a two-sided p-value of a seed-level test was computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exactness {
    /// Over every split of the pooled values into the two groups.
    Exact,
    /// Over [`PERMUTATIONS`] random splits (too many splits to enumerate).
    MonteCarlo,
}

/// Random splits of a permutation test with more than [`MAX_EXACT_SPLITS`] splits.
pub const PERMUTATIONS: u64 = 100_000;
/// Up to this many splits a permutation test enumerates them all (10 against 10 seeds have
/// 184,756).
pub const MAX_EXACT_SPLITS: f64 = 2.0e6;

/// The exact two-sided Mann-Whitney U test of `x` against `y` (SciPy's
/// `mannwhitneyu(x, y, method="exact")` where there are no ties): the null distribution of x's
/// rank sum over every split of the pooled ranks, counted by dynamic programming over the
/// doubled ranks, so tied values (average ranks) are handled exactly too. `p = 2 min(P(S <= s),
/// P(S >= s))`, at most 1. Returns (U of x, p); `None` when a sample is empty or there are more
/// than 200 values.
pub fn mann_whitney_exact(x: &[f64], y: &[f64]) -> Option<(f64, f64)> {
    let (n1, n) = (x.len(), x.len() + y.len());
    if x.is_empty() || y.is_empty() || n > 200 {
        return None;
    }
    let pooled: Vec<f64> = x.iter().chain(y).copied().collect();
    // Average ranks are multiples of 1/2: doubled, they are integers.
    let doubled: Vec<usize> = ranks(&pooled)
        .iter()
        .map(|r| (2.0 * r).round() as usize)
        .collect();
    let observed: usize = doubled[..n1].iter().sum();
    let max_sum: usize = doubled.iter().sum();
    // ways[j][s]: subsets of j values whose doubled ranks sum to s (counts up to C(200, 100)
    // lose precision in f64, but only relatively, as the p-value does).
    let mut ways = vec![vec![0.0f64; max_sum + 1]; n1 + 1];
    ways[0][0] = 1.0;
    for &d in &doubled {
        for j in (1..=n1).rev() {
            let (below, here) = ways.split_at_mut(j);
            for s in (d..=max_sum).rev() {
                here[0][s] += below[j - 1][s - d];
            }
        }
    }
    let total: f64 = ways[n1].iter().sum();
    let at_most: f64 = ways[n1][..=observed].iter().sum();
    let at_least: f64 = ways[n1][observed..].iter().sum();
    let p = (2.0 * at_most.min(at_least) / total).min(1.0);
    let u = observed as f64 / 2.0 - (n1 * (n1 + 1)) as f64 / 2.0;
    Some((u, p))
}

/// The two-sided permutation test of the difference of means of `x` and `y` (SciPy's
/// `permutation_test` with `permutation_type="independent"`): over every split of the pooled
/// values when there are at most [`MAX_EXACT_SPLITS`], else over [`PERMUTATIONS`] random splits
/// drawn from `seed` (then `p = (k + 1) / (B + 1)`, as SciPy). The difference of means is
/// monotone in x's sum, so splits are compared by it. `p = 2 min(P(T <= t), P(T >= t))`, at most
/// 1. `None` when a sample is empty.
pub fn permutation_test(x: &[f64], y: &[f64], seed: u64) -> Option<(f64, Exactness)> {
    let (n1, n) = (x.len(), x.len() + y.len());
    if x.is_empty() || y.is_empty() {
        return None;
    }
    let pooled: Vec<f64> = x.iter().chain(y).copied().collect();
    let observed: f64 = x.iter().sum();
    // Sums equal but for rounding count as equal (SciPy's relative tolerance).
    let tolerance = 1e-12 * pooled.iter().map(|v| v.abs()).sum::<f64>().max(1e-300);
    let (mut below, mut above, mut count) = (0u64, 0u64, 0u64);
    let mut tally = |sum: f64| {
        count += 1;
        below += u64::from(sum <= observed + tolerance);
        above += u64::from(sum >= observed - tolerance);
    };
    let exact = binomial(n, n1) <= MAX_EXACT_SPLITS;
    if exact {
        each_subset_sum(&pooled, n1, &mut tally);
    } else {
        let mut rng = lifelong_numerics::rng::Xoshiro256PlusPlus::seed_from_u64(seed);
        let mut order: Vec<usize> = (0..n).collect();
        for _ in 0..PERMUTATIONS {
            // A partial Fisher-Yates shuffle: the first n1 places are a uniform subset.
            for i in 0..n1 {
                let j = i + rng.below((n - i) as u64) as usize;
                order.swap(i, j);
            }
            tally(order[..n1].iter().map(|&i| pooled[i]).sum());
        }
    }
    let p = if exact {
        2.0 * below.min(above) as f64 / count as f64
    } else {
        2.0 * (below.min(above) + 1) as f64 / (count + 1) as f64
    };
    let how = match exact {
        true => Exactness::Exact,
        false => Exactness::MonteCarlo,
    };
    Some((p.min(1.0), how))
}

/// `n choose k` as a float.
fn binomial(n: usize, k: usize) -> f64 {
    (0..k).fold(1.0, |c, i| c * (n - i) as f64 / (i + 1) as f64)
}

/// Calls `f` with the sum of every subset of `values` of size `k`.
fn each_subset_sum(values: &[f64], k: usize, f: &mut impl FnMut(f64)) {
    fn walk(values: &[f64], k: usize, sum: f64, f: &mut impl FnMut(f64)) {
        if k == 0 {
            return f(sum);
        }
        for i in 0..=values.len() - k {
            walk(&values[i + 1..], k - 1, sum + values[i], f);
        }
    }
    walk(values, k, 0.0, f)
}

/// An estimate with its two-sided 95% interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// The estimate.
    pub estimate: f64,
    /// Lower end.
    pub low: f64,
    /// Upper end.
    pub high: f64,
}

/// Welch's t for a contrast of group means `sum_i c_i mean_i` (with two groups and weights
/// +1, -1, SciPy's `ttest_ind(equal_var=False)` and its `confidence_interval`): standard error
/// `sqrt(sum c_i^2 s_i^2 / n_i)`, Welch-Satterthwaite degrees of freedom.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Welch {
    /// The contrast and its 95% interval.
    pub interval: Interval,
    /// t statistic.
    pub t: f64,
    /// Degrees of freedom.
    pub df: f64,
    /// Two-sided p-value.
    pub p_value: f64,
}

/// [`Welch`] for the contrast `sum_i weight_i mean(group_i)`; `None` when a group has fewer
/// than two values or every group is constant (no spread to scale by).
pub fn welch(groups: &[(&[f64], f64)]) -> Option<Welch> {
    if groups.iter().any(|(g, _)| g.len() < 2) {
        return None;
    }
    let estimate: f64 = groups.iter().map(|(g, w)| w * mean(g)).sum();
    let parts: Vec<(f64, f64)> = groups
        .iter()
        .map(|(g, w)| (w * w * variance(g) / g.len() as f64, g.len() as f64 - 1.0))
        .collect();
    let var: f64 = parts.iter().map(|p| p.0).sum();
    if var <= 0.0 {
        return None;
    }
    let df = var * var / parts.iter().map(|(v, d)| v * v / d).sum::<f64>();
    let se = var.sqrt();
    let t = estimate / se;
    let half = student_t_quantile(0.975, df) * se;
    Some(Welch {
        interval: Interval {
            estimate,
            low: estimate - half,
            high: estimate + half,
        },
        t,
        df,
        p_value: 2.0 * (1.0 - student_t_cdf(t.abs(), df)),
    })
}

/// Resamples of [`bootstrap`].
pub const BOOTSTRAP_RESAMPLES: usize = 10_000;

/// The percentile bootstrap 95% interval of the contrast `sum_i weight_i mean(group_i)`: each
/// group's values (one per seed) resampled with replacement, independently,
/// [`BOOTSTRAP_RESAMPLES`] times from `seed`, so a report is the same every time it is made.
/// With 5 seeds a group has only 126 distinct resamples and the interval is rough (it covers
/// less than 95%): Welch's interval stands beside it. `None` when a group is empty.
pub fn bootstrap(groups: &[(&[f64], f64)], seed: u64) -> Option<Interval> {
    if groups.iter().any(|(g, _)| g.is_empty()) {
        return None;
    }
    let mut rng = lifelong_numerics::rng::Xoshiro256PlusPlus::seed_from_u64(seed);
    let contrasts: Vec<f64> = (0..BOOTSTRAP_RESAMPLES)
        .map(|_| {
            groups
                .iter()
                .map(|(g, w)| {
                    let n = g.len() as u64;
                    let sum: f64 = (0..n).map(|_| g[rng.below(n) as usize]).sum();
                    w * sum / n as f64
                })
                .sum()
        })
        .collect();
    Some(Interval {
        estimate: groups.iter().map(|(g, w)| w * mean(g)).sum(),
        low: quantile(&contrasts, 0.025),
        high: quantile(&contrasts, 0.975),
    })
}

/// The lag-1 autocorrelation `sum (x_t - m)(x_t+1 - m) / sum (x_t - m)^2` of a series; NaN for
/// fewer than three values or a constant series.
pub fn lag1_autocorrelation(series: &[f64]) -> f64 {
    if series.len() < 3 {
        return f64::NAN;
    }
    let m = mean(series);
    let den: f64 = series.iter().map(|v| (v - m) * (v - m)).sum();
    let num: f64 = series.windows(2).map(|w| (w[0] - m) * (w[1] - m)).sum();
    if den > 0.0 { num / den } else { f64::NAN }
}

/// How many independent samples `n` samples of a series with lag-1 autocorrelation `rho` are
/// worth, under an AR(1) model: `n (1 - rho) / (1 + rho)`, between 1 and n (n itself for
/// negative or undefined rho).
pub fn effective_sample_size(n: usize, rho: f64) -> f64 {
    if n == 0 {
        return 0.0;
    }
    if rho.is_nan() || rho <= 0.0 {
        return n as f64;
    }
    (n as f64 * (1.0 - rho) / (1.0 + rho)).clamp(1.0, n as f64)
}

/// The CDF of Student's t with `df` degrees of freedom (any positive real), from the regularised
/// incomplete beta function: `P(T <= t) = 1 - I_x(df/2, 1/2) / 2` with `x = df / (df + t^2)`
/// for t >= 0.
pub fn student_t_cdf(t: f64, df: f64) -> f64 {
    let tail = 0.5 * incomplete_beta(df / 2.0, 0.5, df / (df + t * t));
    if t >= 0.0 { 1.0 - tail } else { tail }
}

/// The `q`-quantile of Student's t with `df` degrees of freedom, by bisection on
/// [`student_t_cdf`] to 1e-12.
pub fn student_t_quantile(q: f64, df: f64) -> f64 {
    let (mut lo, mut hi) = (-1e6f64, 1e6f64);
    while hi - lo > 1e-12 * hi.abs().max(1.0) {
        let mid = 0.5 * (lo + hi);
        if student_t_cdf(mid, df) < q {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The regularised incomplete beta function `I_x(a, b)`, by its continued fraction (modified
/// Lentz), with the symmetry `I_x(a, b) = 1 - I_1-x(b, a)` where the fraction converges slowly.
pub fn incomplete_beta(a: f64, b: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let front =
        (ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln()).exp();
    if x < (a + 1.0) / (a + b + 2.0) {
        front * beta_fraction(a, b, x) / a
    } else {
        1.0 - front * beta_fraction(b, a, 1.0 - x) / b
    }
}

/// The continued fraction of the incomplete beta function (Numerical Recipes' `betacf`).
fn beta_fraction(a: f64, b: f64, x: f64) -> f64 {
    const TINY: f64 = 1e-300;
    let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
    let mut c = 1.0;
    let mut d = 1.0 - qab * x / qap;
    if d.abs() < TINY {
        d = TINY;
    }
    d = 1.0 / d;
    let mut h = d;
    for m in 1..300 {
        let m = m as f64;
        let m2 = 2.0 * m;
        for aa in [
            m * (b - m) * x / ((qam + m2) * (a + m2)),
            -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2)),
        ] {
            d = 1.0 + aa * d;
            if d.abs() < TINY {
                d = TINY;
            }
            c = 1.0 + aa / c;
            if c.abs() < TINY {
                c = TINY;
            }
            d = 1.0 / d;
            h *= d * c;
            if (d * c - 1.0).abs() < 1e-15 {
                return h;
            }
        }
    }
    h
}

/// `ln Gamma(x)`, as the detectors compute it.
pub use lifelong_numerics::special::ln_gamma;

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
    fn mann_whitney_exact_by_hand_and_as_scipy() {
        // 5 against 5, completely separated: 1 split in C(10, 5) = 252 is as extreme on each
        // side, so p = 2/252 (SciPy 1.17.1 mannwhitneyu(method="exact"): 0.007936507936507936).
        let x = [0.091, 0.070, 0.099, 0.105, 0.088];
        let y = [0.036, 0.032, 0.045, 0.041, 0.030];
        let (u, p) = mann_whitney_exact(&x, &y).unwrap();
        assert_eq!(u, 25.0);
        assert!(close(p, 2.0 / 252.0, 1e-12), "{p}");
        assert!(close(
            mann_whitney_exact(&y, &x).unwrap().1,
            2.0 / 252.0,
            1e-12
        ));
        // SciPy on 5 against 6 seeds: U = 23, p = 0.17748917748917747.
        let a = [0.143, 0.135, 0.120, 0.151, 0.128];
        let b = [0.101, 0.150, 0.098, 0.131, 0.110, 0.125];
        let (u, p) = mann_whitney_exact(&a, &b).unwrap();
        assert_eq!(u, 23.0);
        assert!(close(p, 0.177_489_177_489_177_47, 1e-12), "{p}");
        // Ties: [1, 1] against [1, 2]: ranks 2, 2 | 2, 4; x's doubled sums over the 6 splits
        // are 8, 8, 12, 8, 12, 12 (observed 8): P(S <= 8) = 1/2, so p = 1.
        assert_eq!(mann_whitney_exact(&[1.0, 1.0], &[1.0, 2.0]).unwrap().1, 1.0);
        assert!(mann_whitney_exact(&[], &[1.0]).is_none());
    }

    #[test]
    fn permutation_test_as_scipy() {
        // SciPy 1.17.1 permutation_test(mean difference, "independent", n_resamples=inf).
        let a = [0.143, 0.135, 0.120, 0.151, 0.128];
        let b = [0.101, 0.150, 0.098, 0.131, 0.110, 0.125];
        let (p, how) = permutation_test(&a, &b, 1).unwrap();
        assert_eq!(how, Exactness::Exact);
        assert!(close(p, 0.160_173_160_173_160_16, 1e-12), "{p}");
        let x = [0.091, 0.070, 0.099, 0.105, 0.088];
        let y = [0.036, 0.032, 0.045, 0.041, 0.030];
        assert!(close(
            permutation_test(&x, &y, 1).unwrap().0,
            2.0 / 252.0,
            1e-12
        ));
        // 14 against 14 (40 million splits): random splits, and the same p for the same seed.
        let big: Vec<f64> = (0..28).map(|i| (i as f64 * 0.37).sin()).collect();
        let (p1, how) = permutation_test(&big[..14], &big[14..], 7).unwrap();
        assert_eq!(how, Exactness::MonteCarlo);
        assert_eq!(permutation_test(&big[..14], &big[14..], 7).unwrap().0, p1);
        assert!(p1 > 0.0 && p1 <= 1.0);
    }

    #[test]
    fn welch_and_students_t_as_scipy() {
        // SciPy 1.17.1: t.ppf(0.975, df) and t.cdf(1.5, df).
        for (df, q, c) in [
            (1.0, 12.706_204_736_174_694, 0.812_832_958_189_001_1),
            (4.0, 2.776_445_105_197_793_4, 0.896),
            (7.3, 2.345_066_736_547_703, 0.912_218_453_598_457),
            (30.0, 2.042_272_456_301_237_8, 0.927_967_035_435_677),
        ] {
            assert!(close(student_t_quantile(0.975, df), q, 1e-9), "{df}");
            assert!(close(student_t_cdf(1.5, df), c, 1e-9), "{df}");
        }
        // ttest_ind(a, b, equal_var=False) and its confidence_interval(0.95).
        let a = [0.143, 0.135, 0.120, 0.151, 0.128];
        let b = [0.101, 0.150, 0.098, 0.131, 0.110, 0.125];
        let w = welch(&[(&a, 1.0), (&b, -1.0)]).unwrap();
        assert!(close(w.t, 1.657_776_884_043_100_2, 1e-9), "{w:?}");
        assert!(close(w.df, 8.380_298_095_626_914, 1e-9), "{w:?}");
        assert!(close(w.p_value, 0.134_233_176_515_870_8, 1e-8), "{w:?}");
        assert!(
            close(w.interval.low, -0.006_170_461_183_289_729, 1e-8),
            "{w:?}"
        );
        assert!(
            close(w.interval.high, 0.038_637_127_849_956_46, 1e-8),
            "{w:?}"
        );
        assert!(welch(&[(&[1.0], 1.0), (&b, -1.0)]).is_none());
        assert!(welch(&[(&[1.0, 1.0], 1.0), (&[2.0, 2.0], -1.0)]).is_none());
    }

    /// Standard normal draws (Box-Muller) from a seeded stream.
    fn normals(rng: &mut lifelong_numerics::rng::Xoshiro256PlusPlus, n: usize) -> Vec<f64> {
        (0..n)
            .map(|_| {
                let u = 1.0 - rng.next_f64();
                let v = rng.next_f64();
                (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
            })
            .collect()
    }

    #[test]
    fn the_intervals_cover_the_true_difference_about_as_often_as_they_say() {
        // 400 synthetic experiments of 10 against 10 seeds from normal laws with a true
        // difference of 0.5 and unequal spreads. A 95% interval misses it in about 20 of
        // 400; binomial 99.9% bounds for 400 draws at 0.95 are about 0.91-0.98. The percentile
        // bootstrap is known to cover less with so few seeds (about 0.92 here).
        let mut rng = lifelong_numerics::rng::Xoshiro256PlusPlus::seed_from_u64(11);
        let (mut welch_hits, mut boot_hits) = (0, 0);
        let trials = 400;
        for t in 0..trials {
            let x: Vec<f64> = normals(&mut rng, 10).iter().map(|z| 0.5 + z).collect();
            let y: Vec<f64> = normals(&mut rng, 10).iter().map(|z| 0.5 * z).collect();
            let w = welch(&[(&x, 1.0), (&y, -1.0)]).unwrap().interval;
            welch_hits += usize::from(w.low <= 0.5 && 0.5 <= w.high);
            let b = bootstrap(&[(&x, 1.0), (&y, -1.0)], t).unwrap();
            boot_hits += usize::from(b.low <= 0.5 && 0.5 <= b.high);
        }
        let (welch_rate, boot_rate) = (
            welch_hits as f64 / trials as f64,
            boot_hits as f64 / trials as f64,
        );
        assert!((0.91..=0.98).contains(&welch_rate), "Welch {welch_rate}");
        assert!((0.86..=0.98).contains(&boot_rate), "bootstrap {boot_rate}");
        // Both intervals hold the estimate, and the bootstrap is the same for the same seed.
        let x = [1.0, 2.0, 4.0];
        let b = bootstrap(&[(&x, 1.0)], 3).unwrap();
        assert_eq!(b, bootstrap(&[(&x, 1.0)], 3).unwrap());
        assert!(b.low <= b.estimate && b.estimate <= b.high && b.estimate == 7.0 / 3.0);
    }

    #[test]
    fn autocorrelation_and_effective_samples() {
        // [1, 2, 3, 4]: mean 2.5, sum of lagged products 1.25, sum of squares 5.
        assert_eq!(lag1_autocorrelation(&[1.0, 2.0, 3.0, 4.0]), 0.25);
        assert!(lag1_autocorrelation(&[1.0, 1.0, 1.0]).is_nan());
        // 150 samples at rho 0.84 are worth about 13 (150 * 0.16 / 1.84).
        assert!(close(
            effective_sample_size(150, 0.84),
            13.043_478_260_869_565,
            1e-12
        ));
        assert_eq!(effective_sample_size(150, -0.2), 150.0);
        // An AR(1) series with phi 0.7 is estimated near 0.7.
        let mut rng = lifelong_numerics::rng::Xoshiro256PlusPlus::seed_from_u64(5);
        let noise = normals(&mut rng, 20_000);
        let mut series = vec![0.0];
        for e in &noise {
            series.push(0.7 * series.last().unwrap() + e);
        }
        let rho = lag1_autocorrelation(&series);
        assert!((rho - 0.7).abs() < 0.02, "{rho}");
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
