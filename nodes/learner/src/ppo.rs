//! PPO as Stable-Baselines3 0.10 runs it (SPEC section 3): GAE with the soft horizon cutting
//! bootstrapping, shuffled minibatches, per-minibatch advantage normalisation, the clipped
//! surrogate, an unclipped MSE value loss, the entropy bonus, and Adam after a global-norm clip.

use crate::nets::NetSpec;
use burn::tensor::activation::log_softmax;
use burn::tensor::{Device, Int, Tensor, TensorData};
use lifelong_config::algorithm::PpoConfig;
use lifelong_env::rng::Xoshiro256PlusPlus;
use lifelong_nn::adam::{Adam, clip_global_norm};
use lifelong_nn::math::{explained_variance, log_softmax_at, shuffle};
use lifelong_nn::params::{Params, flat_grads, to_vec};

/// Generalised advantage estimation. `values` has one more entry than `rewards` (the value of
/// the observation after the last step); `dones[t] = 1` when step `t` ended a soft horizon, which
/// stops both the bootstrap `V(s_{t+1})` and the advantage trace. Returns (advantages, returns).
pub fn gae(
    rewards: &[f32],
    values: &[f32],
    dones: &[u8],
    gamma: f64,
    lambda: f64,
) -> (Vec<f32>, Vec<f32>) {
    let n = rewards.len();
    assert_eq!(
        values.len(),
        n + 1,
        "values need the bootstrap value at the end"
    );
    assert_eq!(dones.len(), n);
    let mut adv = vec![0.0f32; n];
    let mut last = 0.0f64;
    for t in (0..n).rev() {
        let next_non_terminal = 1.0 - dones[t] as f64;
        let delta =
            rewards[t] as f64 + gamma * values[t + 1] as f64 * next_non_terminal - values[t] as f64;
        last = delta + gamma * lambda * next_non_terminal * last;
        adv[t] = last as f32;
    }
    let returns = adv.iter().zip(values).map(|(a, v)| a + v).collect();
    (adv, returns)
}

