//! Reactive Exploration over rollouts: score each rollout with the models as they are (the
//! intrinsic rewards and the prediction errors the changepoint detectors watch), then train the
//! models on it.
//!
//! The order is the paper's: the rewards of rollout k come from models trained through rollout
//! k - 1, and training on rollout k happens while the policy learns from it. Training follows
//! PPO's schedule (the reference adds the curiosity losses to each PPO minibatch): `epochs`
//! passes of shuffled minibatches of `batch_size` true consecutive pairs `(s_t, a_t, s_t+1)`.
//! With `minibatches: consecutive` each minibatch is instead a run of consecutive transitions,
//! whose `b + 1` observations the encoder sees once each (a shuffled minibatch has `2b`).
//!
//! State rewards per method (docs/paper_setup.md sections 4.3 and 4.6), each times `scale_s / 2`:
//! - ICM: `||phi_hat(s, a) - e(s')||^2`, the forward model's error;
//! - RND: `||f(s') - f_target(s')||^2`;
//! - RIDE: `||e(s') - e(s)||^2 / sqrt(count(s))` with the ICM's encoder (trained as ICM);
//! - NovelD: `max(N(s') - N(s) / 2, 0) * [count(s) == 1]`, `N` the RND error.
//!
//! Counts are per rollout, keyed by the exact observation, counting visits so far (the
//! reference's reading of the originals' per-episode counts, docs/paper_setup.md section 4.6).
//! Reward rewards: `scale_r / 2 * (g(s, a) - r_e)^2`, when the reward model is on (`beta > 0`).

use crate::models::{Icm, Input, RewardModel, Rnd, squared_distances};
use burn::tensor::{Device, Tensor, TensorData};
use lifelong_config::algorithm::Minibatches;
use lifelong_config::algorithm::{CuriosityConfig, CuriosityMethod};
use lifelong_nn::math::shuffle;
use lifelong_nn::params::to_vec;
use lifelong_numerics::rng::Xoshiro256PlusPlus;
use std::borrow::Cow;
use std::collections::HashMap;

/// Adam's step size for the curiosity models (the paper's one Adam, lr 3e-4).
pub const LEARNING_RATE: f64 = 3e-4;
/// Adam's epsilon (SB3's PPO optimiser, which the models share in the reference).
pub const ADAM_EPS: f64 = 1e-5;

/// A rollout as the models see it.
#[derive(Debug, Clone, Copy)]
pub struct Transitions<'a> {
    /// `n + 1` observations.
    pub obs: &'a [f32],
    /// `n` actions.
    pub actions: &'a [u32],
    /// `n` extrinsic rewards.
    pub rewards: &'a [f32],
}

impl Transitions<'_> {
    /// Transitions.
    pub fn len(&self) -> usize {
        self.actions.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.actions.is_empty()
    }
}

/// What scoring one rollout gives.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Scores {
    /// `r_s` per transition.
    pub state: Vec<f32>,
    /// `r_r` per transition; empty without a reward model.
    pub reward: Vec<f32>,
    /// The reward model's prediction `g(s, a)` per transition; empty without a reward model.
    pub predicted: Vec<f32>,
    /// Mean prediction errors per model (the changepoint signals), named as the components of
    /// `changepoints.csv`: `icm/forward_error`, `icm/inverse_error`, `rnd/error`,
    /// `reward_model/error`.
    pub errors: Vec<(String, f64)>,
}

/// Mean training losses over one rollout's minibatches.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Losses {
    /// ICM forward loss.
    pub forward: f64,
    /// ICM inverse loss.
    pub inverse: f64,
    /// RND predictor loss.
    pub rnd: f64,
    /// Reward model loss.
    pub reward: f64,
    /// Minibatches.
    pub steps: u64,
}

/// The curiosity models of one run.
#[derive(Debug, Clone)]
pub struct Reactive {
    /// Settings.
    pub config: CuriosityConfig,
    /// Passes over each rollout.
    pub epochs: u64,
    /// Transitions per minibatch.
    pub batch_size: usize,
    /// ICM (for icm and ride).
    pub icm: Option<Icm>,
    /// RND (for rnd and noveld).
    pub rnd: Option<Rnd>,
    /// The reward model (when `beta > 0`).
    pub reward_model: Option<RewardModel>,
    rng: Xoshiro256PlusPlus,
    input: Input,
    train: Device,
    infer: Device,
}

