description: "Every other 5e5-step interval the cart weighs 2 kg, the pole is twice as long and the force is inverted; the shift that breaks PPO."
world:
  kind: cartpole
shifts:
  - name: inverted_dynamics
    kind: cartpole_params
    cart_mass: 2.0
    pole_half_length: 1.0
    force_mag: -10.0
    schedule: {kind: toggle, period: 5e5}
algorithm: ppo
seeds: 1..5
total_steps: 2e6
