//! The reward the policy learns from: `r = alpha r_s + beta r_r + (1 - alpha - beta) r_e`
//! (docs/paper_setup.md section 4.3), optionally with each stream first divided by its running
//! root mean square (`auto_balance`, beyond the paper).
//!
//! Why RMS and not a standard score: it keeps signs and zeros (an extrinsic reward of 0 stays 0,
//! intrinsic rewards stay non-negative) and only removes each stream's scale, which is what makes
//! one `alpha` mean the same thing on JellyBean (rewards 0/±1, errors ~1e2 x scale_s) as on
//! CartPole (rewards 0/-1, errors ~1e-2).

/// Running root mean square of one stream.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RunningRms {
    /// Samples seen.
    pub count: u64,
    /// Mean of the squares.
    pub mean_square: f64,
}

impl RunningRms {
    /// Takes in samples.
    pub fn update(&mut self, xs: &[f32]) {
        for &x in xs {
            self.count += 1;
            self.mean_square += ((x as f64).powi(2) - self.mean_square) / self.count as f64;
        }
    }

    /// The current scale; 1 before any non-zero sample, so nothing is divided by 0.
    pub fn scale(&self) -> f64 {
        let rms = self.mean_square.sqrt();
        if rms > 1e-12 { rms } else { 1.0 }
    }
}

/// Mixes extrinsic and intrinsic rewards for the learner.
#[derive(Debug, Clone, PartialEq)]
pub struct Mixer {
    /// Weight of the state reward.
    pub alpha: f64,
    /// Weight of the reward-model reward.
    pub beta: f64,
    /// Running scales of (extrinsic, state, reward-model) rewards when balancing.
    pub balance: Option<[RunningRms; 3]>,
}

impl Mixer {
    /// A mixer with the given weights; `auto_balance` turns the running scales on.
    pub fn new(alpha: f64, beta: f64, auto_balance: bool) -> Self {
        Mixer {
            alpha,
            beta,
            balance: auto_balance.then(Default::default),
        }
    }

    /// The mixed rewards of one rollout. `reward` may be empty (no reward model); with
    /// balancing on, the scales take in this rollout before it is mixed.
    pub fn mix(&mut self, extrinsic: &[f32], state: &[f32], reward: &[f32]) -> Vec<f32> {
        assert_eq!(
            extrinsic.len(),
            state.len(),
            "one state reward per transition"
        );
        let [se, ss, sr] = match &mut self.balance {
            Some(b) => {
                b[0].update(extrinsic);
                b[1].update(state);
                b[2].update(reward);
                [b[0].scale(), b[1].scale(), b[2].scale()]
            }
            None => [1.0; 3],
        };
        let (a, b) = (self.alpha, self.beta);
        (0..extrinsic.len())
            .map(|i| {
                let rr = reward.get(i).copied().unwrap_or(0.0) as f64;
                (a * state[i] as f64 / ss + b * rr / sr + (1.0 - a - b) * extrinsic[i] as f64 / se)
                    as f32
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_papers_weighting_by_hand() {
        let mut m = Mixer::new(0.85, 0.0, false);
        let r = m.mix(&[1.0, 0.0], &[2.0, 4.0], &[]);
        // 0.85 * 2 + 0.15 * 1 = 1.85; 0.85 * 4 = 3.4.
        assert!(
            (r[0] - 1.85).abs() < 1e-6 && (r[1] - 3.4).abs() < 1e-6,
            "{r:?}"
        );
        let mut m = Mixer::new(0.15, 0.15, false);
        let r = m.mix(&[-1.0], &[1.0], &[2.0]);
        // 0.15 + 0.3 - 0.7 = -0.25.
        assert!((r[0] + 0.25).abs() < 1e-6, "{r:?}");
    }

    #[test]
    fn balancing_divides_each_stream_by_its_rms() {
        let mut m = Mixer::new(0.5, 0.0, true);
        // Extrinsic RMS sqrt((1 + 0 + 1 + 0) / 4) = 0.707; state RMS 100.
        let r = m.mix(&[1.0, 0.0, -1.0, 0.0], &[100.0; 4], &[]);
        let want0 = 0.5 * 1.0 + 0.5 / 0.5f64.sqrt();
        assert!((r[0] as f64 - want0).abs() < 1e-5, "{r:?}");
        assert!((r[1] - 0.5).abs() < 1e-6);
        // Scaling a stream by 1000 changes nothing once balanced.
        let mut big = Mixer::new(0.5, 0.0, true);
        let rb = big.mix(&[1.0, 0.0, -1.0, 0.0], &[1e5; 4], &[]);
        for (a, b) in r.iter().zip(&rb) {
            assert!((a - b).abs() < 1e-5);
        }
        // All-zero streams are left as they are.
        let mut z = Mixer::new(0.5, 0.0, true);
        assert_eq!(z.mix(&[0.0], &[0.0], &[]), vec![0.0]);
    }
}
