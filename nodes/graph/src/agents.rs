//! From an experiment config to the learner's algorithm and the actor's way of acting: which
//! network the world needs, which selection rule the algorithm uses, and what is not built yet.

use lifelong_config::algorithm::{ActionSelection, CuriosityConfig, DqnConfig, Exploration};
use lifelong_config::{AlgorithmConfig, ExperimentConfig};
use lifelong_env::WorldConfig;
use lifelong_learner::{Body, Epsilon, Head, InputScaling, NetSpec, Selection};
use lifelong_shift::Schedule;

/// The network a world and algorithm need.
pub fn net_for(config: &ExperimentConfig) -> NetSpec {
    let head = match config.algorithm.config {
        AlgorithmConfig::Dqn(_) => Head::Q,
        _ => Head::ActorCritic,
    };
    let body = match &config.world {
        WorldConfig::JellyBean(w) => Body::Cnn {
            side: w.view_side(),
        },
        WorldConfig::CartPole(_) => Body::Mlp {
            obs_len: config.world.obs_len(),
        },
    };
    // SB3 divides image observation spaces by 255; the reference declares JellyBean's vision
    // as one (lifelong_config::fidelity). CartPole's state is no image.
    let input_scaling = match (body, config.fidelity.effective_vision_divisor()) {
        (Body::Cnn { .. }, d) if d != 1 => InputScaling::DividedBy(d),
        _ => InputScaling::AsIs,
    };
    NetSpec {
        body,
        head,
        n_actions: config.world.n_actions(),
        input_scaling,
    }
}

/// Why this config cannot run yet, if it cannot: the parts of the paper that land in later
/// issues are refused by name rather than silently replaced by something else.
pub fn unsupported(config: &ExperimentConfig) -> Option<String> {
    let label = &config.algorithm.label;
    match &config.algorithm.config {
        AlgorithmConfig::Random => None,
        AlgorithmConfig::Ppo(p) if p.lstm.is_some() => Some(format!(
            "algorithm {label}: PPO-LSTM is not implemented yet; PPO without the LSTM runs (--algo ppo)"
        )),
        AlgorithmConfig::Ppo(_) => None,
        AlgorithmConfig::Dqn(_) => None,
    }
}

/// The curiosity settings of a PPO run with Reactive Exploration, and its PPO settings (the
/// curiosity models train on PPO's schedule).
pub fn curiosity(
    config: &ExperimentConfig,
) -> Option<(&CuriosityConfig, &lifelong_config::algorithm::PpoConfig)> {
    match &config.algorithm.config {
        AlgorithmConfig::Ppo(p) => p.curiosity.as_ref().map(|c| (c, p)),
        _ => None,
    }
}

/// The curiosity models of a run with Reactive Exploration, fresh, drawn from the run's seed.
pub fn reactive(config: &ExperimentConfig, seed: u64) -> Option<lifelong_curiosity::Reactive> {
    let (c, p) = curiosity(config)?;
    Some(lifelong_curiosity::Reactive::new(
        c.clone(),
        lifelong_curiosity::models::Input::for_world(&config.world),
        config.world.n_actions(),
        c.epochs.unwrap_or(p.n_epochs),
        p.batch_size as usize,
        lifelong_env::rng::mix64(seed ^ 0xC021_0517),
    ))
}

/// The period of the first periodic shift (what the informed epsilon restarts with).
pub fn shift_period(config: &ExperimentConfig) -> Option<u64> {
    config.shifts.iter().find_map(|s| match s.schedule {
        Schedule::Toggle { period } | Schedule::Gradual { period } => Some(period),
        _ => None,
    })
}

/// How the actor chooses DQN's actions.
pub fn dqn_selection(d: &DqnConfig, config: &ExperimentConfig, total_steps: u64) -> Selection {
    let epsilon = match d.exploration {
        Exploration::Linear => Epsilon::Linear {
            initial: d.exploration_initial_eps,
            last: d.exploration_final_eps,
            fraction: d.exploration_fraction,
            total_steps,
        },
        Exploration::Informed => Epsilon::Informed {
            // The config refuses informed exploration without a periodic shift.
            period: shift_period(config).unwrap_or(total_steps.max(1)),
            last: d.exploration_final_eps,
        },
    };
    match (d.soft_q.as_ref(), d.action_selection) {
        (Some(soft), _) => Selection::Softmax {
            temperature: soft.temperature,
            learning_starts: d.learning_starts,
        },
        (None, ActionSelection::Softmax) => Selection::Softmax {
            temperature: 1.0,
            learning_starts: d.learning_starts,
        },
        (None, ActionSelection::EpsilonGreedy) => Selection::EpsilonGreedy {
            epsilon,
            learning_starts: d.learning_starts,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use lifelong_config::{Fidelity, Overrides, load_str};

    fn net(world: &str, fidelity: Fidelity) -> NetSpec {
        let text = format!("world: {{kind: {world}}}\nalgorithm: ppo_icm\n");
        let o = Overrides {
            fidelity: Some(fidelity),
            ..Default::default()
        };
        net_for(&load_str(&text, "t.yaml", "t", &o).unwrap())
    }

    #[test]
    fn only_jellybeans_vision_is_scaled_and_only_with_the_quirk() {
        assert_eq!(
            net("jellybean", Fidelity::REFERENCE).input_scaling,
            InputScaling::DividedBy(255)
        );
        assert_eq!(
            net("jellybean", Fidelity::CORRECTED).input_scaling,
            InputScaling::AsIs
        );
        // CartPole's state is a vector, not an image space: SB3 leaves it as it is.
        assert_eq!(
            net("cartpole", Fidelity::REFERENCE).input_scaling,
            InputScaling::AsIs
        );
        // A dose of the scaling: the divisor as given; 255 is the quirk.
        let dose = |flag: &str| Fidelity::parse_flag(flag).unwrap();
        assert_eq!(
            net("jellybean", dose("vision_divisor=16")).input_scaling,
            InputScaling::DividedBy(16)
        );
        assert_eq!(
            net("jellybean", dose("vision_divisor=255")),
            net("jellybean", dose("vision_scaled_by_255"))
        );
        assert_eq!(
            net("cartpole", dose("vision_divisor=16")).input_scaling,
            InputScaling::AsIs
        );
    }
}
