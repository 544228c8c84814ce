description: "The force falls from 20 to 5 over 1e6 steps and rises back over the next 1e6 (as the paper describes)."
world:
  kind: cartpole
  force_mag: 20.0
shifts:
  - name: force
    kind: cartpole_params
    force_mag: 5.0
    schedule: {kind: gradual, period: 1e6}
algorithm: ppo
seeds: 1..5
total_steps: 2e6
