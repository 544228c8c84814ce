//! The models of Reactive Exploration (docs/paper_setup.md section 4; the paper's appendix
//! tables): the Intrinsic Curiosity Module, the reward model and Random Network Distillation.
//!
//! Like the policy networks of `lifelong_learner`, each model is a function of one flat
//! parameter list ([`Params`]) trained by its own [`Adam`], both from the shared numerics of
//! [`lifelong_nn`], with the learner's layers. The paper uses one Adam over policy
//! and curiosity models with the gradient clip on the policy only; Adam works per parameter, so
//! one Adam per model takes exactly the same steps.
//!
//! Layouts (weights `[in, out]`, PyTorch's default initialisation, which the reference keeps):
//! - encoder `e` (6 tensors): image: the policy's two convolutions, flatten, Linear -> 128, ReLU;
//!   vector: Linear -> 128, ReLU, Linear -> 128, ReLU, Linear -> 128.
//! - ICM: encoder; forward model `[e(s), onehot(a)]` -> 128 ReLU -> 128 ReLU -> 128;
//!   inverse model `[e(s), e(s')]` -> 128 ReLU -> 128 ReLU -> n_actions.
//! - reward model: image: the two convolutions, flatten, `[., onehot(a)]` -> 128 ReLU -> 128 ReLU
//!   -> 1; vector: `[onehot(a), s]` -> 128 ReLU -> 128 ReLU -> 128 ReLU -> 1.
//! - RND: target (frozen) and predictor of one shape: image: convolutions, Linear -> 128 ReLU,
//!   Linear -> 128; vector: Linear -> 128 ReLU, Linear -> 128 ReLU, Linear -> 128.

use burn::tensor::activation::{log_softmax, relu};
use burn::tensor::{Device, Tensor, TensorData};
use lifelong_env::WorldConfig;
use lifelong_nn::adam::Adam;
use lifelong_nn::init::fan_in_uniform;
use lifelong_nn::layers::{conv_layout, conv_stack, dense, linear};
use lifelong_nn::params::{ParamSpec, Params, flat_grads, to_vec};
use lifelong_numerics::rng::Xoshiro256PlusPlus;

/// Width of the encoder's output and of every hidden layer.
pub const WIDTH: usize = 128;

/// What a model reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Input {
    /// A `side x side x 3` image, channel last.
    Image {
        /// Image side (11 for JellyBean-Base).
        side: usize,
    },
    /// A state vector.
    Vector {
        /// Its length.
        len: usize,
    },
}

impl Input {
    /// The input of a world's observations.
    pub fn for_world(world: &WorldConfig) -> Input {
        match world {
            WorldConfig::JellyBean(c) => Input::Image {
                side: c.view_side(),
            },
            WorldConfig::CartPole(_) => Input::Vector {
                len: world.obs_len(),
            },
        }
    }

    /// Floats per observation.
    pub fn obs_len(self) -> usize {
        match self {
            Input::Image { side } => side * side * 3,
            Input::Vector { len } => len,
        }
    }
}

/// PyTorch's default initialisation of `nn.Linear` and `nn.Conv2d`: weights and biases
/// `U(-1/sqrt(fan_in), 1/sqrt(fan_in))`.
fn pytorch_init(layout: Vec<ParamSpec>, rng: &mut Xoshiro256PlusPlus) -> Params {
    let mut p = Params::zeros(layout);
    for i in (0..p.layout.len()).step_by(2) {
        let [inputs, outputs] = p.layout[i].shape;
        let w = fan_in_uniform(inputs * outputs, inputs, rng);
        p.slice_mut(i).copy_from_slice(&w);
        let b = fan_in_uniform(outputs, inputs, rng);
        p.slice_mut(i + 1).copy_from_slice(&b);
    }
    p
}

fn encoder_layout(l: &mut Vec<ParamSpec>, input: Input) {
    match input {
        Input::Image { side } => {
            let flat = conv_layout(l, side);
            linear(l, "enc.fc", flat, WIDTH);
        }
        Input::Vector { len } => {
            linear(l, "enc1", len, WIDTH);
            linear(l, "enc2", WIDTH, WIDTH);
            linear(l, "enc3", WIDTH, WIDTH);
        }
    }
}

/// The encoder on a batch (`p[0..6]`): `[batch, 128]`.
fn encode(p: &[Tensor<2>], input: Input, obs: &[f32], d: &Device) -> Tensor<2> {
    match input {
        Input::Image { side } => relu(dense(conv_stack(p, obs, side, d), p, 4)),
        Input::Vector { len } => {
            let x = rows(obs.to_vec(), len, d);
            dense(relu(dense(relu(dense(x, p, 0)), p, 2)), p, 4)
        }
    }
}