/// Advantages normalised as SB3 does per minibatch: `(a - mean) / (std + 1e-8)`, with PyTorch's
/// unbiased standard deviation. A single advantage is left as it is (its std is undefined).
pub fn normalize(adv: &mut [f32]) {
    let n = adv.len();
    if n < 2 {
        return;
    }
    let mean = adv.iter().map(|&a| a as f64).sum::<f64>() / n as f64;
    let var = adv.iter().map(|&a| (a as f64 - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    let std = var.sqrt();
    adv.iter_mut()
        .for_each(|a| *a = ((*a as f64 - mean) / (std + 1e-8)) as f32);
}

/// The PPO loss of one minibatch and its parts.
pub struct Loss {
    /// `policy + ent_coef * entropy_loss + vf_coef * value`.
    pub total: Tensor<1>,
    /// Clipped surrogate (to minimise).
    pub policy: Tensor<1>,
    /// MSE of the value against the returns.
    pub value: Tensor<1>,
    /// Mean entropy of the policy.
    pub entropy: Tensor<1>,
    /// Log-probabilities of the taken actions `[batch]`, for statistics.
    pub log_prob: Tensor<1>,
}

/// SB3's loss from logits `[B, A]`, values `[B, 1]`, actions `[B]`, and per-sample old
/// log-probabilities, (normalised) advantages and returns `[B]`.
#[allow(clippy::too_many_arguments)]
pub fn loss(
    logits: Tensor<2>,
    values: Tensor<2>,
    actions: Tensor<1, Int>,
    old_log_prob: Tensor<1>,
    advantages: Tensor<1>,
    returns: Tensor<1>,
    clip_range: f64,
    ent_coef: f64,
    vf_coef: f64,
) -> Loss {
    let b = actions.dims()[0];
    let log_probs = log_softmax(logits, 1);
    let log_prob = log_probs
        .clone()
        .gather(1, actions.reshape([b, 1]))
        .reshape([b]);
    let entropy = (log_probs.clone().exp() * log_probs)
        .sum_dim(1)
        .neg()
        .mean();
    let ratio = (log_prob.clone() - old_log_prob).exp();
    let surrogate = advantages.clone() * ratio.clone();
    let clipped = advantages * ratio.clamp(1.0 - clip_range, 1.0 + clip_range);
    let policy = surrogate.min_pair(clipped).mean().neg();
    let value = (returns - values.reshape([b])).square().mean();
    let total =
        policy.clone() - entropy.clone().mul_scalar(ent_coef) + value.clone().mul_scalar(vf_coef);
    Loss {
        total,
        policy,
        value,
        entropy,
        log_prob,
    }
}

/// One rollout as the learner sees it.
#[derive(Debug, Clone, Copy)]
pub struct Rollout<'a> {
    /// `n + 1` observations, each `obs_len` floats.
    pub obs: &'a [f32],
    /// `n` actions.
    pub actions: &'a [u32],
    /// `n` rewards (extrinsic, or mixed with intrinsic ones by the caller).
    pub rewards: &'a [f32],
    /// `n` soft-horizon ends.
    pub dones: &'a [u8],
}

/// What one PPO update did, averaged over its minibatches (SB3's logger names).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TrainStats {
    /// train/policy_gradient_loss.
    pub policy_loss: f64,
    /// train/value_loss.
    pub value_loss: f64,
    /// train/entropy_loss (negative mean entropy).
    pub entropy_loss: f64,
    /// train/approx_kl: mean of `(ratio - 1) - log ratio` over the last epoch.
    pub approx_kl: f64,
    /// train/clip_fraction.
    pub clip_fraction: f64,
    /// Mean global gradient norm before clipping.
    pub grad_norm: f64,
    /// train/explained_variance of the rollout's values.
    pub explained_variance: f64,
    /// Gradient steps taken.
    pub gradient_steps: u64,
}

/// The PPO learner: parameters, optimiser and the RNG that shuffles minibatches.
#[derive(Debug, Clone)]
pub struct Ppo {
    /// Hyperparameters.
    pub config: PpoConfig,
    /// The network.
    pub net: NetSpec,
    /// Current parameters (the policy the actor should act with).
    pub params: Params,
    /// Optimiser state.
    pub adam: Adam,
    /// Minibatch shuffling.
    pub rng: Xoshiro256PlusPlus,
    /// Updates done (one per rollout).
    pub updates: u64,
    train: Device,
    infer: Device,
}

impl Ppo {
    /// A fresh learner: parameters initialised from `seed`, SB3's Adam.
    pub fn new(config: PpoConfig, net: NetSpec, seed: u64) -> Self {
        let mut init_rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let params = net.init(&mut init_rng);
        let adam = Adam::new(params.len(), config.learning_rate, config.adam_eps);
        Self::from_state(
            config,
            net,
            params,
            adam,
            Xoshiro256PlusPlus::seed_from_u64(lifelong_env::rng::mix64(seed ^ 0x5EED)),
            0,
        )
    }

    /// A learner from saved state (checkpoints).
    pub fn from_state(
        config: PpoConfig,
        net: NetSpec,
        params: Params,
        adam: Adam,
        rng: Xoshiro256PlusPlus,
        updates: u64,
    ) -> Self {
        let infer = Device::flex();
        let train = infer.clone().autodiff();
        Ppo {
            config,
            net,
            params,
            adam,
            rng,
            updates,
            train,
            infer,
        }
    }

    /// Values and action log-probabilities of every observation under the current parameters,
    /// without gradients (what SB3 records while collecting).
    pub fn evaluate(&self, obs: &[f32], actions: &[u32]) -> (Vec<f32>, Vec<f32>) {
        let p = self.params.to_tensors(&self.infer, false);
        let out = self.net.forward(&p, obs, &self.infer);
        let values = to_vec(out.value.expect("actor-critic"));
        let logits = to_vec(out.actions);
        let a = self.net.n_actions;
        let log_probs = actions
            .iter()
            .enumerate()
            .map(|(i, &act)| log_softmax_at(&logits[i * a..(i + 1) * a], act as usize))
            .collect();
        (values, log_probs)
    }

