"""Stable-Baselines3 SAC training throughput on a gymnasium MuJoCo task, for a side-by-side
figure with `gnrel train` (benches/train_sps.sh). Default SB3 SAC (MLP 256x256 actor and
critics, batch 256, one gradient step per environment step); prints env steps/s measured over
the steps after learning starts.

usage: sb3_sps.py ENV_ID STEPS LEARNING_STARTS THREADS [GO1_SCENE_XML]

ENV_ID `Go1` is MuJoCo Menagerie's Unitree Go1 as gymnasium's tutorial "Load custom quadruped
robot environments" loads it (Ant-v5 with xml_file = GO1_SCENE_XML and the tutorial's arguments:
examples/robots/menagerie/go1.toml is step for step equal to it, tests/tests/suite/parity.rs).
With STEPS beyond the clock, `--return` also prints the deterministic return of 5 episodes after
training (the same budget as `gnrel train --steps STEPS`).
"""
import sys
import time

import gymnasium as gym
import torch
from stable_baselines3 import SAC
from stable_baselines3.common.callbacks import BaseCallback

args = [a for a in sys.argv[1:] if a != "--return"]
env_id, steps, starts, threads = args[0], int(args[1]), int(args[2]), int(args[3])
torch.set_num_threads(threads)

GO1_TUTORIAL = dict(
    forward_reward_weight=1.0,
    ctrl_cost_weight=0.05,
    contact_cost_weight=5e-4,
    healthy_reward=1.0,
    main_body=1,
    healthy_z_range=(0.195, 0.75),
    include_cfrc_ext_in_observation=True,
    exclude_current_positions_from_observation=False,
    reset_noise_scale=0.1,
    frame_skip=25,
    max_episode_steps=1000,
)


def make():
    if env_id == "Go1":
        return gym.make("Ant-v5", xml_file=args[4], **GO1_TUTORIAL)
    return gym.make(env_id)


class Clock(BaseCallback):
    def __init__(self):
        super().__init__()
        self.t0 = None

    def _on_step(self):
        if self.num_timesteps == starts:
            self.t0 = time.perf_counter()
        return True


clock = Clock()
model = SAC("MlpPolicy", make(), learning_starts=starts, seed=1, device="cpu", verbose=0)
model.learn(total_timesteps=steps, callback=clock)
dt = time.perf_counter() - clock.t0
print(f"SB3 {env_id}: {(steps - starts) / dt:.1f} env steps/s with updates ({threads} threads)")
if "--return" in sys.argv:
    env, returns = make(), []
    for k in range(5):
        obs, _ = env.reset(seed=100 + k)
        done, total = False, 0.0
        while not done:
            obs, r, terminated, truncated, _ = env.step(model.predict(obs, deterministic=True)[0])
            total, done = total + float(r), terminated or truncated
        returns.append(total)
    mean = sum(returns) / len(returns)
    print(f"SB3 {env_id}: return after {steps} steps {mean:.1f} over 5 episodes (seeds 100-104): {', '.join(f'{r:.1f}' for r in returns)}")
