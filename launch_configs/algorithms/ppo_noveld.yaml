# PPO + NovelD (per-rollout counts).
kind: ppo
curiosity:
  method: noveld