fn rows(values: Vec<f32>, width: usize, d: &Device) -> Tensor<2> {
    let n = values.len() / width;
    Tensor::from_data(TensorData::new(values, [n, width]), d)
}

/// One-hot rows `[batch, n]` for `actions`.
pub fn one_hot(actions: &[u32], n: usize, d: &Device) -> Tensor<2> {
    let mut v = vec![0.0f32; actions.len() * n];
    for (i, &a) in actions.iter().enumerate() {
        v[i * n + a as usize] = 1.0;
    }
    rows(v, n, d)
}

/// Row sums of squares: `[batch, k]` -> `[batch]`.
fn row_squares(x: Tensor<2>) -> Tensor<1> {
    x.powi_scalar(2).sum_dim(1).squeeze_dim(1)
}

/// Parameters and their optimiser.
#[derive(Debug, Clone)]
pub struct Trained {
    /// Current values.
    pub params: Params,
    /// Adam over them.
    pub adam: Adam,
}

impl Trained {
    fn new(layout: Vec<ParamSpec>, rng: &mut Xoshiro256PlusPlus, lr: f64, eps: f64) -> Self {
        let params = pytorch_init(layout, rng);
        let adam = Adam::new(params.len(), lr, eps);
        Trained { params, adam }
    }

    /// One Adam step with the gradients of `tensors` (from `to_tensors(.., true)`).
    pub fn step(&mut self, tensors: &[Tensor<2>], grads: &burn::tensor::Gradients) {
        let g = flat_grads(tensors, &self.params.layout, grads);
        self.adam.step(&mut self.params.values, &g);
    }
}

/// The Intrinsic Curiosity Module (Pathak et al., 2017) as the paper configures it.
#[derive(Debug, Clone)]
pub struct Icm {
    /// What it reads.
    pub input: Input,
    /// Discrete actions.
    pub n_actions: usize,
    /// Encoder, forward and inverse model, in one list.
    pub net: Trained,
}

/// What the ICM computes on a batch of transitions.
pub struct IcmOutput {
    /// `e(s)`, `[batch, 128]`.
    pub phi: Tensor<2>,
    /// `e(s')`.
    pub phi_next: Tensor<2>,
    /// The forward model's prediction of `e(s')`.
    pub phi_hat: Tensor<2>,
    /// The inverse model's action logits.
    pub logits: Tensor<2>,
}

impl Icm {
    /// A fresh ICM, initialised from `rng`, with Adam at `lr` and `eps`.
    pub fn new(
        input: Input,
        n_actions: usize,
        rng: &mut Xoshiro256PlusPlus,
        lr: f64,
        eps: f64,
    ) -> Self {
        Icm {
            input,
            n_actions,
            net: Trained::new(Self::layout(input, n_actions), rng, lr, eps),
        }
    }

    /// The parameter tensors, in order.
    pub fn layout(input: Input, n_actions: usize) -> Vec<ParamSpec> {
        let mut l = Vec::new();
        encoder_layout(&mut l, input);
        linear(&mut l, "fwd1", WIDTH + n_actions, WIDTH);
        linear(&mut l, "fwd2", WIDTH, WIDTH);
        linear(&mut l, "fwd3", WIDTH, WIDTH);
        linear(&mut l, "inv1", 2 * WIDTH, WIDTH);
        linear(&mut l, "inv2", WIDTH, WIDTH);
        linear(&mut l, "inv3", WIDTH, n_actions);
        l
    }

    /// The ICM on `b` transitions: `obs` holds the `b` observations `s` and then the `b`
    /// observations `s'`, so the encoder runs once on both.
    pub fn forward(&self, p: &[Tensor<2>], obs: &[f32], actions: &[u32], d: &Device) -> IcmOutput {
        let b = actions.len();
        let phi_all = encode(p, self.input, obs, d);
        let phi = phi_all.clone().slice([0..b, 0..WIDTH]);
        let phi_next = phi_all.slice([b..2 * b, 0..WIDTH]);
        self.heads(p, phi, phi_next, actions, d)
    }

