paper: "Figure 6 (fig:measuring-non-stationarity)"
description: "The reward model's error spikes at every reward inversion, the forward model's at every observation shift: the report's changepoint figures."
experiments: [jbw_reward_inversion_abrupt_5e5, jbw_colour_swap]
algorithms: [ppo_icm_rm]
