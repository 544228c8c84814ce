# Reactive Exploration on JellyBean observation shifts: PPO + ICM, alpha 0.85, beta 0,
# scale_s 0.01 (the curiosity defaults).
kind: ppo
curiosity:
  method: icm
