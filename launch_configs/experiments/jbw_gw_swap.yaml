description: "Empty and green cells swap colours on every other 5e5-step interval."
world:
  kind: jellybean
shifts:
  - kind: gw_swap
    schedule: {kind: toggle, period: 5e5}
algorithm: ppo
seeds: 1..5
total_steps: 2e6
