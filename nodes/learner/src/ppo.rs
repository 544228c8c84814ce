//! PPO as Stable-Baselines3 0.10 runs it (docs/paper_setup.md section 3.1): GAE with the soft
//! horizon cutting bootstrapping, shuffled minibatches, per-minibatch advantage normalisation, the
//! clipped surrogate, an unclipped MSE value loss, the entropy bonus, and Adam after a global-norm
//! clip.

use crate::nets::NetSpec;
use burn::tensor::activation::log_softmax;
use burn::tensor::{Device, Int, Tensor, TensorData};
use lifelong_config::algorithm::{Gradients, PpoConfig};
use lifelong_nn::adam::{Adam, PrefixScale, clip_global_norm, clip_global_norm_rescaled};
use lifelong_nn::math::{explained_variance, log_softmax_at, shuffle};
use lifelong_nn::params::{Params, flat_grads, to_vec};
use lifelong_numerics::rng::Xoshiro256PlusPlus;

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
    /// The environment step of the first observation (where a recurrent net's sequences
    /// start follows from it).
    pub first_step: u64,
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
    /// How much of the network still learns (the CNN only).
    pub plasticity: Option<Plasticity>,
}

/// The diagnostics of [`crate::plasticity`] for one update of the CNN: the hidden layers from
/// the last minibatch's forward pass, the norms after the update.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Plasticity {
    /// Per hidden layer (conv1, conv2, features), the fraction of dormant units at each of
    /// [`crate::plasticity::DORMANT_TAUS`].
    pub dormant: Vec<Vec<f64>>,
    /// srank of the 128 features over the minibatch.
    pub feature_srank: f64,
    /// Effective rank of the 128 features over the minibatch.
    pub feature_effective_rank: f64,
    /// L2 norm of each weight matrix after the update, in layout order.
    pub weight_norms: Vec<f64>,
    /// Mean L2 norm of the first layer's weight gradient over the minibatches, before the clip.
    pub first_layer_grad_norm: f64,
}

/// The names of the hidden layers of [`Plasticity::dormant`].
pub const HIDDEN_LAYERS: [&str; 3] = ["conv1", "conv2", "features"];

impl Plasticity {
    /// The train.csv columns, for a network whose weight matrices are `weights` (names).
    pub fn columns(weights: &[String]) -> Vec<String> {
        let mut c = Vec::new();
        for layer in HIDDEN_LAYERS {
            for tau in crate::plasticity::DORMANT_TAUS {
                c.push(format!("{layer}_dormant_{tau}"));
            }
        }
        c.extend(["features_srank".into(), "features_effective_rank".into()]);
        c.extend(weights.iter().map(|w| format!("{w}_norm")));
        c.push("conv1.weight_grad_norm".into());
        c
    }

