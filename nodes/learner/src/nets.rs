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

use burn::tensor::activation::{relu, tanh};
use burn::tensor::{Device, Tensor};
use lifelong_env::rng::Xoshiro256PlusPlus;
use lifelong_nn::init::{fan_in_uniform, orthogonal};
use lifelong_nn::layers::{CONV2, batch, conv_layout, conv_out, conv_stack_layers, dense, linear};
use lifelong_nn::params::{ParamSpec, Params};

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
        match (self.body, self.head) {
            (Body::Cnn { side }, head) => {
                let flat = conv_layout(&mut l, side);
                linear(&mut l, "fc", flat, FEATURES);
                match head {
                    Head::ActorCritic => {
                        linear(&mut l, "action", FEATURES, a);
                        linear(&mut l, "value", FEATURES, 1);
                    }
                    Head::Q => linear(&mut l, "q", FEATURES, a),
                }
            }
            (Body::Mlp { obs_len }, Head::ActorCritic) => {
                linear(&mut l, "pi1", obs_len, HIDDEN);
                linear(&mut l, "pi2", HIDDEN, HIDDEN);
                linear(&mut l, "vf1", obs_len, HIDDEN);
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
            let w = match self.head {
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
            if self.head == Head::Q {
                let b = fan_in_uniform(outputs, inputs, rng);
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
    pub fn forward(&self, p: &[Tensor<2>], obs: &[f32], device: &Device) -> Output {
        let obs_len = self.obs_len();
        let scaled: Vec<f32>;
        let obs = match self.input_scaling {
            InputScaling::AsIs => obs,
            InputScaling::DividedBy(d) => {
                // SB3: `obs.float() / 255.0`, in f32.
                let d = d as f32;
                scaled = obs.iter().map(|x| x / d).collect();
                &scaled
            }
        };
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
                        let pi = tanh(dense(tanh(dense(x.clone(), p, 0)), p, 2));
                        let vf = tanh(dense(tanh(dense(x, p, 4)), p, 6));
                        Output {
                            actions: dense(pi, p, 8),
                            value: Some(dense(vf, p, 10)),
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
        };
        let p = q.init(&mut rng);
        assert!(p.slice(0).iter().all(|w| w.abs() <= 0.5));
        assert!(p.slice(1).iter().any(|&b| b != 0.0));
    }
}
