# The paper's alpha sweep (SPEC section 4): PPO + ICM with alpha 0.9 (ppo_icm is 0.85).
kind: ppo
curiosity:
  method: icm
  alpha: 0.9
