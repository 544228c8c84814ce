//! DQN as Stable-Baselines3 0.10 runs it (docs/paper_setup.md section 3.2), with the paper's
//! ablations that change the learner: soft Q-learning targets. (Action selection lives in
//! `policy`.)

use crate::nets::NetSpec;
use crate::replay::{ObsStorage, Prioritized, Replay};
use burn::tensor::{Device, Int, Tensor, TensorData};
use lifelong_config::algorithm::DqnConfig;
use lifelong_nn::adam::{Adam, clip_global_norm};
use lifelong_nn::params::{Params, flat_grads, to_vec};
use lifelong_numerics::rng::Xoshiro256PlusPlus;

/// How epsilon evolves with the environment step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Epsilon {
    /// SB3's `get_linear_fn`: from `initial` to `last` over the first `fraction` of
    /// `total_steps`, then `last`.
    Linear {
        /// Start value.
        initial: f64,
        /// End value.
        last: f64,
        /// Fraction of the run over which it falls.
        fraction: f64,
        /// The run's length.
        total_steps: u64,
    },
    /// The paper's informed schedule: `max(1 - (t mod n) / (0.1 n), last)`, restarting at each
    /// shift of a schedule of period `n`.
    Informed {
        /// The shift period.
        period: u64,
        /// Floor.
        last: f64,
    },
}

impl Epsilon {
    /// Epsilon for step `t`.
    pub fn at(&self, t: u64) -> f64 {
        match *self {
            Epsilon::Linear {
                initial,
                last,
                fraction,
                total_steps,
            } => {
                let progress = t as f64 / total_steps.max(1) as f64;
                if progress > fraction || fraction == 0.0 {
                    last
                } else {
                    initial + progress * (last - initial) / fraction
                }
            }
            Epsilon::Informed { period, last } => {
                let n = period.max(1) as f64;
                (1.0 - (t % period.max(1)) as f64 / (0.1 * n)).max(last)
            }
        }
    }
}

/// Huber loss with threshold 1, averaged (`F.smooth_l1_loss`): written as
/// `0.5 q^2 + (|d| - q)` with `q = min(|d|, 1)`, which is differentiable everywhere burn needs.
pub fn huber(prediction: Tensor<1>, target: Tensor<1>) -> Tensor<1> {
    huber_terms(prediction, target).mean()
}

/// The per-sample Huber terms.
pub fn huber_terms(prediction: Tensor<1>, target: Tensor<1>) -> Tensor<1> {
    let abs = (prediction - target).abs();
    let q = abs.clone().clamp(0.0, 1.0);
    q.clone().square().mul_scalar(0.5) + abs - q
}

/// What one gradient step did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DqnStats {
    /// Huber loss.
    pub loss: f64,
    /// Mean Q of the taken actions.
    pub q_mean: f64,
    /// Gradient norm before clipping.
    pub grad_norm: f64,
}

/// The DQN learner.
#[derive(Debug, Clone)]
pub struct Dqn {
    /// Hyperparameters.
    pub config: DqnConfig,
    /// The Q-network.
    pub net: NetSpec,
    /// Online parameters (the policy).
    pub params: Params,
    /// Target network parameters.
    pub target: Params,
    /// Optimiser state.
    pub adam: Adam,
    /// Minibatch sampling.
    pub rng: Xoshiro256PlusPlus,
    /// The replay buffer.
    pub replay: Replay,
    /// Priorities, with prioritised replay.
    pub prioritized: Option<Prioritized>,
    /// Environment steps seen (SB3's `num_timesteps`).
    pub steps: u64,
    /// Gradient steps taken.
    pub updates: u64,
    train: Device,
    infer: Device,
}

impl Dqn {
    /// A fresh learner.
    pub fn new(config: DqnConfig, net: NetSpec, storage: ObsStorage, seed: u64) -> Self {
        let mut init_rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let params = net.init(&mut init_rng);
        let infer = Device::flex();
        let train = infer.clone().autodiff();
        Dqn {
            adam: Adam::new(params.len(), config.learning_rate, config.adam_eps),
            target: params.clone(),
            replay: Replay::new(config.buffer_size as usize, net.obs_len(), storage),
            prioritized: config
                .prioritized_replay
                .as_ref()
                .map(|p| Prioritized::new(config.buffer_size as usize, p.alpha, p.beta)),
            rng: Xoshiro256PlusPlus::seed_from_u64(lifelong_numerics::rng::mix64(seed ^ 0xD0)),
            params,
            config,
            net,
            steps: 0,
            updates: 0,
            train,
            infer,
        }
    }

    /// The first observation of the stream.
    pub fn start(&mut self, obs: &[f32]) {
        self.replay.start(obs);
    }

    /// One environment step: stores the transition, copies the target network every
    /// `target_update_interval` steps, and trains every `train_freq` steps once past
    /// `learning_starts` (SB3's `_on_step` and `learn` loop). Returns the last gradient step's
    /// statistics when it trained.
    pub fn observe(
        &mut self,
        action: u32,
        reward: f32,
        done: bool,
        next_obs: &[f32],
    ) -> Option<DqnStats> {
        self.push(action, reward, done, next_obs);
        self.steps += 1;
        if self
            .steps
            .is_multiple_of(self.config.target_update_interval.max(1))
        {
            self.update_target();
        }
        if self.steps.is_multiple_of(self.config.train_freq.max(1))
            && self.steps > self.config.learning_starts
        {
            let mut last = None;
            for _ in 0..self.config.gradient_steps {
                last = Some(self.train_step());
            }
            return last;
        }
        None
    }

