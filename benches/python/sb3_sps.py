"""Stable-Baselines3 SAC training throughput on a gymnasium MuJoCo task, for a side-by-side
figure with `gnrel train` (benches/train_sps.sh). Default SB3 SAC (MLP 256x256 actor and
critics, batch 256, one gradient step per environment step); prints env steps/s measured over
the steps after learning starts.

usage: sb3_sps.py ENV_ID STEPS LEARNING_STARTS THREADS
"""
import sys
import time

import gymnasium as gym
import torch
from stable_baselines3 import SAC
from stable_baselines3.common.callbacks import BaseCallback

env_id, steps, starts, threads = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
torch.set_num_threads(threads)


class Clock(BaseCallback):
    def __init__(self):
        super().__init__()
        self.t0 = None

    def _on_step(self):
        if self.num_timesteps == starts:
            self.t0 = time.perf_counter()
        return True


clock = Clock()
model = SAC("MlpPolicy", gym.make(env_id), learning_starts=starts, seed=1, device="cpu", verbose=0)
model.learn(total_timesteps=steps, callback=clock)
dt = time.perf_counter() - clock.t0
print(f"SB3 {env_id}: {(steps - starts) / dt:.1f} env steps/s with updates ({threads} threads)")
