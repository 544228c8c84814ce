# DQN with a 1e5 buffer and informed epsilon (the left panel of the paper's buffer ablation).
kind: dqn
buffer_size: 1e5
exploration: informed