    /// One PPO update on a rollout (10 epochs of shuffled minibatches by default).
    pub fn learn(&mut self, r: &Rollout<'_>) -> TrainStats {
        let evaluated = self.evaluate(r.obs, r.actions);
        self.learn_evaluated(r, evaluated)
    }

    /// [`Ppo::learn`] with the rollout's values and log-probabilities already computed by
    /// [`Ppo::evaluate`] under the current parameters (the rewards are not needed for those,
    /// so a learner can evaluate while it waits for intrinsic rewards).
    pub fn learn_evaluated(
        &mut self,
        r: &Rollout<'_>,
        (values, old_log_prob): (Vec<f32>, Vec<f32>),
    ) -> TrainStats {
        let n = r.actions.len();
        let obs_len = self.net.obs_len();
        assert_eq!(r.obs.len(), (n + 1) * obs_len, "rollout observations");
        if n == 0 {
            return TrainStats::default();
        }
        let (advantages, returns) = gae(
            r.rewards,
            &values,
            r.dones,
            self.config.gamma,
            self.config.gae_lambda,
        );
        let mut stats = TrainStats {
            explained_variance: explained_variance(&values[..n], &returns),
            ..Default::default()
        };
        let batch_size = (self.config.batch_size as usize).max(1);
        let mut order: Vec<usize> = (0..n).collect();
        let (mut kl_sum, mut kl_n, mut clipped, mut counted) = (0.0, 0usize, 0usize, 0usize);
        for epoch in 0..self.config.n_epochs {
            shuffle(&mut order, &mut self.rng);
            let last_epoch = epoch + 1 == self.config.n_epochs;
            for chunk in order.chunks(batch_size) {
                let b = chunk.len();
                let mut x = Vec::with_capacity(b * obs_len);
                for &i in chunk {
                    x.extend_from_slice(&r.obs[i * obs_len..(i + 1) * obs_len]);
                }
                let mut adv: Vec<f32> = chunk.iter().map(|&i| advantages[i]).collect();
                if self.config.normalize_advantage {
                    normalize(&mut adv);
                }
                let pick = |v: &[f32]| chunk.iter().map(|&i| v[i]).collect::<Vec<f32>>();
                let old: Vec<f32> = pick(&old_log_prob);
                let acts: Vec<i64> = chunk.iter().map(|&i| r.actions[i] as i64).collect();
                let d = &self.train;
                let p = self.params.to_tensors(d, true);
                let out = self.net.forward(&p, &x, d);
                let l = loss(
                    out.actions,
                    out.value.expect("actor-critic"),
                    Tensor::from_data(TensorData::new(acts, [b]), d),
                    Tensor::from_data(TensorData::new(old.clone(), [b]), d),
                    Tensor::from_data(TensorData::new(adv, [b]), d),
                    Tensor::from_data(TensorData::new(pick(&returns), [b]), d),
                    self.config.clip_range,
                    self.config.ent_coef,
                    self.config.vf_coef,
                );
                let grads = l.total.backward();
                let mut g = flat_grads(&p, &self.params.layout, &grads);
                stats.grad_norm += clip_global_norm(&mut g, self.config.max_grad_norm);
                self.adam.step(&mut self.params.values, &g);
                stats.gradient_steps += 1;
                stats.policy_loss += scalar(l.policy);
                stats.value_loss += scalar(l.value);
                stats.entropy_loss -= scalar(l.entropy);
                if last_epoch {
                    let lp = to_vec(l.log_prob.detach());
                    for (new, old) in lp.iter().zip(&old) {
                        let log_ratio = (new - old) as f64;
                        kl_sum += log_ratio.exp() - 1.0 - log_ratio;
                        kl_n += 1;
                        clipped +=
                            ((log_ratio.exp() - 1.0).abs() > self.config.clip_range) as usize;
                        counted += 1;
                    }
                }
            }
        }
        let k = stats.gradient_steps.max(1) as f64;
        stats.policy_loss /= k;
        stats.value_loss /= k;
        stats.entropy_loss /= k;
        stats.grad_norm /= k;
        stats.approx_kl = kl_sum / kl_n.max(1) as f64;
        stats.clip_fraction = clipped as f64 / counted.max(1) as f64;
        self.updates += 1;
        stats
    }
}

