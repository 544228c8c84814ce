# PPO + RIDE (impact-driven exploration, per-rollout counts).
kind: ppo
curiosity:
  method: ride
