//! Weight initialisation as PyTorch and Stable-Baselines3 do it, from our own seeded RNG so a
//! seed names the same network on every machine.

use lifelong_numerics::rng::Xoshiro256PlusPlus;

/// A standard normal sample (Box-Muller; one of the pair is dropped, which keeps the stream simple).
pub fn normal(rng: &mut Xoshiro256PlusPlus) -> f64 {
    // 1 - u is in (0, 1], so the logarithm is finite.
    let u = 1.0 - rng.next_f64();
    let v = rng.next_f64();
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

/// `torch.nn.init.orthogonal_(w, gain)` for a weight of `rows x cols` (PyTorch's `[out, in]`):
/// a Gaussian matrix orthogonalised (QR with a positive diagonal of R, done here by Gram-Schmidt
/// on the longer side's vectors), times `gain`. Rows are orthonormal when rows <= cols, columns
/// otherwise. Returned row-major.
pub fn orthogonal(rows: usize, cols: usize, gain: f64, rng: &mut Xoshiro256PlusPlus) -> Vec<f32> {
    // Orthonormalise `k` vectors of length `n`, k <= n.
    let (k, n) = if rows <= cols {
        (rows, cols)
    } else {
        (cols, rows)
    };
    let mut q: Vec<Vec<f64>> = Vec::with_capacity(k);
    while q.len() < k {
        let mut v: Vec<f64> = (0..n).map(|_| normal(rng)).collect();
        // Modified Gram-Schmidt, twice for numerical orthogonality.
        for _ in 0..2 {
            for u in &q {
                let d: f64 = v.iter().zip(u).map(|(a, b)| a * b).sum();
                v.iter_mut().zip(u).for_each(|(a, b)| *a -= d * b);
            }
        }
        let norm = v.iter().map(|a| a * a).sum::<f64>().sqrt();
        if norm > 1e-8 {
            v.iter_mut().for_each(|a| *a /= norm);
            q.push(v);
        }
    }
    let mut w = vec![0.0f32; rows * cols];
    for r in 0..rows {
        for c in 0..cols {
            let x = if rows <= cols { q[r][c] } else { q[c][r] };
            w[r * cols + c] = (gain * x) as f32;
        }
    }
    w
}

/// PyTorch's default for `nn.Linear` and `nn.Conv2d` (Kaiming uniform with a = sqrt(5)):
/// U(-1/sqrt(fan_in), 1/sqrt(fan_in)), for weights and biases alike.
pub fn fan_in_uniform(n: usize, fan_in: usize, rng: &mut Xoshiro256PlusPlus) -> Vec<f32> {
    let bound = 1.0 / (fan_in as f64).sqrt();
    (0..n).map(|_| rng.uniform(-bound, bound) as f32).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gram(w: &[f32], rows: usize, cols: usize, by_rows: bool) -> Vec<f64> {
        let (k, n) = if by_rows { (rows, cols) } else { (cols, rows) };
        let at = |i: usize, j: usize| {
            if by_rows {
                w[i * cols + j] as f64
            } else {
                w[j * cols + i] as f64
            }
        };
        let mut g = vec![0.0; k * k];
        for a in 0..k {
            for b in 0..k {
                g[a * k + b] = (0..n).map(|j| at(a, j) * at(b, j)).sum();
            }
        }
        g
    }

    #[test]
    fn orthogonal_has_orthonormal_rows_or_columns_times_gain() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        for (rows, cols, gain) in [(32, 27, 2f64.sqrt()), (3, 128, 0.01), (64, 4, 1.0)] {
            let w = orthogonal(rows, cols, gain, &mut rng);
            let by_rows = rows <= cols;
            let k = rows.min(cols);
            let g = gram(&w, rows, cols, by_rows);
            for a in 0..k {
                for b in 0..k {
                    let want = if a == b { gain * gain } else { 0.0 };
                    assert!((g[a * k + b] - want).abs() < 1e-5 * (1.0 + gain * gain));
                }
            }
        }
    }

    #[test]
    fn normal_has_unit_moments() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
        let xs: Vec<f64> = (0..200_000).map(|_| normal(&mut rng)).collect();
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xs.len() as f64;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.01, "variance {var}");
    }
}
