//! How much of a network still learns: the diagnostics of the loss-of-plasticity literature,
//! from activations and gradients an update computes anyway (no extra forward pass, no random
//! draw, so a run's other files are the same with them).
//!
//! - Dormant units (Sokar et al. 2023, ReDo): a unit's score is its mean absolute activation
//!   over the batch (and, for a convolution, over positions) divided by the mean of that over
//!   the layer's units; a unit is dormant at `tau` when its score is at most `tau`. At `tau = 0`
//!   these are the dead ReLUs.
//! - Feature rank of the last hidden layer `F` (batch x 128), from its singular values `s`:
//!   srank (Kumar et al. 2021), the fewest of the largest `s` whose sum reaches 99% of all, and
//!   the effective rank (Roy and Vetterli 2007), `exp` of the entropy of `s / sum s`.

/// The thresholds `tau` of the dormant-unit fractions written per layer.
pub const DORMANT_TAUS: [f64; 2] = [0.0, 0.025];
/// srank's `delta`: the share of the singular values' sum left out.
pub const SRANK_DELTA: f64 = 0.01;

/// The fraction of `units` units whose ReDo score is at most each `tau`, for activations
/// `values` laid out `[rows, units]`. All units dormant when every activation is zero.
pub fn dormant_fractions(values: &[f32], units: usize, taus: &[f64]) -> Vec<f64> {
    let rows = values.len() / units.max(1);
    let mut mean_abs = vec![0.0f64; units];
    for row in values.chunks_exact(units) {
        for (m, v) in mean_abs.iter_mut().zip(row) {
            *m += v.abs() as f64;
        }
    }
    mean_abs.iter_mut().for_each(|m| *m /= rows.max(1) as f64);
    let layer = mean_abs.iter().sum::<f64>() / units.max(1) as f64;
    taus.iter()
        .map(|&tau| {
            let dormant = mean_abs
                .iter()
                .filter(|&&m| layer <= 0.0 || m / layer <= tau)
                .count();
            dormant as f64 / units.max(1) as f64
        })
        .collect()
}

/// The singular values of the `rows x cols` matrix `values` (row-major), largest first: the
/// square roots of the eigenvalues of its smaller Gram matrix, by cyclic Jacobi rotations in
/// f64.
pub fn singular_values(values: &[f32], rows: usize, cols: usize) -> Vec<f64> {
    let at = |r: usize, c: usize| values[r * cols + c] as f64;
    // The Gram matrix of the shorter side.
    let n = rows.min(cols);
    let mut g = vec![0.0f64; n * n];
    for i in 0..n {
        for j in i..n {
            let dot: f64 = if rows <= cols {
                (0..cols).map(|c| at(i, c) * at(j, c)).sum()
            } else {
                (0..rows).map(|r| at(r, i) * at(r, j)).sum()
            };
            g[i * n + j] = dot;
            g[j * n + i] = dot;
        }
    }
    let scale: f64 = g.iter().map(|v| v * v).sum::<f64>().sqrt();
    for _sweep in 0..60 {
        let off: f64 = (0..n)
            .flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| g[i * n + j] * g[i * n + j])
            .sum::<f64>()
            .sqrt();
        if off <= 1e-13 * scale.max(f64::MIN_POSITIVE) {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = g[p * n + q];
                if apq == 0.0 {
                    continue;
                }
                // The rotation that zeroes g[p][q] (Golub and Van Loan, 8.5.2).
                let theta = (g[q * n + q] - g[p * n + p]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..n {
                    let (gkp, gkq) = (g[k * n + p], g[k * n + q]);
                    g[k * n + p] = c * gkp - s * gkq;
                    g[k * n + q] = s * gkp + c * gkq;
                }
                for k in 0..n {
                    let (gpk, gqk) = (g[p * n + k], g[q * n + k]);
                    g[p * n + k] = c * gpk - s * gqk;
                    g[q * n + k] = s * gpk + c * gqk;
                }
            }
        }
    }
    let mut s: Vec<f64> = (0..n).map(|i| g[i * n + i].max(0.0).sqrt()).collect();
    s.sort_by(|a, b| b.total_cmp(a));
    s
}

/// srank: the fewest of the largest singular values `s` (largest first) whose sum reaches
/// `1 - delta` of the sum of all; 0 for a zero matrix.
pub fn srank(s: &[f64], delta: f64) -> usize {
    let total: f64 = s.iter().sum();
    if total <= 0.0 {
        return 0;
    }
    let mut acc = 0.0;
    for (k, v) in s.iter().enumerate() {
        acc += v;
        if acc >= (1.0 - delta) * total {
            return k + 1;
        }
    }
    s.len()
}

