//! Adam exactly as `torch.optim.Adam` (no weight decay, no amsgrad) and
//! `torch.nn.utils.clip_grad_norm_` over all parameters at once, the way SB3 clips.

/// Scales `grads` so their global L2 norm is at most `max_norm`, as PyTorch does
/// (`coef = max_norm / (norm + 1e-6)`, applied only when below 1). Returns the norm before.
pub fn clip_global_norm(grads: &mut [f32], max_norm: f64) -> f64 {
    let norm = grads
        .iter()
        .map(|&g| (g as f64) * (g as f64))
        .sum::<f64>()
        .sqrt();
    let coef = max_norm / (norm + 1e-6);
    if coef < 1.0 {
        let c = coef as f32;
        grads.iter_mut().for_each(|g| *g *= c);
    }
    norm
}

/// [`clip_global_norm`] with the first `prefix` gradients counted divided by `divisor` in the
/// norm (and scaled by the same coefficient as the rest): the clip a network whose first layer is
/// reparametrised as `W' = W / divisor` must apply to match the clip of the original network,
/// whose first-layer gradient is `divisor` times smaller. Returns the norm so counted.
pub fn clip_global_norm_rescaled(
    grads: &mut [f32],
    max_norm: f64,
    prefix: usize,
    divisor: f64,
) -> f64 {
    let (head, tail) = grads.split_at(prefix.min(grads.len()));
    let sum = |g: &[f32], d: f64| g.iter().map(|&x| (x as f64 / d).powi(2)).sum::<f64>();
    let norm = (sum(head, divisor) + sum(tail, 1.0)).sqrt();
    let coef = max_norm / (norm + 1e-6);
    if coef < 1.0 {
        let c = coef as f32;
        grads.iter_mut().for_each(|g| *g *= c);
    }
    norm
}

/// Other step sizes for the first `len` parameters: `lr * lr_scale` and `eps * eps_scale`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PrefixScale {
    /// Parameters it covers, from the start of the vector.
    pub len: usize,
    /// Multiplies `lr` for them.
    pub lr_scale: f64,
    /// Multiplies `eps` for them.
    pub eps_scale: f64,
}

/// Adam's state for one flat parameter vector.
#[derive(Debug, Clone, PartialEq)]
pub struct Adam {
    /// Step size.
    pub lr: f64,
    /// First-moment decay. PyTorch: 0.9.
    pub beta1: f64,
    /// Second-moment decay. PyTorch: 0.999.
    pub beta2: f64,
    /// Added to the root of the second moment. PyTorch: 1e-8; SB3's PPO: 1e-5.
    pub eps: f64,
    /// Updates taken.
    pub steps: u64,
    /// First moments.
    pub m: Vec<f32>,
    /// Second moments.
    pub v: Vec<f32>,
    /// Another step size and epsilon for a prefix of the parameters (not state: set from the
    /// config by the learner that owns the optimiser).
    pub prefix: Option<PrefixScale>,
}

impl Adam {
    /// Fresh state for `n` parameters.
    pub fn new(n: usize, lr: f64, eps: f64) -> Self {
        Adam {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps,
            steps: 0,
            m: vec![0.0; n],
            v: vec![0.0; n],
            prefix: None,
        }
    }

