//! The presets of `launch_configs/`, compiled in so that `lifelong` finds them from anywhere.
//! The test `presets_match_the_directory` keeps these lists and the directory in step.

macro_rules! presets {
    ($dir:literal: $($name:literal),* $(,)?) => {
        &[$(($name, include_str!(concat!("../../../launch_configs/", $dir, "/", $name, ".yaml")))),*]
    };
}

/// Algorithm presets: (name, YAML text).
pub const ALGORITHMS: &[(&str, &str)] = presets!("algorithms":
    "dqn",
    "dqn_buffer_1e3",
    "dqn_buffer_1e4",
    "dqn_buffer_1e5",
    "dqn_buffer_5e3",
    "dqn_informed",
    "dqn_informed_buffer_1e5",
    "dqn_informed_buffer_5e3",
    "dqn_per",
    "dqn_stochastic",
    "ppo",
    "ppo_icm",
    "ppo_icm_a05",
    "ppo_icm_a09",
    "ppo_icm_a095",
    "ppo_icm_me",
    "ppo_icm_reference_pairs",
    "ppo_icm_rm",
    "ppo_icm_rm_cartpole",
    "ppo_lstm",
    "ppo_me",
    "ppo_noveld",
    "ppo_ride",
    "ppo_rnd",
    "random",
    "soft_q",
);

/// Experiment presets: (name, YAML text).
pub const EXPERIMENTS: &[(&str, &str)] = presets!("experiments":
    "cartpole_altered_stationary",
    "cartpole_force_abrupt",
    "cartpole_force_gradual",
    "cartpole_force_sawtooth",
    "cartpole_inverted_dynamics",
    "cartpole_stationary",
    "jbw_colour_swap",
    "jbw_colour_swap_recover_after",
    "jbw_gw_swap",
    "jbw_gw_swap_rotation",
    "jbw_reward_inversion_abrupt_1e5",
    "jbw_reward_inversion_abrupt_1e6",
    "jbw_reward_inversion_abrupt_5e5",
    "jbw_reward_inversion_gradual_1e5",
    "jbw_reward_inversion_gradual_1e6",
    "jbw_reward_inversion_gradual_5e5",
    "jbw_reward_inversion_gw_swap_rotation",
    "jbw_rotation",
    "jbw_stationary",
);

/// Figure presets (one figure of the paper as a sweep): (name, YAML text).
pub const FIGURES: &[(&str, &str)] = presets!("figures":
    "fig_alpha_sweep",
    "fig_cartpole_breaking_ppo",
    "fig_cartpole_ppo_dqn",
    "fig_changepoints",
    "fig_dqn_buffer_observation_shifts",
    "fig_dqn_buffer_sizes",
    "fig_lstm_ablation",
    "fig_max_entropy",
    "fig_observation_shifts",
    "fig_other_exploration",
    "fig_per_soft_q",
    "fig_reward_cap",
    "fig_reward_inversions",
    "fig_reward_inversions_icm",
    "fig_reward_model_predictions",
    "fig_stacking_observation",
    "fig_stacking_reward",
);

/// The text of figure preset `name`.
pub fn figure(name: &str) -> Option<&'static str> {
    FIGURES.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}

/// The text of algorithm preset `name`.
pub fn algorithm(name: &str) -> Option<&'static str> {
    ALGORITHMS.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}

/// The text of experiment preset `name`.
pub fn experiment(name: &str) -> Option<&'static str> {
    EXPERIMENTS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, t)| *t)
}
