//! Algorithm configs with Stable-Baselines3's names and defaults (docs/paper_setup.md
//! sections 3 and 4).
//!
//! Each `Default` holds the values of SB3 0.10 (the reference implementation's version), citing
//! the SB3 file they come from. Presets in `launch_configs/algorithms/` only state what differs.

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

/// PPO. Defaults: `stable_baselines3/ppo/ppo.py` (SB3 0.10), Adam eps from
/// `common/policies.py` (`optimizer_kwargs` eps 1e-5 for PPO).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PpoConfig {
    /// Adam step size. SB3: 3e-4.
    pub learning_rate: f64,
    /// Steps per rollout. SB3: 2048.
    pub n_steps: u64,
    /// Minibatch size. SB3: 64.
    pub batch_size: u64,
    /// Passes over each rollout. SB3: 10.
    pub n_epochs: u64,
    /// Discount. SB3: 0.99.
    pub gamma: f64,
    /// GAE lambda. SB3: 0.95.
    pub gae_lambda: f64,
    /// Surrogate clipping. SB3: 0.2.
    pub clip_range: f64,
    /// Advantages normalised per minibatch. SB3: true.
    pub normalize_advantage: bool,
    /// Entropy bonus. SB3: 0.0 (the paper's PPO+ME: 0.01).
    pub ent_coef: f64,
    /// Value loss weight. SB3: 0.5.
    pub vf_coef: f64,
    /// Global gradient norm clip. SB3: 0.5.
    pub max_grad_norm: f64,
    /// Adam epsilon. SB3's PPO: 1e-5.
    pub adam_eps: f64,
    /// Trains the CNN's first layer as the reference's inputs divided by N would train it, with
    /// the inputs left as they are: its initial weights and learning rate divided by N, its Adam
    /// epsilon multiplied by N, and its gradient counted divided by N in the global-norm clip
    /// (the algebra of `W (x / N) = (W / N) x`, docs/fidelity.md). 1: off. JellyBean's CNN only.
    #[serde(skip_serializing_if = "is_one")]
    pub first_layer_divisor: u64,
    /// An LSTM after the feature extractor (PPO-LSTM), if set.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lstm: Option<LstmConfig>,
    /// Intrinsic rewards (Reactive Exploration), if set.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub curiosity: Option<CuriosityConfig>,
}

impl Default for PpoConfig {
    fn default() -> Self {
        PpoConfig {
            learning_rate: 3e-4,
            n_steps: 2048,
            batch_size: 64,
            n_epochs: 10,
            gamma: 0.99,
            gae_lambda: 0.95,
            clip_range: 0.2,
            normalize_advantage: true,
            ent_coef: 0.0,
            vf_coef: 0.5,
            max_grad_norm: 0.5,
            adam_eps: 1e-5,
            first_layer_divisor: 1,
            lstm: None,
            curiosity: None,
        }
    }
}

/// PPO-LSTM: an LSTM between the CNN and the heads. Defaults: sb3-contrib's RecurrentPPO hidden
/// size 256; the paper trains on sequence chunks of 8 with the state reset per chunk.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LstmConfig {
    /// LSTM hidden units. sb3-contrib: 256.
    pub hidden_size: u64,
    /// Steps per training sequence. Paper: 8.
    pub sequence_length: u64,
}

