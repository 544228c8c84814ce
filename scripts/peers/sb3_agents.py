"""Stable-Baselines3 on CartPole-v1 with the hyperparameters `lifelong bench agents` runs ours
with, timed over `learn` alone; prints one JSON line. Run by `lifelong bench agents --peers`
with the venv of scripts/peers.sh, on the CPU.

    python sb3_agents.py ppo STEPS
    python sb3_agents.py ppo_lstm STEPS
    python sb3_agents.py dqn STEPS LEARNING_STARTS
"""

import json
import os
import resource
import sys
import time

os.environ["CUDA_VISIBLE_DEVICES"] = ""
# One thread, as each of our nodes has. On this 2-core machine torch's two OpenMP threads
# collapse as soon as anything else runs (SB3 PPO CartPole: 37 steps/s with two threads beside a
# campaign run, 612 with one, 2026-12-23).
os.environ["OMP_NUM_THREADS"] = "1"


def main(argv):
    if len(argv) < 2 or argv[0] not in ("ppo", "ppo_lstm", "dqn"):
        sys.exit("usage: sb3_agents.py ppo STEPS | ppo_lstm STEPS | dqn STEPS LEARNING_STARTS")
    algo, steps = argv[0], int(argv[1])
    import gymnasium
    import stable_baselines3
    import torch
    from stable_baselines3 import DQN, PPO

    torch.set_num_threads(1)
    env = gymnasium.make("CartPole-v1")
    if algo == "ppo":
        # SB3's defaults are the paper's (and ours): n_steps 2048, batch 64, 10 epochs, lr 3e-4,
        # separate 64-64 tanh networks for policy and value.
        model = PPO("MlpPolicy", env, seed=1, device="cpu")
    elif algo == "ppo_lstm":
        # sb3-contrib's RecurrentPPO shaped as ours: one LSTM of 256 on the state, shared by
        # actor and critic, SB3 PPO's n_steps and batch size (RecurrentPPO's own are 128 and
        # 128), the 64-64 tanh bodies after it. Its sequences carry stored states (ours reset
        # every 8 steps), so the arithmetic per step is the same and the bookkeeping is its own.
        from sb3_contrib import RecurrentPPO

        model = RecurrentPPO(
            "MlpLstmPolicy",
            env,
            seed=1,
            device="cpu",
            n_steps=2048,
            batch_size=64,
            policy_kwargs=dict(lstm_hidden_size=256, shared_lstm=True, enable_critic_lstm=False),
        )
    else:
        # SB3 2.x waits 100 steps by default (0.10: 50,000); both sides wait the given number.
        starts = int(argv[2])
        model = DQN("MlpPolicy", env, seed=1, device="cpu", learning_starts=starts)
    begin = time.perf_counter()
    model.learn(total_timesteps=steps)
    seconds = time.perf_counter() - begin
    print(
        json.dumps(
            {
                "peer": f"stable-baselines3 {stable_baselines3.__version__}, torch {torch.__version__}",
                "torch_threads": torch.get_num_threads(),
                "steps": steps,
                "seconds": seconds,
                "steps_per_s": steps / seconds,
                "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
            }
        )
    )


if __name__ == "__main__":
    main(sys.argv[1:])
