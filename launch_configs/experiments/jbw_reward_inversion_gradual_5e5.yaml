description: "Item rewards follow a triangle wave, +1 to -1 over 5e5 steps and back (SPEC section 2)."
world:
  kind: jellybean
shifts:
  - kind: reward_inversion
    schedule: {kind: gradual, period: 5e5}
algorithm: ppo
seeds: 1..5
total_steps: 2e6