    /// The ICM on a run of consecutive transitions: `obs` holds `s_0 .. s_b`, each encoded once.
    pub fn forward_consecutive(
        &self,
        p: &[Tensor<2>],
        obs: &[f32],
        actions: &[u32],
        d: &Device,
    ) -> IcmOutput {
        let b = actions.len();
        let phi_all = encode(p, self.input, obs, d);
        let phi = phi_all.clone().slice([0..b, 0..WIDTH]);
        let phi_next = phi_all.slice([1..b + 1, 0..WIDTH]);
        self.heads(p, phi, phi_next, actions, d)
    }

    fn heads(
        &self,
        p: &[Tensor<2>],
        phi: Tensor<2>,
        phi_next: Tensor<2>,
        actions: &[u32],
        d: &Device,
    ) -> IcmOutput {
        let x = Tensor::cat(vec![phi.clone(), one_hot(actions, self.n_actions, d)], 1);
        let phi_hat = dense(relu(dense(relu(dense(x, p, 6)), p, 8)), p, 10);
        let y = Tensor::cat(vec![phi.clone(), phi_next.clone()], 1);
        let logits = dense(relu(dense(relu(dense(y, p, 12)), p, 14)), p, 16);
        IcmOutput {
            phi,
            phi_next,
            phi_hat,
            logits,
        }
    }

    /// The training loss `w * L_fwd + (1 - w) * L_inv` with
    /// `L_fwd = 0.5 * mean_batch ||phi_hat - sg(e(s'))||^2` (squares summed over the 128
    /// dimensions) and `L_inv` the cross-entropy of the taken action. Returns (loss, L_fwd,
    /// L_inv).
    pub fn loss(
        &self,
        out: &IcmOutput,
        actions: &[u32],
        forward_weight: f64,
        d: &Device,
    ) -> (Tensor<1>, Tensor<1>, Tensor<1>) {
        let fwd = row_squares(out.phi_hat.clone() - out.phi_next.clone().detach()).mean() * 0.5;
        let inv = -(log_softmax(out.logits.clone(), 1) * one_hot(actions, self.n_actions, d))
            .sum_dim(1)
            .mean()
            .reshape([1]);
        let total = fwd.clone() * forward_weight + inv.clone() * (1.0 - forward_weight);
        (total, fwd, inv)
    }
}

/// The reward model `g(s, a) -> r`.
#[derive(Debug, Clone)]
pub struct RewardModel {
    /// What it reads.
    pub input: Input,
    /// Discrete actions.
    pub n_actions: usize,
    /// Its parameters.
    pub net: Trained,
}

impl RewardModel {
    /// A fresh reward model.
    pub fn new(
        input: Input,
        n_actions: usize,
        rng: &mut Xoshiro256PlusPlus,
        lr: f64,
        eps: f64,
    ) -> Self {
        RewardModel {
            input,
            n_actions,
            net: Trained::new(Self::layout(input, n_actions), rng, lr, eps),
        }
    }

    /// The parameter tensors, in order.
    pub fn layout(input: Input, n_actions: usize) -> Vec<ParamSpec> {
        let mut l = Vec::new();
        match input {
            Input::Image { side } => {
                let flat = conv_layout(&mut l, side);
                linear(&mut l, "rm1", flat + n_actions, WIDTH);
                linear(&mut l, "rm2", WIDTH, WIDTH);
                linear(&mut l, "rm3", WIDTH, 1);
            }
            Input::Vector { len } => {
                linear(&mut l, "rm1", n_actions + len, WIDTH);
                linear(&mut l, "rm2", WIDTH, WIDTH);
                linear(&mut l, "rm3", WIDTH, WIDTH);
                linear(&mut l, "rm4", WIDTH, 1);
            }
        }
        l
    }

    /// Predicted rewards `[batch]` for observations `obs` and `actions`.
    pub fn forward(&self, p: &[Tensor<2>], obs: &[f32], actions: &[u32], d: &Device) -> Tensor<1> {
        let a = one_hot(actions, self.n_actions, d);
        let g = match self.input {
            Input::Image { side } => {
                let x = Tensor::cat(vec![conv_stack(p, obs, side, d), a], 1);
                dense(relu(dense(relu(dense(x, p, 4)), p, 6)), p, 8)
            }
            Input::Vector { len } => {
                let x = Tensor::cat(vec![a, rows(obs.to_vec(), len, d)], 1);
                let h = relu(dense(relu(dense(relu(dense(x, p, 0)), p, 2)), p, 4));
                dense(h, p, 6)
            }
        };
        g.squeeze_dim(1)
    }
}

/// Random Network Distillation (Burda et al., 2019): a predictor trained to match a frozen
/// random target on each next observation.
#[derive(Debug, Clone)]
pub struct Rnd {
    /// What it reads.
    pub input: Input,
    /// The frozen target.
    pub target: Params,
    /// The predictor and its optimiser.
    pub predictor: Trained,
}