    /// The values of [`Plasticity::columns`], in order.
    pub fn values(&self) -> Vec<f64> {
        let mut v: Vec<f64> = self.dormant.iter().flatten().copied().collect();
        v.extend([self.feature_srank, self.feature_effective_rank]);
        v.extend(&self.weight_norms);
        v.push(self.first_layer_grad_norm);
        v
    }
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
        let mut params = net.init(&mut init_rng);
        // The same draws, the first layer divided: W' = W / N (see `first_layer_scale`).
        if config.first_layer_divisor > 1 {
            let d = config.first_layer_divisor as f32;
            params.slice_mut(0).iter_mut().for_each(|w| *w /= d);
        }
        let adam = Adam::new(params.len(), config.learning_rate, config.adam_eps);
        Self::from_state(
            config,
            net,
            params,
            adam,
            Xoshiro256PlusPlus::seed_from_u64(lifelong_numerics::rng::mix64(seed ^ 0x5EED)),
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
        let mut adam = adam;
        adam.prefix = first_layer_scale(&config, &params);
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

    /// Values and action log-probabilities of every observation of a rollout under the current
    /// parameters, without gradients (what SB3 records while collecting); a recurrent net reads
    /// them in the sequences its actor acted in. The rewards are not read.
    pub fn evaluate(&self, r: &Rollout<'_>) -> (Vec<f32>, Vec<f32>) {
        let (obs, actions) = (r.obs, r.actions);
        let a = self.net.n_actions;
        if self.by_hand() {
            let (logits, values) =
                crate::mlp_by_hand::forward(&self.params, obs, obs.len() / self.net.obs_len());
            let log_probs = actions
                .iter()
                .enumerate()
                .map(|(i, &act)| log_softmax_at(&logits[i * a..(i + 1) * a], act as usize))
                .collect();
            return (values, log_probs);
        }
        let p = self.params.to_tensors(&self.infer, false);
        let out = match self.net.memory {
            None => self.net.forward(&p, obs, &self.infer),
            Some(m) => {
                let seqs = m.sequences(r.first_step, obs.len() / self.net.obs_len(), r.dones);
                self.net.forward_sequences(&p, obs, &seqs, &self.infer)
            }
        };
        let values = to_vec(out.value.expect("actor-critic"));
        let logits = to_vec(out.actions);
        let log_probs = actions
            .iter()
            .enumerate()
            .map(|(i, &act)| log_softmax_at(&logits[i * a..(i + 1) * a], act as usize))
            .collect();
        (values, log_probs)
    }

    /// One PPO update on a rollout (10 epochs of shuffled minibatches by default).
    pub fn learn(&mut self, r: &Rollout<'_>) -> TrainStats {
        let evaluated = self.evaluate(r);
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
        let mut kl = LastEpoch::default();
        let by_hand = self.by_hand();
        let cnn = self.diagnoses();
        let first_layer = self.params.layout.first().map_or(0, |p| p.len());
        let (mut plasticity, mut first_grad) = (None, 0.0);
        let mut minibatches = Minibatches::new(self.net.memory, r, batch_size);
        for epoch in 0..self.config.n_epochs {
            let batches = minibatches.shuffled(&mut self.rng);
            let last_epoch = epoch + 1 == self.config.n_epochs;
            let chunks = batches.len();
            for (k, (chunk, seqs)) in batches.into_iter().enumerate() {
                let chunk = &chunk[..];
                let b = chunk.len();
                let mut adv: Vec<f32> = chunk.iter().map(|&i| advantages[i]).collect();
                if self.config.normalize_advantage {
                    normalize(&mut adv);
                }
                let pick = |v: &[f32]| chunk.iter().map(|&i| v[i]).collect::<Vec<f32>>();
                let old: Vec<f32> = pick(&old_log_prob);
                let acts: Vec<i64> = chunk.iter().map(|&i| r.actions[i] as i64).collect();
                let returns_b = pick(&returns);
                // The minibatch's observations, one after the other.
                let gather = || -> Vec<f32> {
                    let mut x = Vec::with_capacity(b * obs_len);
                    for &i in chunk {
                        x.extend_from_slice(&r.obs[i * obs_len..(i + 1) * obs_len]);
                    }
                    x
                };
                let step = if by_hand {
                    crate::mlp_by_hand::loss_and_gradient(
                        &self.net,
                        &self.params,
                        &crate::mlp_by_hand::Minibatch {
                            obs: &gather(),
                            actions: &acts,
                            old_log_prob: &old,
                            advantages: &adv,
                            returns: &returns_b,
                        },
                        self.config.clip_range,
                        self.config.ent_coef,
                        self.config.vf_coef,
                    )
                } else {
                    let d = &self.train;
                    let p = self.params.to_tensors(d, true);
                    let out = match &seqs {
                        None => self.net.forward(&p, &gather(), d),
                        Some(seqs) => self.net.forward_sequences(&p, r.obs, seqs, d),
                    };
                    if cnn && last_epoch && k + 1 == chunks {
                        plasticity = Some(hidden_health(&out.hidden));
                    }
                    let l = loss(
                        out.actions,
                        out.value.expect("actor-critic"),
                        Tensor::from_data(TensorData::new(acts, [b]), d),
                        Tensor::from_data(TensorData::new(old.clone(), [b]), d),
                        Tensor::from_data(TensorData::new(adv, [b]), d),
                        Tensor::from_data(TensorData::new(returns_b, [b]), d),
                        self.config.clip_range,
                        self.config.ent_coef,
                        self.config.vf_coef,
                    );
                    let grads = l.total.backward();
                    LossGradient {
                        grad: flat_grads(&p, &self.params.layout, &grads),
                        policy: scalar(l.policy),
                        value: scalar(l.value),
                        entropy: scalar(l.entropy),
                        log_prob: to_vec(l.log_prob.detach()),
                    }
                };
                let mut g = step.grad;
                if cnn {
                    first_grad += crate::plasticity::norm(&g[..first_layer]);
                }
                stats.grad_norm += match self.adam.prefix {
                    None => clip_global_norm(&mut g, self.config.max_grad_norm),
                    Some(p) => clip_global_norm_rescaled(
                        &mut g,
                        self.config.max_grad_norm,
                        p.len,
                        1.0 / p.lr_scale,
                    ),
                };
                self.adam.step(&mut self.params.values, &g);
                stats.gradient_steps += 1;
                stats.policy_loss += step.policy;
                stats.value_loss += step.value;
                stats.entropy_loss -= step.entropy;
                if last_epoch {
                    kl.add(&step.log_prob, &old, self.config.clip_range);
                }
            }
        }
        let k = stats.gradient_steps.max(1) as f64;
        stats.policy_loss /= k;
        stats.value_loss /= k;
        stats.entropy_loss /= k;
        stats.grad_norm /= k;
        stats.approx_kl = kl.sum / kl.n.max(1) as f64;
        stats.clip_fraction = kl.clipped as f64 / kl.n.max(1) as f64;
        stats.plasticity = plasticity.map(|mut h: Plasticity| {
            h.weight_norms = self
                .params
                .layout
                .iter()
                .enumerate()
                .filter(|(_, s)| s.name.ends_with(".weight"))
                .map(|(i, _)| crate::plasticity::norm(self.params.slice(i)))
                .collect();
            h.first_layer_grad_norm = first_grad / k;
            h
        });
        self.updates += 1;
        stats
    }

    /// Whether its gradients are the hand-written ones of [`crate::mlp_by_hand`]: SB3's MLP
    /// actor-critic under `gradients: by_hand`.
    pub fn by_hand(&self) -> bool {
        self.config.gradients == Gradients::ByHand
            && crate::mlp_by_hand::applies(&self.net)
            && self.adam.prefix.is_none()
    }

    /// Whether its updates report [`Plasticity`]: the CNN's do.
    pub fn diagnoses(&self) -> bool {
        matches!(self.net.body, crate::nets::Body::Cnn { .. })
    }

    /// The names of the weight matrices, whose norms [`Plasticity`] keeps.
    pub fn weight_names(&self) -> Vec<String> {
        self.params
            .layout
            .iter()
            .filter(|s| s.name.ends_with(".weight"))
            .map(|s| s.name.clone())
            .collect()
    }
}

/// One minibatch's loss, in parts, and its gradient: what either way of differentiating
/// ([`crate::mlp_by_hand`] or burn's autodiff) hands the update.
pub struct LossGradient {
    /// Flat gradient of `policy - ent_coef * entropy + vf_coef * value`, in the layout's order.
    pub grad: Vec<f32>,
    /// Clipped surrogate (to minimise).
    pub policy: f64,
    /// MSE of the values against the returns.
    pub value: f64,
    /// Mean entropy.
    pub entropy: f64,
    /// Log-probabilities of the taken actions under the parameters before the step.
    pub log_prob: Vec<f32>,
}

/// The last epoch's approximate KL and clip fraction (SB3's), summed over its transitions.
#[derive(Default)]
struct LastEpoch {
    sum: f64,
    n: usize,
    clipped: usize,
}

impl LastEpoch {
    fn add(&mut self, new: &[f32], old: &[f32], clip_range: f64) {
        for (new, old) in new.iter().zip(old) {
            let log_ratio = (new - old) as f64;
            self.sum += log_ratio.exp() - 1.0 - log_ratio;
            self.n += 1;
            self.clipped += ((log_ratio.exp() - 1.0).abs() > clip_range) as usize;
        }
    }
}

/// A minibatch: the rollout indices of its transitions and, for a recurrent net, the sequences
/// they make (the indices in the same order).
type Minibatch = (Vec<usize>, Option<Vec<std::ops::Range<usize>>>);

/// A rollout's minibatches: shuffled transitions cut into `batch_size` (SB3), or for a
/// recurrent net shuffled sequences, as many to a minibatch as make `batch_size` transitions
/// (the paper's chunks of 8, eight to SB3's minibatch of 64).
struct Minibatches {
    order: Vec<usize>,
    seqs: Option<Vec<std::ops::Range<usize>>>,
    batch_size: usize,
}

impl Minibatches {
    fn new(memory: Option<crate::Memory>, r: &Rollout<'_>, batch_size: usize) -> Self {
        let n = r.actions.len();
        let seqs = memory.map(|m| m.sequences(r.first_step, n, r.dones));
        let items = seqs.as_ref().map_or(n, Vec::len);
        Minibatches {
            order: (0..items).collect(),
            seqs,
            batch_size,
        }
    }

