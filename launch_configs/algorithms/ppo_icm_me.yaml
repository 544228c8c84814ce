# PPO+ICM+ME: Reactive Exploration (ICM, alpha 0.85) with PPO+ME's entropy bonus.
kind: ppo
ent_coef: 0.01
curiosity:
  method: icm
