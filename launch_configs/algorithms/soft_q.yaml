# Soft Q-learning, temperature 0.1; the reference code uses gamma 0.75 and grad clip 1.0.
kind: dqn
soft_q:
  temperature: 0.1
gamma: 0.75
max_grad_norm: 1.0
