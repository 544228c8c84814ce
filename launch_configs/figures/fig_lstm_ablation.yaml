paper: "Figure 13 (fig:reward-shifts-all-lstm-ablation)"
description: "PPO-LSTM against PPO and DQN on the four reward inversions (appendix): the recurrent agent is much less sample efficient; it recovers after an abrupt shift every 1e6 steps and does poorly on gradual or frequent shifts."
experiments: [jbw_reward_inversion_abrupt_1e6, jbw_reward_inversion_gradual_1e6, jbw_reward_inversion_abrupt_1e5, jbw_reward_inversion_gradual_1e5]
algorithms: [ppo, dqn, ppo_lstm]
