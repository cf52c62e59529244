"""Replay given start states and actions in gymnasium; print what gymnasium returns.

stdin:  {"env": "HalfCheetah-v5", "kwargs": {...}, "episodes": [{"qpos": [...], "qvel": [...], "actions": [[...], ...]}]}
stdout: {"episodes": [{"obs0": [...], "steps": [{"obs", "reward", "terms", "terminated", "truncated"}]}]}

Each episode is gymnasium.make(env, **kwargs) (kwargs optional: e.g. Ant-v5 with xml_file set to
another robot, gymnasium's "Load custom quadruped robot environments") -> reset(seed=0) -> unwrapped.set_state(qpos, qvel), then
one env.step per action (stepping on after termination, to compare the dynamics further).
"""
import json
import sys
import warnings

import gymnasium
import numpy as np

warnings.filterwarnings("ignore")
req = json.load(sys.stdin)
kwargs = req.get("kwargs", {})
if "healthy_z_range" in kwargs:
    kwargs["healthy_z_range"] = tuple(kwargs["healthy_z_range"])
env = gymnasium.make(req["env"], **kwargs)
out = []
for ep in req["episodes"]:
    env.reset(seed=0)
    env.unwrapped.set_state(np.array(ep["qpos"], dtype=np.float64), np.array(ep["qvel"], dtype=np.float64))
    steps = []
    for a in ep["actions"]:
        obs, reward, terminated, truncated, info = env.step(np.array(a, dtype=np.float64))
        terms = {k: float(v) for k, v in info.items() if k.startswith("reward_")}
        steps.append({"obs": obs.tolist(), "reward": float(reward), "terms": terms,
                      "terminated": bool(terminated), "truncated": bool(truncated),
                      "qpos": env.unwrapped.data.qpos.tolist()})
    out.append({"obs0": env.unwrapped._get_obs().tolist() if not steps else None, "steps": steps})
json.dump({"episodes": out}, sys.stdout)
