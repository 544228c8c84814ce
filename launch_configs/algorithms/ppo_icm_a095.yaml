# The paper's alpha sweep (docs/paper_setup.md section 4.3): PPO + ICM with alpha 0.95 (ppo_icm is 0.85).
kind: ppo
curiosity:
  method: icm
  alpha: 0.95
