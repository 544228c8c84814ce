//! The paper's policy, value and Q networks as functions of a flat parameter list
//! ([`lifelong_nn::params`]), built from the shared layers of [`lifelong_nn::layers`].
//!
//! - JellyBean CNN: Conv(3->32, k3, s2) ReLU, Conv(32->64, k3, s2) ReLU, flatten (256),
//!   Linear(256->128) ReLU; the convolutions are [`lifelong_nn::layers::conv_stack`] (im2col).
//! - CartPole: SB3's MlpPolicy, separate 64-64 tanh bodies for policy and value.
//! - DQN: the same bodies (ReLU MLP 64-64 for vectors) and a linear Q head.
//!
//! Weights are stored `[in, out]` (so a layer is `x.matmul(w) + b`); initialisation happens in
//! PyTorch's `[out, in]` order and is transposed, so a PyTorch seed-for-seed comparison is only a
//! transpose away.

use crate::recurrent::{self, Memory, State};
use burn::tensor::activation::{relu, tanh};
use burn::tensor::{Device, Int, Tensor, TensorData};
use lifelong_nn::init::{fan_in_uniform, orthogonal};
use lifelong_nn::layers::{CONV2, batch, conv_layout, conv_out, conv_stack_layers, dense, linear};
use lifelong_nn::params::{ParamSpec, Params};
use lifelong_numerics::rng::Xoshiro256PlusPlus;
use std::borrow::Cow;
use std::ops::Range;

/// What the network reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Body {
    /// A `side x side x 3` image, channel last (JellyBean's view), through the CNN.
    Cnn {
        /// Image side (11 for JellyBean-Base).
        side: usize,
    },
    /// A vector (CartPole's state) through 64-64 MLPs.
    Mlp {
        /// Vector length.
        obs_len: usize,
    },
}

/// What the network outputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Head {
    /// Action logits and a state value (PPO).
    ActorCritic,
    /// One Q-value per action (DQN).
    Q,
}

/// What the first layer reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum InputScaling {
    /// The observation as the world gives it.
    #[default]
    AsIs,
    /// The observation divided by this, in f32. 255 is how Stable-Baselines3 preprocesses an
    /// observation space declared as a `uint8` image (`preprocess_obs`, `normalize_images=True`):
    /// what the reference's networks see of JellyBean's {0, 1} vision (config `fidelity:
    /// vision_scaled_by_255`); other divisors measure what that scaling does (`fidelity:
    /// {vision_divisor: N}`).
    DividedBy(u32),
}

/// A network: body, head and action count. Its layout and forward pass follow from these.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NetSpec {
    /// Input processing.
    pub body: Body,
    /// Outputs.
    pub head: Head,
    /// Discrete actions.
    pub n_actions: usize,
    /// How observations are scaled before the body.
    pub input_scaling: InputScaling,
    /// An LSTM between the body and the heads (PPO-LSTM; actor-critic nets only).
    pub memory: Option<Memory>,
}

const FEATURES: usize = 128;
const HIDDEN: usize = 64;

impl NetSpec {
    /// Floats per observation.
    pub fn obs_len(&self) -> usize {
        match self.body {
            Body::Cnn { side } => side * side * 3,
            Body::Mlp { obs_len } => obs_len,
        }
    }

