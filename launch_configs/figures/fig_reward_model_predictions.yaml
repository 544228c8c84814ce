paper: "Figure 11 (fig:reward_model_predictions)"
description: "The reward model predicts the green and red item rewards and flips with each inversion every 5e5 steps (appendix): curiosity.csv and the changepoint figure."
experiments: [jbw_reward_inversion_abrupt_5e5]
algorithms: [ppo_icm_rm]
