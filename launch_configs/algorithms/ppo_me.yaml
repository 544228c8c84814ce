# PPO+ME: PPO with an entropy bonus (the paper's maximum-entropy baseline).
kind: ppo
ent_coef: 0.01
