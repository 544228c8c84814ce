paper: "Figure 9 (fig:cartpole_ppo_vs_dqn)"
description: "CartPole force shifts, abrupt, gradual and sawtooth: PPO adapts, DQN does not (appendix)."
experiments: [cartpole_force_abrupt, cartpole_force_gradual, cartpole_force_sawtooth]
algorithms: [ppo, dqn]
