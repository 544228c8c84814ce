paper: "Figure 10 (fig:cartpole_breaking_ppo_curiosity)"
description: "Heavier cart, longer pole and inverted force every other 5e5 steps break PPO; PPO+ICM+RM recovers. The altered dynamics alone are learnable (appendix)."
experiments: [cartpole_inverted_dynamics, cartpole_altered_stationary]
algorithms: [ppo, ppo_icm_rm_cartpole]