/// The effective rank `exp(-sum p log p)`, `p = s / sum s`; 0 for a zero matrix.
pub fn effective_rank(s: &[f64]) -> f64 {
    let total: f64 = s.iter().sum();
    if total <= 0.0 {
        return 0.0;
    }
    let entropy: f64 = s
        .iter()
        .map(|v| v / total)
        .filter(|&p| p > 0.0)
        .map(|p| -p * p.ln())
        .sum();
    entropy.exp()
}

/// The L2 norm of a slice.
pub fn norm(values: &[f32]) -> f64 {
    values
        .iter()
        .map(|&v| v as f64 * v as f64)
        .sum::<f64>()
        .sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dead_and_quiet_units_by_hand() {
        // 3 rows of 4 units: unit 0 never fires, unit 1 fires a little (mean 0.01), units 2
        // and 3 fire with mean 1 and 2.99. Layer mean: (0 + 0.01 + 1 + 2.99) / 4 = 1.
        let h = [
            0.0, 0.03, 1.0, 2.99, //
            0.0, 0.0, 1.0, 2.99, //
            0.0, 0.0, 1.0, 2.99,
        ];
        assert_eq!(dormant_fractions(&h, 4, &DORMANT_TAUS), vec![0.25, 0.5]);
        assert_eq!(dormant_fractions(&[0.0; 8], 4, &[0.0]), vec![1.0]);
        assert_eq!(
            dormant_fractions(&[1.0; 8], 4, &DORMANT_TAUS),
            vec![0.0, 0.0]
        );
    }

    #[test]
    fn singular_values_and_ranks_of_known_matrices() {
        // diag(3, 2, 1) padded to 3 x 5, and its transpose.
        let mut m = vec![0.0f32; 15];
        for (i, v) in [3.0, 2.0, 1.0].iter().enumerate() {
            m[i * 5 + i] = *v;
        }
        let s = singular_values(&m, 3, 5);
        for (got, want) in s.iter().zip([3.0, 2.0, 1.0]) {
            assert!((got - want).abs() < 1e-9, "{s:?}");
        }
        let t: Vec<f32> = (0..15).map(|k| m[(k % 3) * 5 + k / 3]).collect();
        let st = singular_values(&t, 5, 3);
        assert!(
            st.iter().zip(&s).all(|(a, b)| (a - b).abs() < 1e-9),
            "{st:?}"
        );
        // A rank-one matrix u v^T: one singular value |u| |v|.
        let (u, v) = ([1.0f32, 2.0, 2.0], [3.0f32, 4.0]);
        let r1: Vec<f32> = u
            .iter()
            .flat_map(|a| v.iter().map(move |b| a * b))
            .collect();
        let s1 = singular_values(&r1, 3, 2);
        assert!((s1[0] - 15.0).abs() < 1e-9 && s1[1].abs() < 1e-6, "{s1:?}");
        assert_eq!(srank(&s1, SRANK_DELTA), 1);
        assert!((effective_rank(&s1) - 1.0).abs() < 1e-6);
        // Equal singular values: both ranks are the count.
        assert_eq!(srank(&[1.0; 8], SRANK_DELTA), 8);
        assert!((effective_rank(&[1.0; 8]) - 8.0).abs() < 1e-12);
        // (3, 2, 1): 99% of 6 needs all three; entropy of (1/2, 1/3, 1/6).
        assert_eq!(srank(&s, SRANK_DELTA), 3);
        let h: f64 = [0.5f64, 1.0 / 3.0, 1.0 / 6.0]
            .iter()
            .map(|p| -p * p.ln())
            .sum();
        assert!((effective_rank(&s) - h.exp()).abs() < 1e-9);
        assert_eq!(srank(&[0.0; 3], SRANK_DELTA), 0);
    }

    #[test]
    fn a_random_matrix_has_the_singular_values_of_its_gram_matrix() {
        // Sum of squares of the singular values = Frobenius norm squared; 64 x 128 as the
        // features of a minibatch.
        let mut rng = lifelong_numerics::rng::Xoshiro256PlusPlus::seed_from_u64(3);
        let m: Vec<f32> = (0..64 * 128).map(|_| rng.next_f64() as f32 - 0.5).collect();
        let s = singular_values(&m, 64, 128);
        let frob: f64 = m.iter().map(|&v| v as f64 * v as f64).sum();
        let sum_sq: f64 = s.iter().map(|v| v * v).sum();
        assert!((frob - sum_sq).abs() < 1e-9 * frob, "{frob} vs {sum_sq}");
        assert_eq!(s.len(), 64);
        assert!(s.windows(2).all(|w| w[0] >= w[1]));
        assert!(
            srank(&s, SRANK_DELTA) > 50,
            "a random matrix is nearly full rank"
        );
    }
}
