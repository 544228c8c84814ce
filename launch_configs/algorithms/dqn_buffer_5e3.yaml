# DQN buffer-size ablation.
kind: dqn
buffer_size: 5e3