impl Default for LstmConfig {
    fn default() -> Self {
        LstmConfig {
            hidden_size: 256,
            sequence_length: 8,
        }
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

impl Minibatches {
    fn is_default(&self) -> bool {
        *self == Minibatches::Shuffled
    }
}

/// Reactive Exploration: `r = alpha * r_s + beta * r_r + (1 - alpha - beta) * r_e`
/// (docs/paper_setup.md section 4). Defaults: the paper's JellyBean observation-shift preset.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CuriosityConfig {
    /// The model behind r_s. Paper: icm.
    pub method: CuriosityMethod,
    /// Weight of the state-model reward r_s. Paper (JellyBean): 0.85.
    pub alpha: f64,
    /// Weight of the reward-model reward r_r; 0 trains no reward model. Paper (JellyBean): 0.
    pub beta: f64,
    /// r_s = scale_s / 2 * error^2. Paper (JellyBean): 0.01, CartPole 1.0.
    pub scale_s: f64,
    /// r_r = scale_r / 2 * error^2. Paper (CartPole): 0.2.
    pub scale_r: f64,
    /// Weight of the ICM forward loss; the inverse loss gets 1 minus it. Paper: 0.2.
    pub forward_loss_weight: f64,
    /// Normalise intrinsic and extrinsic rewards by running statistics (beyond the paper).
    pub auto_balance: bool,
    /// Passes of the curiosity models over each rollout, in PPO's minibatches; `None` takes
    /// PPO's `n_epochs` (10), as the reference trains them inside PPO's minibatch loop. The paper
    /// notes the models may train on their own timescale: fewer passes cost less wall time.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub epochs: Option<u64>,
    /// How the minibatches are drawn. Paper: shuffled.
    #[serde(skip_serializing_if = "Minibatches::is_default")]
    pub minibatches: Minibatches,
}

impl Default for CuriosityConfig {
    fn default() -> Self {
        CuriosityConfig {
            method: CuriosityMethod::Icm,
            alpha: 0.85,
            beta: 0.0,
            scale_s: 0.01,
            scale_r: 1.0,
            forward_loss_weight: 0.2,
            auto_balance: false,
            epochs: None,
            minibatches: Minibatches::Shuffled,
        }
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

/// How DQN picks actions from Q-values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ActionSelection {
    /// Epsilon-greedy (SB3).
    EpsilonGreedy,
    /// Sampled from softmax(Q) (the paper's DQN-stochastic).
    Softmax,
}

/// DQN. Defaults: `stable_baselines3/dqn/dqn.py` (SB3 0.10; PyTorch's Adam eps 1e-8).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DqnConfig {
    /// Adam step size. SB3: 1e-4.
    pub learning_rate: f64,
    /// Replay capacity in transitions. SB3: 1e6.
    pub buffer_size: u64,
    /// Steps before learning starts. SB3 0.10: 5e4.
    pub learning_starts: u64,
    /// Minibatch size. SB3: 32.
    pub batch_size: u64,
    /// Target update coefficient (1 = hard copy). SB3: 1.0.
    pub tau: f64,
    /// Discount. SB3: 0.99.
    pub gamma: f64,
    /// Environment steps between updates. SB3: 4.
    pub train_freq: u64,
    /// Gradient steps per update. SB3: 1.
    pub gradient_steps: u64,
    /// Steps between target network updates. SB3: 1e4.
    pub target_update_interval: u64,
    /// Fraction of all steps over which epsilon falls. SB3: 0.1.
    pub exploration_fraction: f64,
    /// SB3: 1.0.
    pub exploration_initial_eps: f64,
    /// SB3: 0.05.
    pub exploration_final_eps: f64,
    /// Global gradient norm clip. SB3: 10.
    pub max_grad_norm: f64,
    /// Adam epsilon. PyTorch: 1e-8.
    pub adam_eps: f64,
    /// Epsilon schedule.
    pub exploration: Exploration,
    /// Action choice from Q-values.
    pub action_selection: ActionSelection,
    /// Prioritised replay, if set.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub prioritized_replay: Option<PrioritizedReplayConfig>,
    /// Soft Q-learning, if set.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub soft_q: Option<SoftQConfig>,
}

impl Default for DqnConfig {
    fn default() -> Self {
        DqnConfig {
            learning_rate: 1e-4,
            buffer_size: 1_000_000,
            learning_starts: 50_000,
            batch_size: 32,
            tau: 1.0,
            gamma: 0.99,
            train_freq: 4,
            gradient_steps: 1,
            target_update_interval: 10_000,
            exploration_fraction: 0.1,
            exploration_initial_eps: 1.0,
            exploration_final_eps: 0.05,
            max_grad_norm: 10.0,
            adam_eps: 1e-8,
            exploration: Exploration::Linear,
            action_selection: ActionSelection::EpsilonGreedy,
            prioritized_replay: None,
            soft_q: None,
        }
    }
}

/// Prioritised experience replay. Paper: alpha 0.6, beta 0 (no importance correction).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PrioritizedReplayConfig {
    /// Priority exponent.
    pub alpha: f64,
    /// Importance-sampling exponent.
    pub beta: f64,
}