    /// One update of `params` with `grads`, PyTorch's formula:
    /// `p -= lr / (1 - b1^t) * m / (sqrt(v) / sqrt(1 - b2^t) + eps)`.
    pub fn step(&mut self, params: &mut [f32], grads: &[f32]) {
        assert_eq!(params.len(), self.m.len(), "parameter count changed");
        assert_eq!(grads.len(), self.m.len(), "gradient count differs");
        self.steps += 1;
        let t = self.steps as i32;
        let bias1 = 1.0 - self.beta1.powi(t);
        let bias2_sqrt = (1.0 - self.beta2.powi(t)).sqrt() as f32;
        let (b1, b2) = (self.beta1 as f32, self.beta2 as f32);
        let split = self.prefix.map_or(0, |p| p.len.min(params.len()));
        let (lr_scale, eps_scale) = self
            .prefix
            .map_or((1.0, 1.0), |p| (p.lr_scale, p.eps_scale));
        let parts = [
            (0..split, self.lr * lr_scale, self.eps * eps_scale),
            (split..params.len(), self.lr, self.eps),
        ];
        for (range, lr, eps) in parts {
            let step_size = (lr / bias1) as f32;
            let eps = eps as f32;
            for (((p, &g), m), v) in params[range.clone()]
                .iter_mut()
                .zip(&grads[range.clone()])
                .zip(self.m[range.clone()].iter_mut())
                .zip(self.v[range].iter_mut())
            {
                *m = b1 * *m + (1.0 - b1) * g;
                *v = b2 * *v + (1.0 - b2) * g * g;
                *p -= step_size * *m / (v.sqrt() / bias2_sqrt + eps);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn global_norm_clip_scales_all_tensors_together() {
        // Norm of (3, 4, 0, 12) is 13; clipped to 6.5 everything halves (up to PyTorch's 1e-6).
        let mut g = vec![3.0, 4.0, 0.0, 12.0];
        let norm = clip_global_norm(&mut g, 6.5);
        assert_eq!(norm, 13.0);
        let c = 6.5 / (13.0 + 1e-6);
        for (a, b) in g.iter().zip([3.0, 4.0, 0.0, 12.0]) {
            assert!((*a as f64 - b * c).abs() < 1e-6);
        }
        // Below the limit nothing changes.
        let mut small = vec![0.3, 0.4];
        clip_global_norm(&mut small, 0.5 + 1e-3);
        assert_eq!(small, vec![0.3, 0.4]);
    }

    #[test]
    fn a_rescaled_prefix_steps_as_the_unscaled_parameters_would() {
        // W = (0.5, -0.3) with gradients g, against W' = W / 100 with gradients 100 g and the
        // prefix's lr / 100, eps * 100: W' stays W / 100 step after step.
        let d = 100.0f32;
        let mut w = vec![0.5f32, -0.3, 2.0];
        let mut w2 = vec![0.5 / d, -0.3 / d, 2.0];
        let mut a = Adam::new(3, 1e-2, 1e-5);
        let mut b = Adam::new(3, 1e-2, 1e-5);
        b.prefix = Some(PrefixScale {
            len: 2,
            lr_scale: 1.0 / d as f64,
            eps_scale: d as f64,
        });
        for g in [[0.1f32, -0.2, 0.3], [0.05, 0.0, -0.1], [1e-4, 0.3, 0.2]] {
            a.step(&mut w, &g);
            b.step(&mut w2, &[g[0] * d, g[1] * d, g[2]]);
        }
        for i in 0..2 {
            assert!(((w2[i] * d - w[i]) / w[i]).abs() < 1e-5, "{w:?} {w2:?}");
        }
        assert_eq!(w2[2], w[2]);
        // The clip counts the prefix's gradient divided by d: the same norm and coefficient.
        let mut g = vec![3.0f32, 4.0, 12.0];
        let mut g2 = vec![300.0f32, 400.0, 12.0];
        let n = clip_global_norm(&mut g, 6.5);
        let n2 = clip_global_norm_rescaled(&mut g2, 6.5, 2, 100.0);
        assert!((n - n2).abs() < 1e-9, "{n} {n2}");
        assert!((g2[0] / 100.0 - g[0]).abs() < 1e-6 && (g2[2] - g[2]).abs() < 1e-6);
    }

    #[test]
    fn adam_first_steps_match_hand_values() {
        // Step 1: m = 0.1 g, v = 0.001 g^2, bias-corrected m/sqrt(v) = sign(g): p -= lr * g/(|g| + eps').
        let mut p = vec![1.0f32, -2.0];
        let mut adam = Adam::new(2, 0.1, 1e-8);
        adam.step(&mut p, &[0.5, -4.0]);
        assert!((p[0] - 0.9).abs() < 1e-6, "{p:?}");
        assert!((p[1] + 1.9).abs() < 1e-6, "{p:?}");
        // Step 2 with the same gradient: still lr per step.
        adam.step(&mut p, &[0.5, -4.0]);
        assert!((p[0] - 0.8).abs() < 1e-5, "{p:?}");
        // Step 3 with gradient 0 on the first: m = 0.9*0.19*... computed by hand below.
        let (b1, b2) = (0.9f64, 0.999f64);
        let m = (1.0 - b1) * 0.5 * (b1 + 1.0) * b1; // m after steps 1, 2 then a zero gradient
        let v = (1.0 - b2) * 0.25 * (b2 + 1.0) * b2;
        let want = 0.8 - 0.1 / (1.0 - b1.powi(3)) * m / ((v / (1.0 - b2.powi(3))).sqrt() + 1e-8);
        adam.step(&mut p, &[0.0, -4.0]);
        assert!((p[0] as f64 - want).abs() < 1e-5, "{} vs {want}", p[0]);
    }
}
