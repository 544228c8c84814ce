//! Algorithm configs with Stable-Baselines3's names and defaults (docs/paper_setup.md
//! sections 3 and 4).
//!
//! Each `Default` holds the values of SB3 0.10 (the reference implementation's version), citing
//! the SB3 file they come from. Presets in `launch_configs/algorithms/` only state what differs.

use crate::settings;
use crate::settings::{AtLeast, Choice, Flag, Given, OneOf, Section, Settings, Whole};
use crate::yaml::{Ctx, Map, Node, Range};
use serde::Serialize;

/// A learning algorithm and its hyperparameters.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum AlgorithmConfig {
    /// Uniformly random actions: the floor of every curve.
    Random,
    /// Proximal Policy Optimisation, optionally with curiosity or an LSTM.
    Ppo(PpoConfig),
    /// Deep Q-Network and its ablations.
    Dqn(DqnConfig),
}

impl AlgorithmConfig {
    /// The algorithm's kind name.
    pub fn kind(&self) -> &'static str {
        match self {
            AlgorithmConfig::Random => "random",
            AlgorithmConfig::Ppo(_) => "ppo",
            AlgorithmConfig::Dqn(_) => "dqn",
        }
    }
}

/// The largest `first_layer_divisor`, as `fidelity.vision_divisor`'s.
pub const MAX_FIRST_LAYER_DIVISOR: u64 = 65_535;

fn is_one(v: &u64) -> bool {
    *v == 1
}

settings! {
    /// PPO. Defaults: `stable_baselines3/ppo/ppo.py` (SB3 0.10), Adam eps from
    /// `common/policies.py` (`optimizer_kwargs` eps 1e-5 for PPO).
    #[derive(Debug, Clone, PartialEq, Serialize)]
    pub struct PpoConfig {
        /// Adam step size. SB3: 3e-4.
        learning_rate: f64 = 3e-4, Range::UnitOpenClosed;
        /// Steps per rollout. SB3: 2048.
        n_steps: u64 = 2048, AtLeast(2);
        /// Minibatch size. SB3: 64.
        batch_size: u64 = 64, AtLeast(1);
        /// Passes over each rollout. SB3: 10.
        n_epochs: u64 = 10, AtLeast(1);
        /// Discount. SB3: 0.99.
        gamma: f64 = 0.99, Range::UnitOpenClosed;
        /// GAE lambda. SB3: 0.95.
        gae_lambda: f64 = 0.95, Range::Probability;
        /// Surrogate clipping. SB3: 0.2.
        clip_range: f64 = 0.2, Range::Between(1e-6, 10.0);
        /// Advantages normalised per minibatch. SB3: true.
        normalize_advantage: bool = true, Flag;
        /// Entropy bonus. SB3: 0.0 (the paper's PPO+ME: 0.01).
        ent_coef: f64 = 0.0, COEFFICIENT;
        /// Value loss weight. SB3: 0.5.
        vf_coef: f64 = 0.5, COEFFICIENT;
        /// Global gradient norm clip. SB3: 0.5.
        max_grad_norm: f64 = 0.5, GRAD_NORM;
        /// Adam epsilon. SB3's PPO: 1e-5.
        adam_eps: f64 = 1e-5, ADAM_EPS;
        /// Trains the CNN's first layer as the reference's inputs divided by N would train it,
        /// with the inputs left as they are: its initial weights and learning rate divided by N,
        /// its Adam epsilon multiplied by N, and its gradient counted divided by N in the
        /// global-norm clip (the algebra of `W (x / N) = (W / N) x`, docs/fidelity.md). 1: off.
        /// JellyBean's CNN only.
        first_layer_divisor: u64 = 1, Whole(1, MAX_FIRST_LAYER_DIVISOR), omit_if "is_one";
        /// How SB3's MLP actor-critic (CartPole) gets its gradients: `by_hand`, its forward
        /// pass and PPO loss differentiated in plain loops (tested against burn's autodiff to
        /// 1e-5), or `autodiff`, burn's graph. The CNN and the LSTM always use autodiff.
        gradients: Gradients = Gradients::ByHand, OneOf, omit_if "Gradients::is_default";
        /// An LSTM after the feature extractor (PPO-LSTM), if set.
        lstm: Option<LstmConfig> = None, Section, omit_if "Option::is_none";
        /// Intrinsic rewards (Reactive Exploration), if set.
        curiosity: Option<CuriosityConfig> = None, Section, omit_if "Option::is_none";
    }
}