    /// One epoch's minibatches: each the rollout indices of its transitions and, for a
    /// recurrent net, the sequences they make (the indices in the same order).
    fn shuffled(&mut self, rng: &mut Xoshiro256PlusPlus) -> Vec<Minibatch> {
        shuffle(&mut self.order, rng);
        let Some(seqs) = &self.seqs else {
            return self
                .order
                .chunks(self.batch_size)
                .map(|c| (c.to_vec(), None))
                .collect();
        };
        let mut out = Vec::new();
        let (mut rows, mut group) = (Vec::new(), Vec::new());
        for &s in &self.order {
            rows.extend(seqs[s].clone());
            group.push(seqs[s].clone());
            if rows.len() >= self.batch_size {
                out.push((std::mem::take(&mut rows), Some(std::mem::take(&mut group))));
            }
        }
        if !rows.is_empty() {
            out.push((rows, Some(group)));
        }
        out
    }
}

/// Adam's step for the first layer under `first_layer_divisor: N`. With inputs divided by N the
/// first layer computes `W (x / N)`; `W' = W / N` on the raw inputs computes the same. Its
/// gradient is then N times `W`'s, so Adam's first and second moments are N and N^2 times
/// theirs, and `W`'s step `lr m / (sqrt v + eps)` is `W'`'s `lr m' / (sqrt v' + N eps)`: for `W'`
/// that is `N` times smaller, so `lr / N` and `eps * N`; the global-norm clip counts `W'`'s
/// gradient divided by N (`clip_global_norm_rescaled`). What is not matched is the rounding: `x /
/// N` in f32 and `W / N` round differently, so the runs agree to float precision at first and
/// part in the bits later.
fn first_layer_scale(config: &PpoConfig, params: &Params) -> Option<PrefixScale> {
    let d = config.first_layer_divisor as f64;
    (config.first_layer_divisor > 1).then(|| PrefixScale {
        len: params.layout.first().map_or(0, |p| p.len()),
        lr_scale: 1.0 / d,
        eps_scale: d,
    })
}

/// Dormant units per hidden layer and the rank of the features, from a forward pass's
/// [`crate::nets::Output::hidden`].
fn hidden_health(hidden: &[Tensor<2>]) -> Plasticity {
    use crate::plasticity::{
        DORMANT_TAUS, SRANK_DELTA, dormant_fractions, effective_rank, singular_values, srank,
    };
    let mut h = Plasticity::default();
    for (i, t) in hidden.iter().enumerate() {
        let [rows, units] = t.dims();
        let values = to_vec(t.clone().detach());
        h.dormant
            .push(dormant_fractions(&values, units, &DORMANT_TAUS));
        if i + 1 == hidden.len() {
            let s = singular_values(&values, rows, units);
            h.feature_srank = srank(&s, SRANK_DELTA) as f64;
            h.feature_effective_rank = effective_rank(&s);
        }
    }
    h
}

fn scalar(t: Tensor<1>) -> f64 {
    to_vec(t.detach())[0] as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cnn_update_reports_its_plasticity_and_an_mlp_update_does_not() {
        use crate::nets::{Body, Head, InputScaling};
        let net = NetSpec {
            body: Body::Cnn { side: 11 },
            head: Head::ActorCritic,
            n_actions: 3,
            input_scaling: InputScaling::AsIs,
            memory: None,
        };
        let config = PpoConfig {
            n_steps: 128,
            n_epochs: 2,
            ..PpoConfig::default()
        };
        let mut ppo = Ppo::new(config.clone(), net, 7);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let n = 128;
        let obs: Vec<f32> = (0..(n + 1) * net.obs_len())
            .map(|_| (rng.below(10) == 0) as u8 as f32)
            .collect();
        let actions: Vec<u32> = (0..n).map(|_| rng.below(3) as u32).collect();
        let rewards: Vec<f32> = (0..n).map(|i| (i % 7 == 0) as u8 as f32).collect();
        let r = Rollout {
            first_step: 0,
            obs: &obs,
            actions: &actions,
            rewards: &rewards,
            dones: &vec![0; n],
        };
        let s = ppo.learn(&r);
        let h = s.plasticity.expect("the CNN reports its plasticity");
        assert_eq!(h.dormant.len(), 3);
        assert!(h.dormant.iter().flatten().all(|f| (0.0..=1.0).contains(f)));
        // At tau = 0.025 at least as many units are dormant as at 0.
        assert!(h.dormant.iter().all(|d| d[1] >= d[0]));
        // 64 samples of 128 features: srank at most 64.
        assert!((1.0..=64.0).contains(&h.feature_srank), "{h:?}");
        assert!(h.feature_effective_rank >= 1.0 && h.feature_effective_rank <= 64.0);
        let names = ppo.weight_names();
        assert_eq!(names[0], "conv1.weight");
        assert_eq!(h.weight_norms.len(), names.len());
        assert_eq!(
            h.weight_norms[0],
            crate::plasticity::norm(ppo.params.slice(0))
        );
        assert!(h.first_layer_grad_norm > 0.0);
        assert_eq!(Plasticity::columns(&names).len(), h.values().len());
        // The MLP's updates carry none.
        let mlp = NetSpec {
            body: Body::Mlp { obs_len: 4 },
            head: Head::ActorCritic,
            n_actions: 2,
            input_scaling: InputScaling::AsIs,
            memory: None,
        };
        let mut small = Ppo::new(config, mlp, 7);
        let obs = vec![0.1f32; (n + 1) * 4];
        let actions = vec![1u32; n];
        let r = Rollout {
            first_step: 0,
            obs: &obs,
            actions: &actions,
            rewards: &rewards,
            dones: &vec![0; n],
        };
        assert!(!small.diagnoses() && small.learn(&r).plasticity.is_none());
    }

    #[test]
    fn a_reparametrised_first_layer_learns_as_the_divided_inputs_do() {
        use crate::nets::{Body, Head, InputScaling};
        // PPO on inputs divided by 255 against PPO on the raw inputs with the first layer
        // reparametrised (W' = W / 255, lr / 255, eps * 255, its gradient / 255 in the clip):
        // the same function and, to float precision, the same updates.
        let net = |input_scaling| NetSpec {
            body: Body::Cnn { side: 11 },
            head: Head::ActorCritic,
            n_actions: 3,
            input_scaling,
            memory: None,
        };
        let config = PpoConfig {
            n_steps: 128,
            n_epochs: 2,
            ..PpoConfig::default()
        };
        let mut scaled = Ppo::new(config.clone(), net(InputScaling::DividedBy(255)), 5);
        let reparam_config = PpoConfig {
            first_layer_divisor: 255,
            ..config.clone()
        };
        let mut reparam = Ppo::new(reparam_config, net(InputScaling::AsIs), 5);
        let mut plain = Ppo::new(config, net(InputScaling::AsIs), 5);
        let n = 128;
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(2);
        let obs: Vec<f32> = (0..(n + 1) * 363)
            .map(|_| (rng.below(8) == 0) as u8 as f32)
            .collect();
        let actions: Vec<u32> = (0..n).map(|_| rng.below(3) as u32).collect();
        let rewards: Vec<f32> = (0..n)
            .map(|i| ((i % 5 == 0) as i8 - (i % 7 == 0) as i8) as f32)
            .collect();
        let dones = vec![0u8; n];
        let r = Rollout {
            first_step: 0,
            obs: &obs,
            actions: &actions,
            rewards: &rewards,
            dones: &dones,
        };
        let close = |a: &[f32], b: &[f32], tol: f64| {
            let (num, den) = a.iter().zip(b).fold((0.0f64, 0.0f64), |(n, d), (x, y)| {
                (n + ((x - y) as f64).powi(2), d + (*y as f64).powi(2))
            });
            (num / den.max(1e-30)).sqrt() < tol
        };
        let first = scaled.params.layout[0].len();
        let as_scaled = |p: &Params| -> Vec<f32> {
            let mut v = p.values.clone();
            v[..first].iter_mut().for_each(|w| *w *= 255.0);
            v
        };
        assert!(close(
            &as_scaled(&reparam.params),
            &scaled.params.values,
            1e-6
        ));
        for _ in 0..3 {
            let a = scaled.learn(&r);
            let b = reparam.learn(&r);
            assert!((a.policy_loss - b.policy_loss).abs() < 1e-4, "{a:?} {b:?}");
            assert!((a.value_loss - b.value_loss).abs() < 1e-4 * a.value_loss.abs().max(1.0));
            plain.learn(&r);
        }
        // After 3 updates (60 gradient steps) the two agree to float precision, and the
        // unscaled PPO, from the same draws, is far from both.
        assert!(close(
            &as_scaled(&reparam.params),
            &scaled.params.values,
            1e-3
        ));
        let (v1, l1) = scaled.evaluate(&r);
        let (v2, l2) = reparam.evaluate(&r);
        assert!(close(&v2, &v1, 1e-3) && close(&l2, &l1, 1e-3));
        let (v3, _) = plain.evaluate(&r);
        assert!(
            !close(&v3, &v1, 1e-2),
            "the scaling must change learning for this test to mean anything"
        );
    }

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
