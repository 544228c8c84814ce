paper: "Figure 17 (fig:stacking_non-stationarity)"
description: "GW-Swap against GW-Swap stacked with Rotation, every 5e5 steps, with the stationary reference, 8 seeds (appendix): the stack recovers faster."
experiments: [jbw_stationary, jbw_gw_swap, jbw_gw_swap_rotation]
algorithms: [ppo]
seeds: 1..8