settings! {
    /// PPO-LSTM: one LSTM layer between the feature extractor (the CNN's 128 features, or
    /// CartPole's raw state) and the heads. Its state starts from zero at every step that is a
    /// multiple of `sequence_length`, after each soft-horizon end and at each rollout's start,
    /// in acting and in training alike (the paper's chunks of 8). Defaults: sb3-contrib's
    /// RecurrentPPO hidden size 256; the paper's chunks of 8.
    #[derive(Debug, Clone, PartialEq, Serialize)]
    pub struct LstmConfig {
        /// LSTM hidden units. sb3-contrib: 256.
        hidden_size: u64 = 256, Whole(1, 4096);
        /// Steps between state resets (training sequences). Paper: 8.
        sequence_length: u64 = 8, AtLeast(1);
    }
}

/// Which intrinsic-reward model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CuriosityMethod {
    /// Intrinsic Curiosity Module (Pathak et al., 2017): forward-model error.
    Icm,
    /// Random Network Distillation.
    Rnd,
    /// RIDE: impact-driven exploration.
    Ride,
    /// NovelD.
    Noveld,
}

impl Choice for CuriosityMethod {
    const CHOICES: &'static [(&'static str, Self)] = &[
        ("icm", Self::Icm),
        ("rnd", Self::Rnd),
        ("ride", Self::Ride),
        ("noveld", Self::Noveld),
    ];
}

/// How PPO's MLP actor-critic is differentiated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Gradients {
    /// The loss and its gradient written out for the two 64-64 tanh towers and their heads:
    /// no per-operation framework cost.
    #[default]
    ByHand,
    /// burn's autodiff graph: the reference the hand-written path is checked against.
    Autodiff,
}

impl Choice for Gradients {
    const CHOICES: &'static [(&'static str, Self)] =
        &[("by_hand", Self::ByHand), ("autodiff", Self::Autodiff)];
}

impl Gradients {
    fn is_default(&self) -> bool {
        *self == Gradients::ByHand
    }
}

/// How the curiosity models' minibatches are drawn from a rollout.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Minibatches {
    /// Transitions shuffled across the rollout, as PPO's (and the reference's) minibatches.
    #[default]
    Shuffled,
    /// Runs of consecutive transitions (the order of the runs and where they start drawn anew
    /// each pass): a run of b transitions holds b + 1 observations, so the encoder sees about
    /// half the images of a shuffled minibatch, which holds 2b. Beyond the paper, for speed.
    Consecutive,
    /// The reference code's pairing (docs/paper_setup.md section 4.1: a bug there, not what the
    /// paper describes): in each shuffled minibatch, each transition's state and action paired
    /// with the *next transition in the shuffled order*'s state as its next state. Kept to test
    /// whether the paper's results depend on it.
    ReferencePairs,
}

impl Choice for Minibatches {
    const CHOICES: &'static [(&'static str, Self)] = &[
        ("shuffled", Self::Shuffled),
        ("consecutive", Self::Consecutive),
        ("reference_pairs", Self::ReferencePairs),
    ];
}

impl Minibatches {
    fn is_default(&self) -> bool {
        *self == Minibatches::Shuffled
    }
}

