//! Small pieces the learner's algorithms and the curiosity models share: a stable
//! log-softmax, the shuffle of minibatch indices, SB3's explained variance, a mean.

use lifelong_numerics::rng::Xoshiro256PlusPlus;

/// `log softmax(logits)[k]`, computed stably.
pub fn log_softmax_at(logits: &[f32], k: usize) -> f32 {
    let m = logits.iter().cloned().fold(f32::NEG_INFINITY, f32::max);
    let lse = m + logits.iter().map(|&l| (l - m).exp()).sum::<f32>().ln();
    logits[k] - lse
}

/// Fisher-Yates with our RNG.
pub fn shuffle(v: &mut [usize], rng: &mut Xoshiro256PlusPlus) {
    for i in (1..v.len()).rev() {
        let j = rng.below(i as u64 + 1) as usize;
        v.swap(i, j);
    }
}

/// `1 - Var(returns - values) / Var(returns)` (SB3's explained variance; NaN when Var = 0).
pub fn explained_variance(values: &[f32], returns: &[f32]) -> f64 {
    let var = |x: &mut dyn Iterator<Item = f64>| {
        let v: Vec<f64> = x.collect();
        let m = v.iter().sum::<f64>() / v.len() as f64;
        v.iter().map(|a| (a - m).powi(2)).sum::<f64>() / v.len() as f64
    };
    let vr = var(&mut returns.iter().map(|&r| r as f64));
    if vr == 0.0 {
        return f64::NAN;
    }
    let vd = var(&mut returns.iter().zip(values).map(|(&r, &v)| (r - v) as f64));
    1.0 - vd / vr
}

/// Mean of `v` (0 when empty; `+ 0.0` because an empty sum of floats is -0).
pub fn mean_of(v: &[f32]) -> f64 {
    v.iter().map(|&x| x as f64).sum::<f64>() / v.len().max(1) as f64 + 0.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shuffle_is_a_permutation() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let mut v: Vec<usize> = (0..100).collect();
        shuffle(&mut v, &mut rng);
        assert_ne!(v, (0..100).collect::<Vec<_>>());
        v.sort();
        assert_eq!(v, (0..100).collect::<Vec<_>>());
    }

    #[test]
    fn log_softmax_of_two_equal_logits_is_ln_half() {
        // At 100 the naive form overflows (exp(100) is past f32's range) and gives NaN; the
        // stable one is off by no more than f32's spacing near 100 (7.6e-6).
        let l = log_softmax_at(&[100.0, 100.0], 1);
        assert!((l - 0.5f32.ln()).abs() < 1e-5, "{l}");
    }

    #[test]
    fn explained_variance_by_hand() {
        // returns 1, 2, 3 (variance 2/3); residuals 0, 0, 1 (variance 2/9): 1 - 1/3.
        let ev = explained_variance(&[1.0, 2.0, 2.0], &[1.0, 2.0, 3.0]);
        assert!((ev - 2.0 / 3.0).abs() < 1e-12, "{ev}");
        assert!(explained_variance(&[0.0, 1.0], &[1.0, 1.0]).is_nan());
    }
}
