description: "The altered dynamics of cartpole_inverted_dynamics without shifts: the stationary reference that shows they are learnable."
world:
  kind: cartpole
  cart_mass: 2.0
  pole_half_length: 1.0
  force_mag: -10.0
algorithm: ppo
seeds: 1..5
total_steps: 2e6
