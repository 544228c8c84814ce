# PPO with Stable-Baselines3's defaults (docs/paper_setup.md section 3.1).
kind: ppo
