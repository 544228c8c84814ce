description: "Colours are swapped once at step 1e6 and stay swapped."
world:
  kind: jellybean
shifts:
  - kind: colour_swap
    schedule: {kind: once, at: 1e6}
algorithm: ppo
seeds: 1..5
total_steps: 2e6
