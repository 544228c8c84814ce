# The paper's best DQN: a small buffer and informed epsilon (prior knowledge of shifts).
kind: dqn
buffer_size: 5e3
exploration: informed
