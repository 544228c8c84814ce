# DQN with prioritised replay: alpha 0.6, beta 0 (no importance correction).
kind: dqn
prioritized_replay: true
