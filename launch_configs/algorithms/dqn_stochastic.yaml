# DQN-stochastic: actions sampled from softmax(Q).
kind: dqn
action_selection: softmax
