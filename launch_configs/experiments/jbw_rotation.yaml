description: "The view is rotated by 180 degrees on every other 5e5-step interval, as the reference code does (the paper text says 90)."
world:
  kind: jellybean
shifts:
  - kind: rotation
    degrees: 180
    schedule: {kind: toggle, period: 5e5}
algorithm: ppo
seeds: 1..5
total_steps: 2e6
