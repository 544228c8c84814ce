description: "JellyBean-Base without shifts, the stationary reference of every JellyBean figure."
world:
  kind: jellybean
algorithm: ppo
seeds: 1..5
total_steps: 2e6
