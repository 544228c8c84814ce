paper: "Figure 19 (fig:curiosity-results)"
description: "Colour-Swap with PPO+ICM at alpha 0.5, 0.85, 0.9 and 0.95, and PPO (appendix): 0.5 does nothing, 0.85 to 0.95 recover alike."
experiments: [jbw_colour_swap]
algorithms: [ppo, ppo_icm_a05, ppo_icm, ppo_icm_a09, ppo_icm_a095]
