paper: "Figure 16 (fig:reward_cap)"
description: "One colour swap at 1e6 and 4e6 more steps without shifts: PPO+ICM recovers all the way (appendix)."
experiments: [jbw_colour_swap_recover_after]
algorithms: [ppo, ppo_icm]
total_steps: 5e6
