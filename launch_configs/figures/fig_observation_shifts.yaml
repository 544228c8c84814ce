paper: "Figure 5 (fig:non-stationary_dynamics)"
description: "Rotation and Colour-Swap every 5e5 steps: PPO collapses after the first colour swap, PPO+ICM recovers (the headline, p = 3.44e-12 and 4.44e-9)."
experiments: [jbw_colour_swap, jbw_rotation]
algorithms: [ppo, ppo_icm]