impl Reactive {
    /// The curiosity models of a run with Reactive Exploration, fresh, drawn from the run's seed;
    /// `None` for a run without curiosity.
    pub fn for_run(config: &lifelong_config::ExperimentConfig, seed: u64) -> Option<Self> {
        let (c, p) = config.curiosity()?;
        Some(Reactive::new(
            c.clone(),
            Input::for_world(&config.world),
            config.world.n_actions(),
            c.epochs.unwrap_or(p.n_epochs),
            p.batch_size as usize,
            lifelong_numerics::rng::mix64(seed ^ 0xC021_0517),
        ))
    }

    /// Fresh models for `input` and `n_actions`, trained `epochs` times per rollout in
    /// minibatches of `batch_size`, drawn from `seed`.
    pub fn new(
        config: CuriosityConfig,
        input: Input,
        n_actions: usize,
        epochs: u64,
        batch_size: usize,
        seed: u64,
    ) -> Self {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let (lr, eps) = (LEARNING_RATE, ADAM_EPS);
        let icm = matches!(config.method, CuriosityMethod::Icm | CuriosityMethod::Ride)
            .then(|| Icm::new(input, n_actions, &mut rng, lr, eps));
        let rnd = matches!(
            config.method,
            CuriosityMethod::Rnd | CuriosityMethod::Noveld
        )
        .then(|| Rnd::new(input, &mut rng, lr, eps));
        let reward_model =
            (config.beta > 0.0).then(|| RewardModel::new(input, n_actions, &mut rng, lr, eps));
        let infer = Device::flex();
        Reactive {
            config,
            epochs,
            batch_size: batch_size.max(1),
            icm,
            rnd,
            reward_model,
            rng,
            input,
            train: infer.clone().autodiff(),
            infer,
        }
    }

    /// The names of the error signals [`Reactive::score`] reports, in order.
    pub fn components(&self) -> Vec<String> {
        let mut c = Vec::new();
        if self.icm.is_some() {
            c.push("icm/forward_error".to_string());
            c.push("icm/inverse_error".to_string());
        }
        if self.rnd.is_some() {
            c.push("rnd/error".to_string());
        }
        if self.reward_model.is_some() {
            c.push("reward_model/error".to_string());
        }
        c
    }

    /// Intrinsic rewards and mean errors of a rollout under the current models (no gradient).
    pub fn score(&self, t: &Transitions<'_>) -> Scores {
        let n = t.len();
        let obs_len = self.input.obs_len();
        assert_eq!(t.obs.len(), (n + 1) * obs_len, "rollout observations");
        let mut s = Scores::default();
        if n == 0 {
            return s;
        }
        let d = &self.infer;
        let half_s = (self.config.scale_s / 2.0) as f32;
        let mean = |v: &[f32]| v.iter().map(|&x| x as f64).sum::<f64>() / v.len() as f64;
        if let Some(icm) = &self.icm {
            let p = icm.net.params.to_tensors(d, false);
            let out = icm.forward_consecutive(&p, t.obs, t.actions, d);
            let forward = squared_distances(out.phi_hat.clone(), out.phi_next.clone());
            let logits = to_vec(out.logits);
            let a = icm.n_actions;
            let inverse: Vec<f32> = (0..n)
                .map(|i| {
                    let l = &logits[i * a..(i + 1) * a];
                    -lifelong_nn::math::log_softmax_at(l, t.actions[i] as usize)
                })
                .collect();
            s.errors.push(("icm/forward_error".into(), mean(&forward)));
            s.errors.push(("icm/inverse_error".into(), mean(&inverse)));
            s.state = match self.config.method {
                CuriosityMethod::Ride => {
                    let impact = squared_distances(out.phi_next, out.phi);
                    let counts = running_counts(t.obs, obs_len, n);
                    impact
                        .iter()
                        .zip(&counts)
                        .map(|(&x, &c)| half_s * x / (c as f32).sqrt())
                        .collect()
                }
                _ => forward.iter().map(|&x| half_s * x).collect(),
            };
        }
        if let Some(rnd) = &self.rnd {
            let target = rnd.target.to_tensors(d, false);
            let predictor = rnd.predictor.params.to_tensors(d, false);
            // Novelty of every observation s_0..s_n.
            let novelty = squared_distances(
                rnd.embed(&predictor, t.obs, d),
                rnd.embed(&target, t.obs, d),
            );
            s.errors.push(("rnd/error".into(), mean(&novelty[1..])));
            s.state = match self.config.method {
                CuriosityMethod::Noveld => {
                    let counts = running_counts(t.obs, obs_len, n);
                    (0..n)
                        .map(|i| {
                            let first = (counts[i] == 1) as u8 as f32;
                            half_s * (novelty[i + 1] - 0.5 * novelty[i]).max(0.0) * first
                        })
                        .collect()
                }
                _ => novelty[1..].iter().map(|&x| half_s * x).collect(),
            };
        }
        if let Some(rm) = &self.reward_model {
            let p = rm.net.params.to_tensors(d, false);
            let g = to_vec(rm.forward(&p, &t.obs[..n * obs_len], t.actions, d));
            let err: Vec<f32> = g
                .iter()
                .zip(t.rewards)
                .map(|(g, r)| (g - r).powi(2))
                .collect();
            s.errors.push(("reward_model/error".into(), mean(&err)));
            let half_r = (self.config.scale_r / 2.0) as f32;
            s.reward = err.iter().map(|&e| half_r * e).collect();
            s.predicted = g;
        }
        s
    }

