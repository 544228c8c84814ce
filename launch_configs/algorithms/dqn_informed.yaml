# DQN with the informed epsilon schedule: epsilon restarts at each known shift.
kind: dqn
exploration: informed
