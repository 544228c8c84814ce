description: "GW-Swap and a 180-degree rotation together, every other 5e5-step interval."
world:
  kind: jellybean
shifts:
  - kind: gw_swap
    schedule: {kind: toggle, period: 5e5}
  - kind: rotation
    degrees: 180
    schedule: {kind: toggle, period: 5e5}
algorithm: ppo
seeds: 1..5
total_steps: 2e6
