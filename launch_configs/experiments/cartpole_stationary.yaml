description: "Lifelong CartPole with gym's default physics, no shifts."
world:
  kind: cartpole
algorithm: ppo
seeds: 1..5
total_steps: 2e6
