paper: "Figure 4 (fig:dqn_buffer_sizes)"
description: "DQN recovers from abrupt inversions after n = 1e6 only with a small buffer (1e5, 5e3) and the informed epsilon schedule."
experiments: [jbw_reward_inversion_abrupt_1e6]
algorithms: [dqn, dqn_buffer_1e5, dqn_informed_buffer_1e5, dqn_buffer_5e3, dqn_informed_buffer_5e3]