impl Rnd {
    /// A fresh pair; target and predictor are drawn independently.
    pub fn new(input: Input, rng: &mut Xoshiro256PlusPlus, lr: f64, eps: f64) -> Self {
        let target = pytorch_init(Self::layout(input), rng);
        Rnd {
            input,
            target,
            predictor: Trained::new(Self::layout(input), rng, lr, eps),
        }
    }

    /// The layout of target and predictor.
    pub fn layout(input: Input) -> Vec<ParamSpec> {
        let mut l = Vec::new();
        match input {
            Input::Image { side } => {
                let flat = conv_layout(&mut l, side);
                linear(&mut l, "fc", flat, WIDTH);
                linear(&mut l, "out", WIDTH, WIDTH);
            }
            Input::Vector { len } => {
                linear(&mut l, "l1", len, WIDTH);
                linear(&mut l, "l2", WIDTH, WIDTH);
                linear(&mut l, "out", WIDTH, WIDTH);
            }
        }
        l
    }

    /// One of the two networks on a batch: `[batch, 128]`.
    pub fn embed(&self, p: &[Tensor<2>], obs: &[f32], d: &Device) -> Tensor<2> {
        match self.input {
            Input::Image { side } => dense(relu(dense(conv_stack(p, obs, side, d), p, 4)), p, 6),
            Input::Vector { len } => {
                let x = rows(obs.to_vec(), len, d);
                dense(relu(dense(relu(dense(x, p, 0)), p, 2)), p, 4)
            }
        }
    }
}

/// A tensor's values.
pub fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    to_vec(t)
}

/// Per-row squared distance of two `[batch, k]` tensors, as values.
pub fn squared_distances(a: Tensor<2>, b: Tensor<2>) -> Vec<f32> {
    to_vec(row_squares(a - b))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layouts_have_the_papers_sizes() {
        let count = |l: Vec<ParamSpec>| l.iter().map(ParamSpec::len).sum::<usize>();
        let image = Input::Image { side: 11 };
        // Encoder 896 + 18,496 + 32,896; forward (131*128+128) + 2 * 16,512; inverse
        // (256*128+128) + 16,512 + (128*3+3).
        assert_eq!(
            count(Icm::layout(image, 3)),
            52_288 + 16_896 + 33_024 + 32_896 + 16_512 + 387
        );
        // Convolutions 19,392; (259*128+128) + 16,512 + 129.
        assert_eq!(
            count(RewardModel::layout(image, 3)),
            19_392 + 33_280 + 16_641
        );
        let vector = Input::Vector { len: 4 };
        assert_eq!(
            count(Icm::layout(vector, 2)),
            640 + 2 * 16_512 + (130 * 128 + 128) + 2 * 16_512 + 32_896 + 16_512 + 258
        );
        assert_eq!(
            count(RewardModel::layout(vector, 2)),
            (6 * 128 + 128) + 2 * 16_512 + 129
        );
    }

    #[test]
    fn one_hot_rows() {
        let d = Device::flex();
        assert_eq!(
            to_vec(one_hot(&[2, 0], 3, &d)),
            vec![0.0, 0.0, 1.0, 1.0, 0.0, 0.0]
        );
    }

    #[test]
    fn the_inverse_loss_of_uniform_logits_is_ln_of_the_action_count() {
        let d = Device::flex();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let mut icm = Icm::new(Input::Vector { len: 4 }, 2, &mut rng, 1e-3, 1e-8);
        // Zero the inverse model's last layer: logits 0, cross-entropy ln 2.
        let n = icm.net.params.layout.len();
        icm.net.params.slice_mut(n - 2).fill(0.0);
        icm.net.params.slice_mut(n - 1).fill(0.0);
        let p = icm.net.params.to_tensors(&d, false);
        let obs = vec![0.1f32; 4 * 4];
        let out = icm.forward(&p, &obs, &[0, 1], &d);
        let (_, fwd, inv) = icm.loss(&out, &[0, 1], 0.2, &d);
        assert!((to_vec(inv)[0] - 2f32.ln()).abs() < 1e-6);
        // Both halves of `obs` are equal, so the forward loss is half the mean squared distance
        // between the prediction and e(s) itself.
        let want: f32 = squared_distances(out.phi_hat, out.phi).iter().sum::<f32>() / 4.0;
        assert!((to_vec(fwd)[0] - want).abs() < 1e-4 * want.max(1.0));
    }
}
