description: "Rewards of bananas and onions swap sign every 1e5 steps (SPEC section 2)."
world:
  kind: jellybean
shifts:
  - kind: reward_inversion
    schedule: {kind: toggle, period: 1e5}
algorithm: ppo
seeds: 1..5
total_steps: 2e6
