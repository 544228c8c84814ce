# PPO + Random Network Distillation as the state model.
kind: ppo
curiosity:
  method: rnd
