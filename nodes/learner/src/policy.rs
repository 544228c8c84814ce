//! Acting: the actor's side of a network. The same forward pass as the learner's, on the
//! plain (non-autodiff) device, at batch 1; a recurrent net carries its state from step to
//! step and drops it where [`crate::Memory::resets_at`] says.

use crate::dqn::Epsilon;
use crate::nets::NetSpec;
use crate::recurrent::State;
use burn::tensor::{Device, Tensor};
use lifelong_nn::params::{Params, to_vec};
use lifelong_numerics::rng::Xoshiro256PlusPlus;

/// How an action is chosen from the network's outputs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Selection {
    /// Sampled from `softmax(logits)` (PPO; SB3's Categorical).
    Sample,
    /// Uniform before `learning_starts`, then epsilon-greedy on Q (SB3's DQN).
    EpsilonGreedy {
        /// Epsilon per step.
        epsilon: Epsilon,
        /// Steps of uniformly random actions first.
        learning_starts: u64,
    },
    /// Uniform before `learning_starts`, then sampled from `softmax(Q / temperature)` (the
    /// paper's DQN-stochastic with temperature 1, and Soft Q-learning's policy).
    Softmax {
        /// Temperature.
        temperature: f64,
        /// Steps of uniformly random actions first.
        learning_starts: u64,
    },
}

/// A network ready to act.
#[derive(Debug)]
pub struct Policy {
    net: NetSpec,
    tensors: Vec<Tensor<2>>,
    device: Device,
    selection: Selection,
    logits: Vec<f32>,
    state: Option<State>,
    /// The parameters, for a net computed by hand instead of through burn.
    by_hand: Option<Params>,
}

impl Policy {
    /// A policy from a network and its parameters.
    pub fn new(net: NetSpec, params: &Params, selection: Selection) -> Self {
        let device = Device::flex();
        Policy {
            tensors: params.to_tensors(&device, false),
            net,
            device,
            selection,
            logits: Vec::new(),
            state: None,
            by_hand: None,
        }
    }

    /// A policy of SB3's MLP actor-critic computed by [`crate::mlp_by_hand::forward`] (the
    /// arithmetic of the learner's `gradients: by_hand`); any other net through burn.
    pub fn by_hand(net: NetSpec, params: Params, selection: Selection) -> Self {
        if !crate::mlp_by_hand::applies(&net) {
            return Policy::new(net, &params, selection);
        }
        // burn's tensors are never read: none are made.
        Policy {
            tensors: Vec::new(),
            net,
            device: Device::flex(),
            selection,
            logits: Vec::new(),
            state: None,
            by_hand: Some(params),
        }
    }

    /// The network's outputs (logits or Q-values) for one observation; a recurrent net reads
    /// it after the observations since its last reset and keeps the new state.
    pub fn outputs(&mut self, obs: &[f32]) -> &[f32] {
        if let Some(params) = &self.by_hand {
            self.logits = crate::mlp_by_hand::forward(params, obs, 1).0;
            return &self.logits;
        }
        let out = if self.net.memory.is_some() {
            let (out, state) =
                self.net
                    .forward_step(&self.tensors, obs, self.state.take(), &self.device);
            self.state = Some(state);
            out
        } else {
            self.net.forward(&self.tensors, obs, &self.device)
        };
        self.logits = to_vec(out.actions);
        &self.logits
    }

    /// The action for the observation of environment step `step`, drawing from `rng`.
    /// `after_horizon_end`: the transition into this observation ended a soft horizon (where
    /// a recurrent net's state starts from zero again).
    pub fn act(
        &mut self,
        obs: &[f32],
        step: u64,
        after_horizon_end: bool,
        rng: &mut Xoshiro256PlusPlus,
    ) -> u32 {
        if let Some(m) = self.net.memory
            && m.resets_at(step, after_horizon_end)
        {
            self.state = None;
        }
        let n = self.net.n_actions as u64;
        match self.selection {
            Selection::Sample => sample_softmax(self.outputs(obs), 1.0, rng),
            Selection::EpsilonGreedy {
                epsilon,
                learning_starts,
            } => {
                // SB3 draws the coin before computing Q; so do we, and skip the net when random.
                if step < learning_starts || rng.next_f64() < epsilon.at(step) {
                    rng.below(n) as u32
                } else {
                    argmax(self.outputs(obs))
                }
            }
            Selection::Softmax {
                temperature,
                learning_starts,
            } => {
                if step < learning_starts {
                    rng.below(n) as u32
                } else {
                    sample_softmax(self.outputs(obs), temperature, rng)
                }
            }
        }
    }
}

/// The first index of the largest value (PyTorch's argmax on ties).
pub fn argmax(v: &[f32]) -> u32 {
    let mut best = 0;
    for (i, &x) in v.iter().enumerate() {
        if x > v[best] {
            best = i;
        }
    }
    best as u32
}

/// A draw from `softmax(v / temperature)` by inverse CDF.
pub fn sample_softmax(v: &[f32], temperature: f64, rng: &mut Xoshiro256PlusPlus) -> u32 {
    let m = v.iter().cloned().fold(f32::NEG_INFINITY, f32::max) as f64;
    let w: Vec<f64> = v
        .iter()
        .map(|&x| ((x as f64 - m) / temperature).exp())
        .collect();
    let total: f64 = w.iter().sum();
    let mut u = rng.next_f64() * total;
    for (i, x) in w.iter().enumerate() {
        if u < *x {
            return i as u32;
        }
        u -= x;
    }
    (v.len() - 1) as u32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_policy_by_hand_outputs_what_burn_computes() {
        use crate::nets::{Body, Head, InputScaling};
        let net = NetSpec {
            body: Body::Mlp { obs_len: 4 },
            head: Head::ActorCritic,
            n_actions: 2,
            input_scaling: InputScaling::AsIs,
            memory: None,
        };
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(6);
        let mut params = net.init(&mut rng);
        for v in params.values.iter_mut() {
            *v += rng.uniform(-0.3, 0.3) as f32;
        }
        let mut burn = Policy::new(net, &params, Selection::Sample);
        let mut hand = Policy::by_hand(net, params, Selection::Sample);
        for _ in 0..50 {
            let obs: Vec<f32> = (0..4).map(|_| rng.uniform(-2.0, 2.0) as f32).collect();
            let a = burn.outputs(&obs).to_vec();
            let b = hand.outputs(&obs).to_vec();
            assert!(
                a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-5),
                "{a:?} {b:?}"
            );
        }
    }

    #[test]
    fn softmax_sampling_follows_the_probabilities() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(2);
        // ln 1, ln 2, ln 7: probabilities 0.1, 0.2, 0.7.
        let logits = [0.0f32, 2f32.ln(), 7f32.ln()];
        let mut counts = [0usize; 3];
        for _ in 0..100_000 {
            counts[sample_softmax(&logits, 1.0, &mut rng) as usize] += 1;
        }
        for (c, p) in counts.iter().zip([0.1, 0.2, 0.7]) {
            assert!((*c as f64 / 1e5 - p).abs() < 0.01, "{counts:?}");
        }
        assert_eq!(argmax(&[1.0, 3.0, 3.0]), 1);
    }
}