    /// The parameter tensors, in order.
    pub fn layout(&self) -> Vec<ParamSpec> {
        let mut l = Vec::new();
        let a = self.n_actions;
        // PPO-LSTM: an LSTM on the CNN's features, or on the MLP's raw vector; what follows it
        // (the heads, the MLP's 64-64 towers) reads its hidden output.
        let lstm = |l: &mut Vec<ParamSpec>, inputs: usize| match self.memory {
            Some(m) if self.head == Head::ActorCritic => {
                recurrent::layout(l, inputs, m.hidden);
                m.hidden
            }
            _ => inputs,
        };
        match (self.body, self.head) {
            (Body::Cnn { side }, head) => {
                let flat = conv_layout(&mut l, side);
                linear(&mut l, "fc", flat, FEATURES);
                let width = lstm(&mut l, FEATURES);
                match head {
                    Head::ActorCritic => {
                        linear(&mut l, "action", width, a);
                        linear(&mut l, "value", width, 1);
                    }
                    Head::Q => linear(&mut l, "q", FEATURES, a),
                }
            }
            (Body::Mlp { obs_len }, Head::ActorCritic) => {
                let width = lstm(&mut l, obs_len);
                linear(&mut l, "pi1", width, HIDDEN);
                linear(&mut l, "pi2", HIDDEN, HIDDEN);
                linear(&mut l, "vf1", width, HIDDEN);
                linear(&mut l, "vf2", HIDDEN, HIDDEN);
                linear(&mut l, "action", HIDDEN, a);
                linear(&mut l, "value", HIDDEN, 1);
            }
            (Body::Mlp { obs_len }, Head::Q) => {
                linear(&mut l, "q1", obs_len, HIDDEN);
                linear(&mut l, "q2", HIDDEN, HIDDEN);
                linear(&mut l, "q", HIDDEN, a);
            }
        }
        l
    }

    /// Initial parameters. Actor-critic nets: SB3's `ortho_init` (orthogonal, gain sqrt(2) in
    /// the bodies, 0.01 for the action head, 1 for the value head, zero biases). Q-nets: PyTorch's
    /// default layer initialisation, which SB3's DQN keeps.
    pub fn init(&self, rng: &mut Xoshiro256PlusPlus) -> Params {
        let mut p = Params::zeros(self.layout());
        for i in (0..p.layout.len()).step_by(2) {
            let [inputs, outputs] = p.layout[i].shape;
            let name = p.layout[i].name.clone();
            // PyTorch's nn.LSTM draws every weight and bias within 1/sqrt(hidden);
            // sb3-contrib's orthogonal initialisation does not reach it.
            let lstm = name.starts_with("lstm.");
            let w = match self.head {
                _ if lstm => fan_in_uniform(outputs * inputs, outputs / 4, rng),
                Head::ActorCritic => {
                    let gain = match name.as_str() {
                        "action.weight" => 0.01,
                        "value.weight" => 1.0,
                        _ => 2f64.sqrt(),
                    };
                    orthogonal(outputs, inputs, gain, rng)
                }
                Head::Q => fan_in_uniform(outputs * inputs, inputs, rng),
            };
            // `w` is PyTorch's [out, in]; ours is [in, out].
            let dst = p.slice_mut(i);
            for o in 0..outputs {
                for k in 0..inputs {
                    dst[k * outputs + o] = w[o * inputs + k];
                }
            }
            let bias_fan_in = match self.head {
                _ if lstm => Some(outputs / 4),
                Head::Q => Some(inputs),
                Head::ActorCritic => None,
            };
            if let Some(fan_in) = bias_fan_in {
                let b = fan_in_uniform(outputs, fan_in, rng);
                p.slice_mut(i + 1).copy_from_slice(&b);
            }
        }
        p
    }
}

/// What a forward pass gives.
#[derive(Debug, Clone)]
pub struct Output {
    /// Action logits (`ActorCritic`) or Q-values (`Q`): `[batch, n_actions]`.
    pub actions: Tensor<2>,
    /// State values `[batch, 1]` (`ActorCritic` only).
    pub value: Option<Tensor<2>>,
    /// The CNN's hidden activations after their ReLU, `[rows, units]`: layer 1 (one row per
    /// position as layer 2's windows read them), layer 2 (one row per position) and the 128
    /// features; empty for the MLPs. Computed by the pass anyway; for diagnostics.
    pub hidden: Vec<Tensor<2>>,
}