fn scalar(t: Tensor<1>) -> f64 {
    to_vec(t.detach())[0] as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gae_by_hand_with_a_soft_horizon_cut() {
        // gamma 0.5, lambda 0.5; the horizon ends after step 1.
        let rewards = [1.0, 2.0, 3.0];
        let values = [0.5, 1.0, 1.5, 2.0];
        let dones = [0, 1, 0];
        let (adv, ret) = gae(&rewards, &values, &dones, 0.5, 0.5);
        // t=2: delta = 3 + 0.5*2 - 1.5 = 2.5; A2 = 2.5.
        // t=1: cut: delta = 2 - 1 = 1; A1 = 1 (no trace from t=2).
        // t=0: delta = 1 + 0.5*1 - 0.5 = 1; A0 = 1 + 0.25*1 = 1.25.
        assert_eq!(adv, vec![1.25, 1.0, 2.5]);
        assert_eq!(ret, vec![1.75, 2.0, 4.0]);
    }

    #[test]
    fn normalisation_uses_the_unbiased_std() {
        let mut a = [1.0, 2.0, 3.0];
        normalize(&mut a);
        // mean 2, unbiased std 1.
        for (x, want) in a.iter().zip([-1.0, 0.0, 1.0]) {
            assert!((x - want).abs() < 1e-6);
        }
    }

    #[test]
    fn clipped_surrogate_on_chosen_ratios() {
        let d = Device::flex();
        // Two actions with equal logits: log-prob ln(1/2) for both.
        let logits = Tensor::<2>::from_data(TensorData::new(vec![0.0f32; 6], [3, 2]), &d);
        let values = Tensor::<2>::from_data(TensorData::new(vec![1.0f32, 2.0, 3.0], [3, 1]), &d);
        let actions = Tensor::<1, Int>::from_data(TensorData::new(vec![0i64, 1, 0], [3]), &d);
        let lp = 0.5f32.ln();
        // Ratios exp(lp - old): 1.5, 0.5, 1.1.
        let old: Vec<f32> = [1.5f32, 0.5, 1.1].iter().map(|r| lp - r.ln()).collect();
        let adv = vec![1.0f32, 1.0, -2.0];
        let ret = vec![2.0f32, 2.0, 1.0];
        let t = |v: Vec<f32>| Tensor::<1>::from_data(TensorData::new(v, [3]), &d);
        let l = loss(
            logits,
            values,
            actions,
            t(old),
            t(adv),
            t(ret),
            0.2,
            0.01,
            0.5,
        );
        // min(1*1.5, 1*1.2) = 1.2; min(0.5, 0.8) = 0.5; min(-2.2, -2.2) = -2.2 -> mean -0.5/3.
        let policy = scalar(l.policy);
        assert!(
            (policy - (-(1.2 + 0.5 - 2.2) / 3.0)).abs() < 1e-5,
            "{policy}"
        );
        // MSE: (1, 0, 4) / 3.
        assert!((scalar(l.value) - 5.0 / 3.0).abs() < 1e-5);
        // Entropy of a fair coin: ln 2.
        let ent = scalar(l.entropy);
        assert!((ent - 2f64.ln()).abs() < 1e-5);
        let total = scalar(l.total);
        assert!((total - (policy - 0.01 * ent + 0.5 * 5.0 / 3.0)).abs() < 1e-5);
    }
}
