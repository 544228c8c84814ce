paper: "Figure 7 (fig:non-stationary_dynamics-dqn-buffer-size-ablation)"
description: "DQN's buffer size under Rotation and Colour-Swap (appendix): 1e3 to 1e6."
experiments: [jbw_colour_swap, jbw_rotation]
algorithms: [dqn, dqn_buffer_1e5, dqn_buffer_1e4, dqn_buffer_5e3, dqn_buffer_1e3]