impl NetSpec {
    /// The network on a batch of observations (`[batch, obs_len]` flat), with parameters `p`
    /// from [`Params::to_tensors`] on `device`.
    ///
    /// A recurrent net ([`NetSpec::memory`]) reads each observation as a sequence of its own,
    /// from a zero state; [`NetSpec::forward_sequences`] and [`NetSpec::forward_step`] carry it.
    pub fn forward(&self, p: &[Tensor<2>], obs: &[f32], device: &Device) -> Output {
        if self.memory.is_some() {
            let singles: Vec<Range<usize>> =
                (0..obs.len() / self.obs_len()).map(|i| i..i + 1).collect();
            return self.forward_sequences(p, obs, &singles, device);
        }
        let obs_len = self.obs_len();
        let obs = &*self.scaled(obs);
        match self.body {
            Body::Cnn { side } => {
                let (h1, h) = conv_stack_layers(p, obs, side, device);
                let features = relu(dense(h.clone(), p, 4));
                let positions = conv_out(conv_out(side)).pow(2);
                let h2 = h.reshape([obs.len() / obs_len * positions, CONV2]);
                let hidden = vec![h1, h2, features.clone()];
                match self.head {
                    Head::ActorCritic => Output {
                        actions: dense(features.clone(), p, 6),
                        value: Some(dense(features, p, 8)),
                        hidden,
                    },
                    Head::Q => Output {
                        actions: dense(features, p, 6),
                        value: None,
                        hidden,
                    },
                }
            }
            Body::Mlp { .. } => {
                let x = batch(obs.to_vec(), obs_len, device);
                match self.head {
                    Head::ActorCritic => {
                        let (actions, value) = mlp_towers(p, x, 0);
                        Output {
                            actions,
                            value: Some(value),
                            hidden: Vec::new(),
                        }
                    }
                    Head::Q => {
                        let h = relu(dense(relu(dense(x, p, 0)), p, 2));
                        Output {
                            actions: dense(h, p, 4),
                            value: None,
                            hidden: Vec::new(),
                        }
                    }
                }
            }
        }
    }
}

impl NetSpec {
    /// The observations as the first layer reads them.
    fn scaled<'a>(&self, obs: &'a [f32]) -> Cow<'a, [f32]> {
        match self.input_scaling {
            InputScaling::AsIs => Cow::Borrowed(obs),
            // SB3: `obs.float() / 255.0`, in f32.
            InputScaling::DividedBy(d) => {
                let d = d as f32;
                Cow::Owned(obs.iter().map(|x| x / d).collect())
            }
        }
    }

    /// A recurrent net on the sequences `seqs` of the observations `obs` (index ranges of
    /// `obs`' rows), each from a zero state. The outputs' rows are the sequences' rows one
    /// sequence after the other, in the order of `seqs`.
    pub fn forward_sequences(
        &self,
        p: &[Tensor<2>],
        obs: &[f32],
        seqs: &[Range<usize>],
        device: &Device,
    ) -> Output {
        self.recurrent(p, obs, seqs, None, device).0
    }

    /// A recurrent net on one observation after `state` (`None`: zeros), and the state after
    /// it: the actor's step.
    pub fn forward_step(
        &self,
        p: &[Tensor<2>],
        obs: &[f32],
        state: Option<State>,
        device: &Device,
    ) -> (Output, State) {
        let rows = obs.len() / self.obs_len();
        self.recurrent(p, obs, std::slice::from_ref(&(0..rows)), state, device)
    }

    /// The LSTM net on `seqs`: the observations padded to the longest sequence and laid out
    /// time-major (padding rows at a sequence's end change none of its outputs), the body on
    /// all rows, the LSTM over the steps, the heads on the sequences' own rows.
    fn recurrent(
        &self,
        p: &[Tensor<2>],
        obs: &[f32],
        seqs: &[Range<usize>],
        state: Option<State>,
        device: &Device,
    ) -> (Output, State) {
        let obs_len = self.obs_len();
        let obs = self.scaled(obs);
        let n_seqs = seqs.len();
        let steps = seqs.iter().map(|r| r.len()).max().unwrap_or(0);
        let mut x = vec![0.0f32; steps * n_seqs * obs_len];
        for (s, r) in seqs.iter().enumerate() {
            for (t, i) in r.clone().enumerate() {
                let row = t * n_seqs + s;
                x[row * obs_len..(row + 1) * obs_len]
                    .copy_from_slice(&obs[i * obs_len..(i + 1) * obs_len]);
            }
        }
        let (features, hidden, lstm_at) = match self.body {
            Body::Cnn { side } => {
                let (h1, h) = conv_stack_layers(p, &x, side, device);
                let features = relu(dense(h.clone(), p, 4));
                let positions = conv_out(conv_out(side)).pow(2);
                let h2 = h.reshape([steps * n_seqs * positions, CONV2]);
                (features.clone(), vec![h1, h2, features], 6)
            }
            Body::Mlp { .. } => (batch(x, obs_len, device), Vec::new(), 0),
        };
        let (outputs, state) =
            recurrent::unroll(p, lstm_at, features, n_seqs, steps, state, device);
        let padded = seqs.iter().any(|r| r.len() != steps);
        let z = if n_seqs == 1 && !padded {
            outputs
        } else {
            let rows: Vec<i64> = seqs
                .iter()
                .enumerate()
                .flat_map(|(s, r)| (0..r.len()).map(move |t| (t * n_seqs + s) as i64))
                .collect();
            let n = rows.len();
            outputs.select(
                0,
                Tensor::<1, Int>::from_data(TensorData::new(rows, [n]), device),
            )
        };
        let heads = lstm_at + 4;
        let (actions, value) = match self.body {
            Body::Cnn { .. } => (dense(z.clone(), p, heads), dense(z, p, heads + 2)),
            Body::Mlp { .. } => mlp_towers(p, z, heads),
        };
        let out = Output {
            actions,
            value: Some(value),
            hidden,
        };
        (out, state)
    }
}

