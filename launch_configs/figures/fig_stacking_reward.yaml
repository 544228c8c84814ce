paper: "Figure 18 (fig:stacking_non-stationarity2)"
description: "Abrupt reward inversion every 1e6 alone and stacked on GW-Swap+Rotation, 8 seeds (appendix)."
experiments: [jbw_reward_inversion_abrupt_1e6, jbw_reward_inversion_gw_swap_rotation]
algorithms: [ppo]
seeds: 1..8
