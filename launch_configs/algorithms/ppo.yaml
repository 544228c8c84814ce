# PPO with Stable-Baselines3's defaults (SPEC section 3).
kind: ppo
