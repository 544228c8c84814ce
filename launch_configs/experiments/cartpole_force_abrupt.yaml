description: "The force switches between 20 and 5 every 1e6 steps (paper appendix)."
world:
  kind: cartpole
  force_mag: 20.0
shifts:
  - name: force
    kind: cartpole_params
    force_mag: 5.0
    schedule: {kind: toggle, period: 1e6}
algorithm: ppo
seeds: 1..5
total_steps: 2e6