    /// Predicted rewards `g(s, a)` for the rollout's transitions (empty without a reward model).
    pub fn predicted_rewards(&self, t: &Transitions<'_>) -> Vec<f32> {
        let Some(rm) = &self.reward_model else {
            return Vec::new();
        };
        let n = t.len();
        let p = rm.net.params.to_tensors(&self.infer, false);
        to_vec(rm.forward(
            &p,
            &t.obs[..n * self.input.obs_len()],
            t.actions,
            &self.infer,
        ))
    }

    /// Trains every model on the rollout.
    pub fn train(&mut self, t: &Transitions<'_>) -> Losses {
        let n = t.len();
        let obs_len = self.input.obs_len();
        assert_eq!(t.obs.len(), (n + 1) * obs_len, "rollout observations");
        let mut losses = Losses::default();
        if n == 0 {
            return losses;
        }
        let d = self.train.clone();
        let w = self.config.forward_loss_weight;
        let gather = |idx: &[usize]| -> Vec<f32> {
            let mut v = Vec::with_capacity(idx.len() * obs_len);
            for &i in idx {
                v.extend_from_slice(&t.obs[i * obs_len..(i + 1) * obs_len]);
            }
            v
        };
        // Each pass shuffles the previous pass's order.
        let mut order: Vec<usize> = (0..n).collect();
        for _ in 0..self.epochs {
            let mode = self.config.minibatches;
            for batch in minibatches(mode, &mut order, self.batch_size, &mut self.rng) {
                // A run of consecutive transitions reads its b + 1 observations in place;
                // pairs of indices are gathered. `chunk` holds the transitions whose action
                // (and reward) each pair carries.
                type Images<'a> = Cow<'a, [f32]>;
                let (run, chunk, s, next): (Option<&[f32]>, Vec<usize>, Images, Images) =
                    match batch {
                        Minibatch::Run(r) => {
                            let run = &t.obs[r.start * obs_len..(r.end + 1) * obs_len];
                            let b = r.len();
                            (
                                Some(run),
                                r.collect(),
                                Cow::Borrowed(&run[..b * obs_len]),
                                Cow::Borrowed(&run[obs_len..]),
                            )
                        }
                        Minibatch::Pairs { from, to } => {
                            let (s, next) = (gather(&from), gather(&to));
                            (None, from, Cow::Owned(s), Cow::Owned(next))
                        }
                    };
                let b = chunk.len();
                let actions: Vec<u32> = chunk.iter().map(|&i| t.actions[i]).collect();
                let mut total: Option<Tensor<1>> = None;
                let mut add = |l: Tensor<1>| {
                    total = Some(match total.take() {
                        None => l,
                        Some(t) => t + l,
                    });
                };
                let icm_p = self.icm.as_ref().map(|icm| {
                    let p = icm.net.params.to_tensors(&d, true);
                    let out = match run {
                        Some(run) => icm.forward_consecutive(&p, run, &actions, &d),
                        None => icm.forward(&p, &[&s[..], &next[..]].concat(), &actions, &d),
                    };
                    let (l, fwd, inv) = icm.loss(&out, &actions, w, &d);
                    losses.forward += scalar(fwd);
                    losses.inverse += scalar(inv);
                    add(l);
                    p
                });
                let rnd_p = self.rnd.as_ref().map(|rnd| {
                    let target = rnd.target.to_tensors(&d, false);
                    let p = rnd.predictor.params.to_tensors(&d, true);
                    let goal = rnd.embed(&target, &next, &d).detach();
                    let l = (rnd.embed(&p, &next, &d) - goal)
                        .powi_scalar(2)
                        .sum_dim(1)
                        .mean()
                        * 0.5;
                    losses.rnd += scalar(l.clone());
                    add(l);
                    p
                });
                let rm_p = self.reward_model.as_ref().map(|rm| {
                    let p = rm.net.params.to_tensors(&d, true);
                    let r: Vec<f32> = chunk.iter().map(|&i| t.rewards[i]).collect();
                    let r = Tensor::<1>::from_data(TensorData::new(r, [b]), &d);
                    let l = (rm.forward(&p, &s, &actions, &d) - r).powi_scalar(2).mean();
                    losses.reward += scalar(l.clone());
                    add(l);
                    p
                });
                // One backward pass for all models; their parameters are disjoint.
                let grads = total.expect("at least one model").backward();
                if let (Some(icm), Some(p)) = (self.icm.as_mut(), icm_p) {
                    icm.net.step(&p, &grads);
                }
                if let (Some(rnd), Some(p)) = (self.rnd.as_mut(), rnd_p) {
                    rnd.predictor.step(&p, &grads);
                }
                if let (Some(rm), Some(p)) = (self.reward_model.as_mut(), rm_p) {
                    rm.net.step(&p, &grads);
                }
                losses.steps += 1;
            }
        }
        let k = losses.steps.max(1) as f64;
        losses.forward /= k;
        losses.inverse /= k;
        losses.rnd /= k;
        losses.reward /= k;
        losses
    }
}

