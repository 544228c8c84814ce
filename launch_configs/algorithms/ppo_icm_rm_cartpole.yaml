# Reactive Exploration with the reward model, CartPole: alpha 0.15, beta 0.15,
# scale_s 1.0, scale_r 0.2 (paper appendix).
kind: ppo
curiosity:
  method: icm
  alpha: 0.15
  beta: 0.15
  scale_s: 1.0
  scale_r: 0.2
