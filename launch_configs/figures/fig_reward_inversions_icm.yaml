paper: "Figure 12 (fig:reward-shifts-all-bestalpha)"
description: "PPO+ICM (alpha 0.85) against PPO and DQN under reward inversions (appendix): a gain on abrupt inversions, none on gradual ones."
experiments: [jbw_reward_inversion_abrupt_1e6, jbw_reward_inversion_gradual_1e6, jbw_reward_inversion_abrupt_1e5, jbw_reward_inversion_gradual_1e5]
algorithms: [ppo, dqn, ppo_icm]
