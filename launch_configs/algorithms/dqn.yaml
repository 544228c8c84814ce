# DQN with Stable-Baselines3 0.10's defaults (docs/paper_setup.md section 3.2).
kind: dqn
