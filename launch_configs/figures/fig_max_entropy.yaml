paper: "Figure 15 (fig:all-shifts-maxent)"
description: "PPO+ME and PPO+ICM+ME against PPO+ICM and PPO (appendix): the entropy bonus helps on observation shifts only."
experiments: [jbw_rotation, jbw_colour_swap, jbw_reward_inversion_abrupt_1e6, jbw_reward_inversion_gradual_1e6]
algorithms: [ppo, ppo_me, ppo_icm, ppo_icm_me]
