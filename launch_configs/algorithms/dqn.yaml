# DQN with Stable-Baselines3 0.10's defaults (SPEC section 3).
kind: dqn