impl Default for PrioritizedReplayConfig {
    fn default() -> Self {
        PrioritizedReplayConfig {
            alpha: 0.6,
            beta: 0.0,
        }
    }
}

/// Soft Q-learning: `V = T log sum exp(Q / T)`, policy `softmax((Q - V) / T)`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SoftQConfig {
    /// Temperature T. Paper: 0.1.
    pub temperature: f64,
}

impl Default for SoftQConfig {
    fn default() -> Self {
        SoftQConfig { temperature: 0.1 }
    }
}

pub(crate) const ALGORITHM_KINDS: [&str; 3] = ["random", "ppo", "dqn"];

/// Applies the keys of one algorithm mapping onto `config` (a preset first, then overrides).
/// `kind`, `preset` and `label` are read by the caller.
pub(crate) fn apply(config: &mut AlgorithmConfig, map: &mut Map<'_>, ctx: &mut Ctx) {
    match config {
        AlgorithmConfig::Random => {}
        AlgorithmConfig::Ppo(c) => apply_ppo(c, map, ctx),
        AlgorithmConfig::Dqn(c) => apply_dqn(c, map, ctx),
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

fn apply_ppo(c: &mut PpoConfig, m: &mut Map<'_>, ctx: &mut Ctx) {
    m.f64_into(
        ctx,
        "learning_rate",
        &mut c.learning_rate,
        Range::UnitOpenClosed,
    );
    m.u64_into(ctx, "n_steps", &mut c.n_steps, 2);
    m.u64_into(ctx, "batch_size", &mut c.batch_size, 1);
    m.u64_into(ctx, "n_epochs", &mut c.n_epochs, 1);
    m.f64_into(ctx, "gamma", &mut c.gamma, Range::UnitOpenClosed);
    m.f64_into(ctx, "gae_lambda", &mut c.gae_lambda, Range::Probability);
    m.bool_into(ctx, "normalize_advantage", &mut c.normalize_advantage);
    m.f64_into(
        ctx,
        "clip_range",
        &mut c.clip_range,
        Range::Between(1e-6, 10.0),
    );
    m.f64_into(ctx, "ent_coef", &mut c.ent_coef, COEFFICIENT);
    m.f64_into(ctx, "vf_coef", &mut c.vf_coef, COEFFICIENT);
    m.f64_into(ctx, "max_grad_norm", &mut c.max_grad_norm, GRAD_NORM);
    m.f64_into(ctx, "adam_eps", &mut c.adam_eps, ADAM_EPS);
    if let Some(node) = m.take("first_layer_divisor")
        && let Some(d) = node.u64(ctx)
    {
        match d {
            1..=MAX_FIRST_LAYER_DIVISOR => c.first_layer_divisor = d,
            _ => ctx.problem(
                &node,
                format!("found {d}: expected a whole number from 1 to {MAX_FIRST_LAYER_DIVISOR}"),
            ),
        }
    }
    if let Some(node) = m.take("lstm") {
        c.lstm = optional_section(&node, ctx, c.lstm.take(), |l, m, ctx| {
            m.u64_into(ctx, "hidden_size", &mut l.hidden_size, 1);
            m.u64_into(ctx, "sequence_length", &mut l.sequence_length, 1);
        });
    }
    if let Some(node) = m.take("curiosity") {
        c.curiosity = optional_section(&node, ctx, c.curiosity.take(), apply_curiosity);
    }
}

fn apply_curiosity(c: &mut CuriosityConfig, m: &mut Map<'_>, ctx: &mut Ctx) {
    use CuriosityMethod::*;
    m.choice_into(
        ctx,
        "method",
        &mut c.method,
        &[
            ("icm", Icm),
            ("rnd", Rnd),
            ("ride", Ride),
            ("noveld", Noveld),
        ],
    );
    m.f64_into(ctx, "alpha", &mut c.alpha, Range::Probability);
    m.f64_into(ctx, "beta", &mut c.beta, Range::Probability);
    m.f64_into(ctx, "scale_s", &mut c.scale_s, SCALE);
    m.f64_into(ctx, "scale_r", &mut c.scale_r, SCALE);
    m.f64_into(
        ctx,
        "forward_loss_weight",
        &mut c.forward_loss_weight,
        Range::Probability,
    );
    m.bool_into(ctx, "auto_balance", &mut c.auto_balance);
    m.choice_into(
        ctx,
        "minibatches",
        &mut c.minibatches,
        &[
            ("shuffled", Minibatches::Shuffled),
            ("consecutive", Minibatches::Consecutive),
            ("reference_pairs", Minibatches::ReferencePairs),
        ],
    );
    if let Some(node) = m.take("epochs")
        && let Some(v) = node.u64(ctx)
    {
        if v >= 1 {
            c.epochs = Some(v);
        } else {
            ctx.problem(&node, format!("found {v}: expected a whole number >= 1"));
        }
    }
}

fn apply_dqn(c: &mut DqnConfig, m: &mut Map<'_>, ctx: &mut Ctx) {
    m.f64_into(
        ctx,
        "learning_rate",
        &mut c.learning_rate,
        Range::UnitOpenClosed,
    );
    m.u64_into(ctx, "buffer_size", &mut c.buffer_size, 1);
    m.u64_into(ctx, "learning_starts", &mut c.learning_starts, 0);
    m.u64_into(ctx, "batch_size", &mut c.batch_size, 1);
    m.f64_into(ctx, "tau", &mut c.tau, Range::UnitOpenClosed);
    m.f64_into(ctx, "gamma", &mut c.gamma, Range::UnitOpenClosed);
    m.u64_into(ctx, "train_freq", &mut c.train_freq, 1);
    m.u64_into(ctx, "gradient_steps", &mut c.gradient_steps, 1);
    m.u64_into(
        ctx,
        "target_update_interval",
        &mut c.target_update_interval,
        1,
    );
    m.f64_into(
        ctx,
        "exploration_fraction",
        &mut c.exploration_fraction,
        Range::Probability,
    );
    m.f64_into(
        ctx,
        "exploration_initial_eps",
        &mut c.exploration_initial_eps,
        Range::Probability,
    );
    m.f64_into(
        ctx,
        "exploration_final_eps",
        &mut c.exploration_final_eps,
        Range::Probability,
    );
    m.f64_into(ctx, "max_grad_norm", &mut c.max_grad_norm, GRAD_NORM);
    m.f64_into(ctx, "adam_eps", &mut c.adam_eps, ADAM_EPS);
    m.choice_into(
        ctx,
        "exploration",
        &mut c.exploration,
        &[
            ("linear", Exploration::Linear),
            ("informed", Exploration::Informed),
        ],
    );
    m.choice_into(
        ctx,
        "action_selection",
        &mut c.action_selection,
        &[
            ("epsilon_greedy", ActionSelection::EpsilonGreedy),
            ("softmax", ActionSelection::Softmax),
        ],
    );
    if let Some(node) = m.take("prioritized_replay") {
        c.prioritized_replay =
            optional_section(&node, ctx, c.prioritized_replay.take(), |p, m, ctx| {
                m.f64_into(ctx, "alpha", &mut p.alpha, Range::Between(0.0, 10.0));
                m.f64_into(ctx, "beta", &mut p.beta, Range::Probability);
            });
    }
    if let Some(node) = m.take("soft_q") {
        c.soft_q = optional_section(&node, ctx, c.soft_q.take(), |s, m, ctx| {
            m.f64_into(ctx, "temperature", &mut s.temperature, SCALE);
        });
    }
}

/// An optional nested section: `false` (or null) turns it off, `true` turns it on with defaults,
/// a mapping turns it on and sets fields over what was there.
fn optional_section<T: Default>(
    node: &Node<'_>,
    ctx: &mut Ctx,
    current: Option<T>,
    apply: impl FnOnce(&mut T, &mut Map<'_>, &mut Ctx),
) -> Option<T> {
    if node.is_map() {
        let mut section = current.unwrap_or_default();
        if let Some(mut m) = node.map(ctx) {
            apply(&mut section, &mut m, ctx);
            m.finish(ctx);
        }
        return Some(section);
    }
    if node.describe() == "nothing (null)" {
        return None;
    }
    match node.bool(ctx) {
        Some(true) => Some(current.unwrap_or_default()),
        Some(false) => None,
        None => current,
    }
}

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
