paper: "Figure 14 (fig:state-and-reward-shifts-with-all-exp)"
description: "RND, RIDE and NovelD (alpha 0.85) against PPO on observation shifts and reward inversions (appendix): on par with ICM."
experiments: [jbw_rotation, jbw_colour_swap, jbw_reward_inversion_abrupt_1e6, jbw_reward_inversion_gradual_1e6]
algorithms: [ppo, ppo_rnd, ppo_ride, ppo_noveld]
