//! From an experiment config to what the learner and the actor build: which network the world
//! needs and how the actor chooses DQN's actions.

use crate::{Body, Epsilon, Head, InputScaling, Memory, NetSpec, Selection};
use lifelong_config::algorithm::{ActionSelection, DqnConfig, Exploration, PpoConfig};
use lifelong_config::{AlgorithmConfig, ExperimentConfig};
use lifelong_env::WorldConfig;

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
        memory: match &config.algorithm.config {
            AlgorithmConfig::Ppo(PpoConfig { lstm: Some(l), .. }) => Some(Memory {
                hidden: l.hidden_size as usize,
                sequence_length: l.sequence_length as usize,
            }),
            _ => None,
        },
    }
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
            period: config.first_shift_period().unwrap_or(total_steps.max(1)),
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

    fn selection(yaml: &str) -> Selection {
        let config = load_str(yaml, "t.yaml", "t", &Overrides::default()).unwrap();
        let AlgorithmConfig::Dqn(d) = &config.algorithm.config else {
            panic!("a DQN config")
        };
        dqn_selection(d, &config, config.steps.total_steps)
    }

    #[test]
    fn dqn_acts_as_its_config_says() {
        let world = "world: {kind: jellybean}\nshifts: [{kind: reward_inversion, schedule: {kind: toggle, period: 100000}}]\n";
        // The informed schedule restarts with the period of the shift.
        assert_eq!(
            selection(&format!("{world}algorithm: dqn_informed\n")),
            Selection::EpsilonGreedy {
                epsilon: Epsilon::Informed {
                    period: 100_000,
                    last: 0.05
                },
                learning_starts: 50_000
            }
        );
        // SB3's linear schedule over the first tenth of the run.
        assert_eq!(
            selection(&format!("{world}total_steps: 1000\nalgorithm: dqn\n")),
            Selection::EpsilonGreedy {
                epsilon: Epsilon::Linear {
                    initial: 1.0,
                    last: 0.05,
                    fraction: 0.1,
                    total_steps: 1000
                },
                learning_starts: 50_000
            }
        );
        // Soft Q-learning samples from softmax(Q / T) with its temperature.
        assert_eq!(
            selection(&format!("{world}algorithm: soft_q\n")),
            Selection::Softmax {
                temperature: 0.1,
                learning_starts: 50_000
            }
        );
    }
}