settings! {
    /// Reactive Exploration: `r = alpha * r_s + beta * r_r + (1 - alpha - beta) * r_e`
    /// (docs/paper_setup.md section 4). Defaults: the paper's JellyBean observation-shift preset.
    #[derive(Debug, Clone, PartialEq, Serialize)]
    pub struct CuriosityConfig {
        /// The model behind r_s. Paper: icm.
        method: CuriosityMethod = CuriosityMethod::Icm, OneOf;
        /// Weight of the state-model reward r_s. Paper (JellyBean): 0.85.
        alpha: f64 = 0.85, Range::Probability;
        /// Weight of the reward-model reward r_r; 0 trains no reward model. Paper (JellyBean): 0.
        beta: f64 = 0.0, Range::Probability;
        /// r_s = scale_s / 2 * error^2. Paper (JellyBean): 0.01, CartPole 1.0.
        scale_s: f64 = 0.01, SCALE;
        /// r_r = scale_r / 2 * error^2. Paper (CartPole): 0.2.
        scale_r: f64 = 1.0, SCALE;
        /// Weight of the ICM forward loss; the inverse loss gets 1 minus it. Paper: 0.2.
        forward_loss_weight: f64 = 0.2, Range::Probability;
        /// Normalise intrinsic and extrinsic rewards by running statistics (beyond the paper).
        auto_balance: bool = false, Flag;
        /// Passes of the curiosity models over each rollout, in PPO's minibatches; absent takes
        /// PPO's `n_epochs` (10), as the reference trains them inside PPO's minibatch loop. The
        /// paper notes the models may train on their own timescale: fewer passes cost less wall
        /// time.
        epochs: Option<u64> = None, Given(AtLeast(1)), omit_if "Option::is_none";
        /// How the minibatches are drawn. Paper: shuffled.
        minibatches: Minibatches = Minibatches::Shuffled, OneOf, omit_if "Minibatches::is_default";
    }
}

/// How DQN's epsilon evolves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Exploration {
    /// SB3: from `exploration_initial_eps` to `exploration_final_eps` over the first
    /// `exploration_fraction` of all steps.
    Linear,
    /// The paper's ablation: `eps = max(1 - (t mod n) / (0.1 n), final)`, restarted at each shift
    /// of the schedule (n = its period), i.e. with prior knowledge of when shifts happen.
    Informed,
}

impl Choice for Exploration {
    const CHOICES: &'static [(&'static str, Self)] =
        &[("linear", Self::Linear), ("informed", Self::Informed)];
}

/// How DQN picks actions from Q-values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ActionSelection {
    /// Epsilon-greedy (SB3).
    EpsilonGreedy,
    /// Sampled from softmax(Q) (the paper's DQN-stochastic).
    Softmax,
}

impl Choice for ActionSelection {
    const CHOICES: &'static [(&'static str, Self)] = &[
        ("epsilon_greedy", Self::EpsilonGreedy),
        ("softmax", Self::Softmax),
    ];
}

settings! {
    /// DQN. Defaults: `stable_baselines3/dqn/dqn.py` (SB3 0.10; PyTorch's Adam eps 1e-8).
    #[derive(Debug, Clone, PartialEq, Serialize)]
    pub struct DqnConfig {
        /// Adam step size. SB3: 1e-4.
        learning_rate: f64 = 1e-4, Range::UnitOpenClosed;
        /// Replay capacity in transitions. SB3: 1e6.
        buffer_size: u64 = 1_000_000, AtLeast(1);
        /// Steps before learning starts. SB3 0.10: 5e4.
        learning_starts: u64 = 50_000, AtLeast(0);
        /// Minibatch size. SB3: 32.
        batch_size: u64 = 32, AtLeast(1);
        /// Target update coefficient (1 = hard copy). SB3: 1.0.
        tau: f64 = 1.0, Range::UnitOpenClosed;
        /// Discount. SB3: 0.99.
        gamma: f64 = 0.99, Range::UnitOpenClosed;
        /// Environment steps between updates. SB3: 4.
        train_freq: u64 = 4, AtLeast(1);
        /// Gradient steps per update. SB3: 1.
        gradient_steps: u64 = 1, AtLeast(1);
        /// Steps between target network updates. SB3: 1e4.
        target_update_interval: u64 = 10_000, AtLeast(1);
        /// Fraction of all steps over which epsilon falls. SB3: 0.1.
        exploration_fraction: f64 = 0.1, Range::Probability;
        /// Epsilon at the start. SB3: 1.0.
        exploration_initial_eps: f64 = 1.0, Range::Probability;
        /// Epsilon at the end of its fall. SB3: 0.05.
        exploration_final_eps: f64 = 0.05, Range::Probability;
        /// Global gradient norm clip. SB3: 10.
        max_grad_norm: f64 = 10.0, GRAD_NORM;
        /// Adam epsilon. PyTorch: 1e-8.
        adam_eps: f64 = 1e-8, ADAM_EPS;
        /// Epsilon schedule.
        exploration: Exploration = Exploration::Linear, OneOf;
        /// Action choice from Q-values.
        action_selection: ActionSelection = ActionSelection::EpsilonGreedy, OneOf;
        /// Prioritised replay, if set.
        prioritized_replay: Option<PrioritizedReplayConfig> = None, Section, omit_if "Option::is_none";
        /// Soft Q-learning, if set.
        soft_q: Option<SoftQConfig> = None, Section, omit_if "Option::is_none";
    }
}