/// SB3's MLP actor-critic after its input `x`: two 64-64 tanh towers and their heads, the
/// parameters from `p[at..at + 12]`. Returns (action logits, state values).
fn mlp_towers(p: &[Tensor<2>], x: Tensor<2>, at: usize) -> (Tensor<2>, Tensor<2>) {
    let pi = tanh(dense(tanh(dense(x.clone(), p, at)), p, at + 2));
    let vf = tanh(dense(tanh(dense(x, p, at + 4)), p, at + 6));
    (dense(pi, p, at + 8), dense(vf, p, at + 10))
}

#[cfg(test)]
mod tests {
    use super::*;
    use lifelong_nn::layers::conv_stack;
    use lifelong_nn::params::to_vec;

    fn cnn() -> NetSpec {
        NetSpec {
            body: Body::Cnn { side: 11 },
            head: Head::ActorCritic,
            n_actions: 3,
            input_scaling: crate::nets::InputScaling::AsIs,
            memory: None,
        }
    }

    #[test]
    fn cnn_layout_matches_the_paper() {
        let l = cnn().layout();
        let shapes: Vec<[usize; 2]> = l.iter().map(|p| p.shape).collect();
        assert_eq!(
            shapes,
            vec![
                [27, 32],
                [1, 32],
                [288, 64],
                [1, 64],
                [256, 128],
                [1, 128],
                [128, 3],
                [1, 3],
                [128, 1],
                [1, 1]
            ]
        );
        // 896 + 18,496 + 32,896 + 387 + 129 parameters, as the PyTorch model has.
        assert_eq!(l.iter().map(ParamSpec::len).sum::<usize>(), 52_804);
    }

    /// The CNN actor-critic's state value of one 11x11x3 image: the convolutions from
    /// `lifelong_nn` (checked there against direct ones), the fully connected layer and the value
    /// head written out.
    fn value_by_hand(params: &Params, x: &[f32]) -> f32 {
        let device = Device::flex();
        let h2 = to_vec(conv_stack(
            &params.to_tensors(&device, false),
            x,
            11,
            &device,
        ));
        let (fw, fb) = (params.slice(4), params.slice(5));
        let features: Vec<f32> = (0..128)
            .map(|o| (fb[o] + (0..256).map(|k| h2[k] * fw[k * 128 + o]).sum::<f32>()).max(0.0))
            .collect();
        let (vw, vb) = (params.slice(8), params.slice(9));
        vb[0] + (0..128).map(|k| features[k] * vw[k]).sum::<f32>()
    }

    #[test]
    fn the_actor_critic_head_reads_the_convolutions_features() {
        let net = cnn();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        let mut params = net.init(&mut rng);
        // Non-zero biases so their placement is checked too.
        for i in [1, 3, 5] {
            for v in params.slice_mut(i) {
                *v = rng.uniform(-0.5, 0.5) as f32;
            }
        }
        let x: Vec<f32> = (0..363).map(|_| (rng.below(2)) as f32).collect();
        let value = value_by_hand(&params, &x);

        let device = Device::flex();
        let out = net.forward(&params.to_tensors(&device, false), &x, &device);
        let got = to_vec(out.value.unwrap())[0];
        assert!((got - value).abs() < 1e-4, "{got} vs {value}");
        assert_eq!(out.actions.dims(), [1, 3]);
    }

