# PPO-LSTM: an LSTM after the CNN, trained on sequence chunks of 8.
kind: ppo
lstm: true
