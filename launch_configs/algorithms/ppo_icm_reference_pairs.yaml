# PPO + ICM as ppo_icm, but the ICM trained on the reference code's pairs: in each shuffled
# minibatch, a transition's state and action with the *next one in the shuffled order*'s state
# (docs/paper_setup.md section 7 calls it a bug; the paper's results came from it). To test what it changes.
kind: ppo
curiosity:
  method: icm
  minibatches: reference_pairs