    #[test]
    fn sb3_image_scaling_feeds_the_first_layer_a_255th_of_the_view() {
        let net = cnn();
        let scaled = NetSpec {
            input_scaling: InputScaling::DividedBy(255),
            ..net
        };
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(11);
        let mut params = net.init(&mut rng);
        for i in [1, 3, 5] {
            for v in params.slice_mut(i) {
                *v = rng.uniform(-0.5, 0.5) as f32;
            }
        }
        let x: Vec<f32> = (0..363).map(|_| (rng.below(2)) as f32).collect();
        // What SB3's first layer reads of a {0, 1} view in a uint8 space: 1/255 for each one.
        let x255: Vec<f32> = x
            .iter()
            .map(|&v| if v == 1.0 { 1.0 / 255.0 } else { 0.0 })
            .collect();
        let by_hand = value_by_hand(&params, &x255);

        let device = Device::flex();
        let p = params.to_tensors(&device, false);
        let value = |net: &NetSpec, x: &[f32]| to_vec(net.forward(&p, x, &device).value.unwrap());
        let got = value(&scaled, &x)[0];
        assert!((got - by_hand).abs() < 1e-5, "{got} vs {by_hand}");
        // Exactly the unscaled network on the scaled view, and not the unscaled one on the view.
        assert_eq!(value(&scaled, &x), value(&net, &x255));
        assert_ne!(value(&scaled, &x), value(&net, &x));
    }

