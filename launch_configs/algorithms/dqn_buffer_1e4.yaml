# DQN buffer-size ablation.
kind: dqn
buffer_size: 1e4