    /// Stores a transition (with the largest priority so far, under prioritised replay) without
    /// counting a step or training: what `observe` does first, and what a resumed run's replay
    /// does alone.
    pub fn push(&mut self, action: u32, reward: f32, done: bool, next_obs: &[f32]) {
        self.replay.push(action, reward, done, next_obs);
        if let Some(p) = &mut self.prioritized {
            let slot = (self.replay.transitions_seen() - 1) % self.replay.capacity() as u64;
            p.added(slot as usize);
        }
    }

    /// Polyak update with `tau` (1 = copy, SB3's default).
    pub fn update_target(&mut self) {
        let tau = self.config.tau as f32;
        for (t, &p) in self.target.values.iter_mut().zip(&self.params.values) {
            *t = if tau >= 1.0 {
                p
            } else {
                (1.0 - tau) * *t + tau * p
            };
        }
    }

    /// One gradient step on a sampled minibatch.
    pub fn train_step(&mut self) -> DqnStats {
        let b = self.config.batch_size as usize;
        let (s, weights) = match &self.prioritized {
            None => (self.replay.sample(b, &mut self.rng), None),
            Some(p) => {
                let (idx, w) = p.sample(&self.replay, b, &mut self.rng);
                (self.replay.gather(&idx), Some(w))
            }
        };
        let gamma = self.config.gamma as f32;
        // Targets without gradient, from the target network.
        let target_params = self.target.to_tensors(&self.infer, false);
        let next_q = to_vec(
            self.net
                .forward(&target_params, &s.next_obs, &self.infer)
                .actions,
        );
        let a = self.net.n_actions;
        let next_v: Vec<f32> = next_q
            .chunks_exact(a)
            .map(|q| match &self.config.soft_q {
                None => q.iter().cloned().fold(f32::NEG_INFINITY, f32::max),
                Some(soft) => soft_value(q, soft.temperature as f32),
            })
            .collect();
        let targets: Vec<f32> = (0..b)
            .map(|i| s.rewards[i] + (1.0 - s.dones[i]) * gamma * next_v[i])
            .collect();
        let d = &self.train;
        let p = self.params.to_tensors(d, true);
        let q = self.net.forward(&p, &s.obs, d).actions;
        let acts: Vec<i64> = s.actions.iter().map(|&x| x as i64).collect();
        let taken = q
            .gather(
                1,
                Tensor::<1, Int>::from_data(TensorData::new(acts, [b]), d).reshape([b, 1]),
            )
            .reshape([b]);
        let target_t = Tensor::from_data(TensorData::new(targets.clone(), [b]), d);
        let l = match &weights {
            None => huber(taken.clone(), target_t),
            Some(w) => (huber_terms(taken.clone(), target_t)
                * Tensor::from_data(TensorData::new(w.clone(), [b]), d))
            .mean(),
        };
        let grads = l.backward();
        let mut g = flat_grads(&p, &self.params.layout, &grads);
        let grad_norm = clip_global_norm(&mut g, self.config.max_grad_norm);
        self.adam.step(&mut self.params.values, &g);
        self.updates += 1;
        let taken = to_vec(taken.detach());
        if let Some(p) = &mut self.prioritized {
            let td: Vec<f32> = targets.iter().zip(&taken).map(|(t, q)| t - q).collect();
            p.update(&self.replay, &s.indices, &td);
        }
        DqnStats {
            loss: to_vec(l.detach())[0] as f64,
            q_mean: taken.iter().map(|&x| x as f64).sum::<f64>() / b as f64,
            grad_norm,
        }
    }
}

/// Soft Q-learning's state value `T log sum exp(Q / T)`, computed stably.
pub fn soft_value(q: &[f32], temperature: f32) -> f32 {
    let m = q.iter().cloned().fold(f32::NEG_INFINITY, f32::max);
    m + temperature
        * q.iter()
            .map(|&x| ((x - m) / temperature).exp())
            .sum::<f32>()
            .ln()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn linear_epsilon_as_sb3() {
        let e = Epsilon::Linear {
            initial: 1.0,
            last: 0.05,
            fraction: 0.1,
            total_steps: 1000,
        };
        assert_eq!(e.at(0), 1.0);
        assert!((e.at(50) - 0.525).abs() < 1e-12);
        assert!((e.at(100) - 0.05).abs() < 1e-12);
        assert_eq!(e.at(500), 0.05);
    }

    #[test]
    fn informed_epsilon_restarts_each_period() {
        let e = Epsilon::Informed {
            period: 1000,
            last: 0.05,
        };
        assert_eq!(e.at(0), 1.0);
        assert!((e.at(50) - 0.5).abs() < 1e-12);
        assert_eq!(e.at(200), 0.05);
        assert_eq!(e.at(1000), 1.0);
        assert!((e.at(1025) - 0.75).abs() < 1e-12);
    }

    #[test]
    fn huber_by_hand() {
        let d = Device::flex();
        let t = |v: Vec<f32>| Tensor::<1>::from_data(TensorData::new(v, [3]), &d);
        // Errors 0.5, -2, 3: 0.125, 1.5, 2.5 -> mean 4.125 / 3.
        let l = huber(t(vec![1.5, 0.0, 3.0]), t(vec![1.0, 2.0, 0.0]));
        assert!((to_vec(l)[0] - 4.125 / 3.0).abs() < 1e-6);
    }

    #[test]
    fn soft_value_tends_to_the_max() {
        assert!((soft_value(&[1.0, 2.0], 1.0) - (1f32.exp() + 2f32.exp()).ln()).abs() < 1e-6);
        assert!((soft_value(&[1.0, 2.0], 0.01) - 2.0).abs() < 1e-3);
    }
}
