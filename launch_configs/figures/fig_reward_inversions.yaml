paper: "Figure 3 (fig:reward-functions)"
description: "PPO adapts to reward inversions, DQN breaks on every one: abrupt and gradual, n = 1e5 and 1e6."
experiments: [jbw_reward_inversion_abrupt_1e6, jbw_reward_inversion_gradual_1e6, jbw_reward_inversion_abrupt_1e5, jbw_reward_inversion_gradual_1e5]
algorithms: [ppo, dqn]