settings! {
    /// Prioritised experience replay. Paper: alpha 0.6, beta 0 (no importance correction).
    #[derive(Debug, Clone, PartialEq, Serialize)]
    pub struct PrioritizedReplayConfig {
        /// Priority exponent.
        alpha: f64 = 0.6, Range::Between(0.0, 10.0);
        /// Importance-sampling exponent.
        beta: f64 = 0.0, Range::Probability;
    }
}

settings! {
    /// Soft Q-learning: `V = T log sum exp(Q / T)`, policy `softmax((Q - V) / T)`.
    #[derive(Debug, Clone, PartialEq, Serialize)]
    pub struct SoftQConfig {
        /// Temperature T. Paper: 0.1.
        temperature: f64 = 0.1, SCALE;
    }
}

pub(crate) const ALGORITHM_KINDS: [&str; 3] = ["random", "ppo", "dqn"];

/// Applies the keys of one algorithm mapping onto `config` (a preset first, then overrides).
/// `kind`, `preset` and `label` are read by the caller.
pub(crate) fn apply(config: &mut AlgorithmConfig, map: &mut Map<'_>, ctx: &mut Ctx) {
    match config {
        AlgorithmConfig::Random => {}
        AlgorithmConfig::Ppo(c) => c.apply(map, ctx),
        AlgorithmConfig::Dqn(c) => c.apply(map, ctx),
    }
}

/// A loss coefficient (PPO's ent_coef and vf_coef): SB3's defaults are 0 and 0.5; above 10 one
/// term drowns the others, and 1e308 made the losses NaN from the first update.
pub const COEFFICIENT: Range = Range::Between(0.0, 10.0);
/// The global gradient-norm clip: SB3's 0.5 and 10; beyond 1e6 it clips nothing.
const GRAD_NORM: Range = Range::Between(1e-6, 1e6);
/// Adam's epsilon: 1e-8 (PyTorch) and 1e-5 (SB3's PPO); at 1 Adam is no longer Adam.
const ADAM_EPS: Range = Range::Between(1e-12, 1.0);
/// A scale or temperature of the curiosity rewards and soft Q-learning.
const SCALE: Range = Range::Between(1e-6, 1e6);

/// Checks between fields, after all layers are applied. Problems are reported at `at`.
pub(crate) fn check(config: &AlgorithmConfig, at: &Node<'_>, ctx: &mut Ctx) {
    match config {
        AlgorithmConfig::Random => {}
        AlgorithmConfig::Ppo(c) => {
            if c.batch_size > c.n_steps {
                ctx.problem(
                    at,
                    format!(
                        "batch_size {} is larger than n_steps {}: expected batch_size <= n_steps",
                        c.batch_size, c.n_steps
                    ),
                );
            }
            if c.normalize_advantage && c.batch_size < 2 {
                // SB3 asserts this too: a one-sample minibatch has no standard deviation.
                ctx.problem(at, "batch_size is 1 with normalize_advantage: expected batch_size >= 2 (SB3 #1175)");
            }
            if let Some(cur) = &c.curiosity
                && cur.alpha + cur.beta > 1.0
            {
                ctx.problem(
                    at,
                    format!(
                        "curiosity.alpha + curiosity.beta is {} + {} = {}: expected at most 1 (the extrinsic weight is 1 - alpha - beta)",
                        cur.alpha,
                        cur.beta,
                        cur.alpha + cur.beta
                    ),
                );
            }
        }
        AlgorithmConfig::Dqn(c) => {
            if c.batch_size > c.buffer_size {
                ctx.problem(
                    at,
                    format!("batch_size {} is larger than buffer_size {}: expected batch_size <= buffer_size", c.batch_size, c.buffer_size),
                );
            }
            if c.exploration_final_eps > c.exploration_initial_eps {
                ctx.problem(
                    at,
                    format!(
                        "exploration_final_eps {} exceeds exploration_initial_eps {}: expected epsilon to fall",
                        c.exploration_final_eps, c.exploration_initial_eps
                    ),
                );
            }
        }
    }
}
