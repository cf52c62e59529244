"""Replay given start states, goals and actions in gymnasium-robotics' FetchReach-v4.

stdin:  {"env": "FetchReach-v4", "episodes": [{"qpos", "qvel", "goal", "actions": [[...], ...]}]}
stdout: {"shim_needed": bool, "initial_gripper_xpos": [...], "start": {"qpos", "qvel", "time"},
         "episodes": [{"reset": {...}, "steps": [{"observation", "achieved_goal", "desired_goal",
         "reward", "is_success", "terminated", "truncated"}]}]}

gymnasium.make(env) (through fetch_shim, see there) -> reset(seed=0) -> the state and goal are
set as gymnasium-robotics' own _reset_sim leaves them (mj_resetData, start time, qpos, qvel,
mj_forward; env.goal) -> one env.step per action.
"""
import json
import sys
import warnings

warnings.filterwarnings("ignore")
import fetch_shim  # noqa: E402

needed = fetch_shim.needed()
fetch_shim.install()

import gymnasium  # noqa: E402
import gymnasium_robotics  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

gymnasium.register_envs(gymnasium_robotics)
req = json.load(sys.stdin)
env = gymnasium.make(req["env"])
u = env.unwrapped


def dump(obs):
    return {k: obs[k].tolist() for k in ("observation", "achieved_goal", "desired_goal")}


out = []
for ep in req["episodes"]:
    env.reset(seed=0)
    mujoco.mj_resetData(u.model, u.data)
    u.data.time = u.initial_time
    u.data.qpos[:] = np.array(ep["qpos"], dtype=np.float64)
    u.data.qvel[:] = np.array(ep["qvel"], dtype=np.float64)
    mujoco.mj_forward(u.model, u.data)
    u.goal = np.array(ep["goal"], dtype=np.float64)
    reset = dump(u._get_obs())
    steps = []
    for a in ep["actions"]:
        obs, reward, terminated, truncated, info = env.step(np.array(a, dtype=np.float64))
        steps.append({**dump(obs), "reward": float(reward), "is_success": bool(info["is_success"]),
                      "terminated": bool(terminated), "truncated": bool(truncated)})
    out.append({"reset": reset, "steps": steps})
json.dump({
    "shim_needed": needed,
    "initial_gripper_xpos": u.initial_gripper_xpos.tolist(),
    "start": {"qpos": u.initial_qpos.tolist(), "qvel": u.initial_qvel.tolist(), "time": u.initial_time},
    "episodes": out,
}, sys.stdout)