fn scalar(t: Tensor<1>) -> f64 {
    to_vec(t.detach())[0] as f64
}

/// For each of the first `n` observations, how often it has been seen in the rollout so far
/// (itself included), keyed by its exact bits.
pub fn running_counts(obs: &[f32], obs_len: usize, n: usize) -> Vec<u32> {
    let mut seen: HashMap<u64, u32> = HashMap::with_capacity(n);
    obs.chunks_exact(obs_len)
        .take(n)
        .map(|o| {
            let c = seen.entry(fnv1a(o)).or_insert(0);
            *c += 1;
            *c
        })
        .collect()
}

/// FNV-1a over the bits of the floats: the observation's identity.
fn fnv1a(values: &[f32]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for v in values {
        for b in v.to_bits().to_le_bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

/// One minibatch of transitions for the curiosity models.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Minibatch {
    /// Transitions `range`, read as the `len + 1` observations from `range.start` on.
    Run(std::ops::Range<usize>),
    /// Pairs `(s_from[k], a_from[k], s_to[k])`.
    Pairs {
        /// The transitions whose observation, action and reward each pair takes.
        from: Vec<usize>,
        /// The observation each pair takes as its next one.
        to: Vec<usize>,
    },
}

/// One pass's minibatches over the rollout's transitions `order` (a permutation of `0..n`,
/// shuffled in place for the shuffled modes), at most `b` pairs each.
///
/// - `Shuffled`: the transitions shuffled and cut into minibatches, each pair `(s_i, a_i,
///   s_i+1)`, a true transition.
/// - `Consecutive`: runs of consecutive transitions ([`consecutive_runs`]).
/// - `ReferencePairs`: the reference's pairing, kept to test what it does: the shuffled order cut
///   into chunks of `b + 1` (its curiosity PPO asks the rollout buffer for `batch_size + 1`,
///   `src/curiosity_ppo.py:131`), and within each chunk `i_1..i_b+1` the `b` pairs
///   `(s_i_k, a_i_k, s_i_k+1)` of neighbours in the shuffled order (its `observations[:-1]`
///   against `observations[1:]`, `:190-192`), so a pair's "next" observation is almost never
///   its successor (docs/paper_setup.md section 4.1 calls it a bug). For 2048 transitions and
///   b = 64: 31 chunks of 64 pairs and a last one of 32, 2016 pairs a pass.
pub fn minibatches(
    mode: Minibatches,
    order: &mut [usize],
    b: usize,
    rng: &mut Xoshiro256PlusPlus,
) -> Vec<Minibatch> {
    let b = b.max(1);
    match mode {
        Minibatches::Consecutive => consecutive_runs(order.len(), b, rng)
            .into_iter()
            .map(Minibatch::Run)
            .collect(),
        Minibatches::Shuffled => {
            shuffle(order, rng);
            order
                .chunks(b)
                .map(|c| Minibatch::Pairs {
                    from: c.to_vec(),
                    to: c.iter().map(|&i| i + 1).collect(),
                })
                .collect()
        }
        Minibatches::ReferencePairs => {
            shuffle(order, rng);
            order
                .chunks(b + 1)
                .filter(|c| c.len() >= 2)
                .map(|c| Minibatch::Pairs {
                    from: c[..c.len() - 1].to_vec(),
                    to: c[1..].to_vec(),
                })
                .collect()
        }
    }
}

/// The runs of consecutive transitions that cover `0..n` in minibatches of at most `b`: the
/// first full one starts at a random offset in `0..b` (the part before it is a run of its own),
/// so the runs differ from pass to pass, and their order is shuffled. A rollout of at most `b`
/// transitions is one run.
pub fn consecutive_runs(
    n: usize,
    b: usize,
    rng: &mut Xoshiro256PlusPlus,
) -> Vec<std::ops::Range<usize>> {
    let b = b.max(1);
    let offset = if n > b {
        rng.below(b as u64) as usize
    } else {
        0
    };
    let mut runs = Vec::with_capacity(n / b + 2);
    if offset > 0 {
        runs.push(0..offset);
    }
    let mut start = offset;
    while start < n {
        runs.push(start..(start + b).min(n));
        start += b;
    }
    let mut order: Vec<usize> = (0..runs.len()).collect();
    shuffle(&mut order, rng);
    order.into_iter().map(|i| runs[i].clone()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeSet;

    #[test]
    fn consecutive_runs_cover_the_rollout_once_and_change_from_pass_to_pass() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
        let (mut heads, mut firsts) = (BTreeSet::new(), BTreeSet::new());
        for _ in 0..20 {
            let runs = consecutive_runs(2048, 64, &mut rng);
            assert!(runs.iter().all(|r| !r.is_empty() && r.len() <= 64));
            let mut covered: Vec<usize> = runs.iter().flat_map(|r| r.clone()).collect();
            covered.sort_unstable();
            assert_eq!(covered, (0..2048).collect::<Vec<_>>());
            // The run from 0 is the offset long (64 when the offset is 0): 32 or 33 runs.
            let head = runs.iter().find(|r| r.start == 0).unwrap().len();
            assert_eq!(runs.len(), if head == 64 { 32 } else { 33 });
            heads.insert(head);
            firsts.insert(runs[0].start);
        }
        // Where the runs start and the order they come in both vary from pass to pass.
        assert!(heads.len() > 5 && firsts.len() > 5, "{heads:?} {firsts:?}");
        // A rollout shorter than a minibatch is one run.
        assert_eq!(consecutive_runs(5, 64, &mut rng), vec![0..5]);
    }

    #[test]
    fn reference_pairs_pair_neighbours_in_the_shuffled_order() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(11);
        let mut order: Vec<usize> = (0..2048).collect();
        let batches = minibatches(Minibatches::ReferencePairs, &mut order, 64, &mut rng);
        assert_eq!(batches.len(), 32);
        let (mut pairs, mut successors) = (0, 0);
        for (batch, chunk) in batches.iter().zip(order.chunks(65)) {
            let Minibatch::Pairs { from, to } = batch else {
                panic!("pairs expected, got {batch:?}");
            };
            // The reference's chunks of 65, observations[:-1] against observations[1:].
            assert_eq!(from[..], chunk[..chunk.len() - 1]);
            assert_eq!(to[..], chunk[1..]);
            pairs += from.len();
            successors += from.iter().zip(to).filter(|(f, t)| **t == **f + 1).count();
        }
        // 2048 = 31 * 65 + 33: 31 chunks of 64 pairs and one of 32, as the reference trains.
        assert_eq!(pairs, 31 * 64 + 32);
        // A pair is a true transition with chance about 1/2048: a handful at most.
        assert!(successors < 10, "{successors} true transitions of {pairs}");
        // Shuffled minibatches pair every transition with its successor.
        let batches = minibatches(Minibatches::Shuffled, &mut order, 64, &mut rng);
        let mut seen = Vec::new();
        for batch in &batches {
            let Minibatch::Pairs { from, to } = batch else {
                panic!("pairs expected, got {batch:?}");
            };
            assert!(from.iter().zip(to).all(|(f, t)| *t == f + 1));
            seen.extend_from_slice(from);
        }
        seen.sort_unstable();
        assert_eq!(seen, (0..2048).collect::<Vec<_>>());
    }

    #[test]
    fn the_forward_model_cannot_learn_the_motion_from_reference_pairs() {
        // On the 1-d walk, true pairs teach the forward model s' = s +- 0.05; the reference's
        // pairs ask it for a random other state of the rollout, so its error on the true
        // transitions (what the bonus is) stays far above the true pairs' error.
        let (obs, actions, rewards) = toy(512);
        let t = Transitions {
            obs: &obs,
            actions: &actions,
            rewards: &rewards,
        };
        let error_after = |minibatches| {
            let config = CuriosityConfig {
                minibatches,
                ..CuriosityConfig::default()
            };
            let mut r = Reactive::new(config, Input::Vector { len: 1 }, 2, 4, 64, 5);
            for _ in 0..15 {
                r.train(&t);
            }
            r.score(&t).errors[0].1
        };
        let true_pairs = error_after(Minibatches::Shuffled);
        let reference = error_after(Minibatches::ReferencePairs);
        assert!(
            reference > 5.0 * true_pairs,
            "forward error after training: true pairs {true_pairs}, reference pairs {reference}"
        );
    }

    #[test]
    fn counts_key_on_the_exact_observation() {
        // Observations a, b, a, a(-0.0 differs in bits), b.
        let obs = [1.0, 2.0, 1.0, 1.0, 2.0, 9.0];
        assert_eq!(running_counts(&obs, 1, 5), vec![1, 1, 2, 3, 2]);
        let signed = [0.0f32, -0.0];
        assert_eq!(running_counts(&signed, 1, 2), vec![1, 1]);
    }

    fn toy(n: usize) -> (Vec<f32>, Vec<u32>, Vec<f32>) {
        // A 1-d walk: s' = s + (a - 0.5) / 10, reward = a.
        let mut obs = vec![0.0f32];
        let mut actions = Vec::new();
        let mut rewards = Vec::new();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        for i in 0..n {
            let a = rng.below(2) as u32;
            actions.push(a);
            rewards.push(a as f32);
            obs.push(obs[i] + (a as f32 - 0.5) / 10.0);
        }
        (obs, actions, rewards)
    }

    #[test]
    fn every_method_scores_each_transition_and_reports_its_errors() {
        let (obs, actions, rewards) = toy(64);
        let t = Transitions {
            obs: &obs,
            actions: &actions,
            rewards: &rewards,
        };
        for method in [
            CuriosityMethod::Icm,
            CuriosityMethod::Rnd,
            CuriosityMethod::Ride,
            CuriosityMethod::Noveld,
        ] {
            let config = CuriosityConfig {
                method,
                beta: 0.1,
                ..CuriosityConfig::default()
            };
            let r = Reactive::new(config, Input::Vector { len: 1 }, 2, 1, 16, 7);
            let s = r.score(&t);
            assert_eq!(s.state.len(), 64, "{method:?}");
            assert_eq!(s.reward.len(), 64);
            assert!(s.state.iter().all(|x| x.is_finite() && *x >= 0.0));
            let names: Vec<&str> = s.errors.iter().map(|(n, _)| n.as_str()).collect();
            assert_eq!(names, r.components(), "{method:?}");
        }
    }

    #[test]
    fn training_lowers_every_loss_on_a_fixed_stream() {
        let (obs, actions, rewards) = toy(256);
        let t = Transitions {
            obs: &obs,
            actions: &actions,
            rewards: &rewards,
        };
        for method in [CuriosityMethod::Icm, CuriosityMethod::Rnd] {
            let config = CuriosityConfig {
                method,
                beta: 0.1,
                ..CuriosityConfig::default()
            };
            let mut r = Reactive::new(config, Input::Vector { len: 1 }, 2, 2, 32, 7);
            let before = r.score(&t);
            for _ in 0..10 {
                r.train(&t);
            }
            let after = r.score(&t);
            for ((name, b), (_, a)) in before.errors.iter().zip(&after.errors) {
                assert!(a < b, "{method:?} {name}: {b} -> {a}");
            }
        }
    }
}
