# Reactive Exploration with the reward model, JellyBean: alpha 0.15, beta 0.15.
kind: ppo
curiosity:
  method: icm
  alpha: 0.15
  beta: 0.15