    #[test]
    fn heads_are_initialised_as_sb3() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
        let p = cnn().init(&mut rng);
        // The action head's rows are orthogonal with gain 0.01: each output column has norm 0.01.
        let w = p.slice(6);
        for o in 0..3 {
            let n: f32 = (0..128).map(|k| w[k * 3 + o].powi(2)).sum::<f32>().sqrt();
            assert!((n - 0.01).abs() < 1e-5, "{n}");
        }
        assert!(p.slice(7).iter().all(|&b| b == 0.0));
        // Q heads: PyTorch's default, within 1/sqrt(fan_in).
        let q = NetSpec {
            body: Body::Mlp { obs_len: 4 },
            head: Head::Q,
            n_actions: 2,
            input_scaling: crate::nets::InputScaling::AsIs,
            memory: None,
        };
        let p = q.init(&mut rng);
        assert!(p.slice(0).iter().all(|w| w.abs() <= 0.5));
        assert!(p.slice(1).iter().any(|&b| b != 0.0));
    }

    fn recurrent(body: Body) -> NetSpec {
        NetSpec {
            body,
            head: Head::ActorCritic,
            n_actions: 3,
            input_scaling: InputScaling::AsIs,
            memory: Some(Memory {
                hidden: 5,
                sequence_length: 4,
            }),
        }
    }

    fn random_params(net: &NetSpec, seed: u64) -> Params {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let mut p = net.init(&mut rng);
        // Non-zero biases and livelier heads, so every parameter matters.
        for v in p.values.iter_mut() {
            *v += rng.uniform(-0.2, 0.2) as f32;
        }
        p
    }

    #[test]
    fn training_sequences_compute_what_the_actor_computed_step_by_step() {
        for body in [Body::Mlp { obs_len: 4 }, Body::Cnn { side: 11 }] {
            let net = recurrent(body);
            let params = random_params(&net, 8);
            let device = Device::flex();
            let p = params.to_tensors(&device, false);
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(9);
            let n = 11;
            let obs: Vec<f32> = (0..n * net.obs_len())
                .map(|_| rng.below(2) as f32)
                .collect();
            // From step 2, with a horizon ended by transition 6 (step 8 -> 9): resets at steps 4,
            // 8, 9 and 12.
            let mut dones = vec![0u8; n];
            dones[6] = 1;
            let m = net.memory.unwrap();
            let seqs = m.sequences(2, n, &dones);
            assert_eq!(seqs, vec![0..2, 2..6, 6..7, 7..10, 10..11]);
            let together = net.forward_sequences(&p, &obs, &seqs, &device);
            let (logits, values) = (to_vec(together.actions), to_vec(together.value.unwrap()));
            // The actor: one step at a time, its state dropped where the rule says.
            let mut state = None;
            let len = net.obs_len();
            for i in 0..n {
                if i == 0 || m.resets_at(2 + i as u64, dones[i - 1] == 1) {
                    state = None;
                }
                let (out, next) =
                    net.forward_step(&p, &obs[i * len..(i + 1) * len], state, &device);
                state = Some(next);
                let (l, v) = (to_vec(out.actions), to_vec(out.value.unwrap()));
                for a in 0..3 {
                    assert!((l[a] - logits[i * 3 + a]).abs() < 1e-5, "{body:?} step {i}");
                }
                assert!((v[0] - values[i]).abs() < 1e-5, "{body:?} step {i}");
            }
            // The state is what the outputs depend on: the same observations as one sequence
            // give other outputs after the first reset.
            let one = net.forward_sequences(&p, &obs, std::slice::from_ref(&(0..n)), &device);
            let l1 = to_vec(one.actions);
            assert_eq!(l1[..6], logits[..6]);
            assert!(
                (6..n * 3).any(|k| (l1[k] - logits[k]).abs() > 1e-4),
                "{body:?}"
            );
        }
    }

    #[test]
    fn the_recurrent_gradients_match_finite_differences() {
        use burn::tensor::TensorData;
        let net = recurrent(Body::Mlp { obs_len: 4 });
        let params = random_params(&net, 3);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
        let n = 7;
        let obs: Vec<f32> = (0..n * 4).map(|_| rng.uniform(-1.0, 1.0) as f32).collect();
        let seqs = [0..3, 3..7];
        let weights: Vec<f32> = (0..n * 4).map(|_| rng.uniform(-1.0, 1.0) as f32).collect();
        // A scalar of every output: sum(w . [logits, value]).
        let loss = |p: &[Tensor<2>], device: &Device| {
            let out = net.forward_sequences(p, &obs, &seqs, device);
            let both = Tensor::cat(vec![out.actions, out.value.unwrap()], 1);
            let w = Tensor::<2>::from_data(TensorData::new(weights.clone(), [n, 4]), device);
            (both * w).sum()
        };
        let train = Device::flex().autodiff();
        let p = params.to_tensors(&train, true);
        let grads = loss(&p, &train).backward();
        let analytic = lifelong_nn::params::flat_grads(&p, &params.layout, &grads);
        let infer = Device::flex();
        let value = |values: &[f32]| {
            let q = Params {
                layout: params.layout.clone(),
                values: values.to_vec(),
            };
            to_vec(loss(&q.to_tensors(&infer, false), &infer))[0] as f64
        };
        // Every coordinate of the LSTM's four tensors and of the first policy layer; the rest by
        // a stride. Central differences in f32: a relative error of a few 1e-3 is the floor.
        let lstm_and_pi1: usize = params.layout[..6].iter().map(ParamSpec::len).sum();
        let mut checked = 0;
        for k in (0..params.len()).filter(|&k| k < lstm_and_pi1 || k % 7 == 0) {
            let eps = 1e-2f32;
            let mut up = params.values.clone();
            up[k] += eps;
            let mut down = params.values.clone();
            down[k] -= eps;
            let numeric = (value(&up) - value(&down)) / (2.0 * eps as f64);
            let a = analytic[k] as f64;
            assert!(
                (numeric - a).abs() <= 2e-2 * a.abs().max(0.05),
                "parameter {k}: finite differences {numeric} against {a}"
            );
            checked += 1;
        }
        assert!(checked > 400, "{checked}");
        // The recurrent weights do carry gradient (the state is not cut).
        let hh = &params.layout[..2].iter().map(ParamSpec::len).sum::<usize>();
        assert!(
            analytic[*hh..*hh + params.layout[2].len()]
                .iter()
                .any(|g| g.abs() > 1e-3)
        );
    }
}
