paper: "Figure 8 (fig:all-shifts-sql-ablation)"
description: "DQN+PER and soft Q-learning against PPO and DQN on observation shifts and reward inversions (appendix)."
experiments: [jbw_rotation, jbw_colour_swap, jbw_reward_inversion_abrupt_1e6, jbw_reward_inversion_gradual_1e6, jbw_reward_inversion_abrupt_1e5, jbw_reward_inversion_gradual_1e5]
algorithms: [ppo, dqn, dqn_per, soft_q]
