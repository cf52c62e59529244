"""gymnasium steps per second with random actions (action_space.sample), resetting as
episodes end: `gym_sps.py ENV_ID STEPS`. Prints `ENV_ID gymnasium STEPS/s`. Fetch ids run
gymnasium-robotics through the reference harness's shim (tests/python/fetch_shim.py)."""
import os
import sys
import time
import warnings

import gymnasium

env_id, steps = sys.argv[1], int(sys.argv[2])
if env_id.startswith("Fetch"):
    warnings.filterwarnings("ignore")
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "..", "tests", "python"))
    import fetch_shim

    fetch_shim.install()
    import gymnasium_robotics

    gymnasium.register_envs(gymnasium_robotics)
env = gymnasium.make(env_id)
env.action_space.seed(0)
env.reset(seed=0)
start = time.perf_counter()
for _ in range(steps):
    _, _, terminated, truncated, _ = env.step(env.action_space.sample())
    if terminated or truncated:
        env.reset()
print(f"{env_id} gymnasium {steps / (time.perf_counter() - start):.0f}")
