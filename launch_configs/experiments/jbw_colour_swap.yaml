description: "Colours are remapped by quadrant on every other 5e5-step interval; the paper's headline experiment."
world:
  kind: jellybean
shifts:
  - kind: colour_swap
    schedule: {kind: toggle, period: 5e5}
algorithm: ppo
seeds: 1..5
total_steps: 2e6
