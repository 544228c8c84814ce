description: "Reward inversion every 1e6 steps stacked on GW-Swap and rotation every 5e5."
world:
  kind: jellybean
shifts:
  - kind: reward_inversion
    schedule: {kind: toggle, period: 1e6}
  - kind: gw_swap
    schedule: {kind: toggle, period: 5e5}
  - kind: rotation
    degrees: 180
    schedule: {kind: toggle, period: 5e5}
algorithm: ppo
seeds: 1..5
total_steps: 2e6
