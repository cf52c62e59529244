"""Is standing feasible for H1 in h1-stand.toml's action space? Two fixed controllers from the
`home` keyframe, on MuJoCo Menagerie's H1 scene, with the robot file's reset noise (uniform
±0.01 on qpos and qvel), frame skip 10 and health check (pelvis height in [0.6, 1.5] m, its z
axis within 60° of vertical), 1,000 steps at most:

* zero torque: how long the robot stands with no control at all;
* a joint-space PD hold of the keyframe, tau = kp (q_home - q) - kd qdot, at several gains,
  clipped to the robot file's actions (±60 N·m, within each motor's control range) or to the
  motors' own ranges: whether holding the pose keeps it up for a whole episode (a statue on
  H1's feet), and the largest torque it asks for.

usage: h1_feasibility.py MENAGERIE_DIR [EPISODES]     (prints one line per controller)
"""
import sys

import mujoco
import numpy as np

root, episodes = sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else 10
model = mujoco.MjModel.from_xml_path(f"{root}/unitree_h1/scene.xml")
data = mujoco.MjData(model)
home = model.key("home").id
pelvis = model.body("pelvis").id
joints = [model.actuator(u).trnid[0] for u in range(model.nu)]
qadr = np.array([model.jnt_qposadr[j] for j in joints])
vadr = np.array([model.jnt_dofadr[j] for j in joints])
lo = np.maximum(model.actuator_ctrlrange[:, 0], -60.0)
hi = np.minimum(model.actuator_ctrlrange[:, 1], 60.0)


def healthy():
    z = data.xpos[pelvis][2]
    up = data.xmat[pelvis].reshape(3, 3)[2, 2]
    return 0.6 <= z <= 1.5 and 0.5 <= up <= 1.0 and np.all(np.isfinite(data.qpos))


def episode(control, seed):
    rng = np.random.default_rng(seed)
    mujoco.mj_resetDataKeyframe(model, data, home)
    data.qpos[:] += rng.uniform(-0.01, 0.01, model.nq)
    data.qvel[:] += rng.uniform(-0.01, 0.01, model.nv)
    mujoco.mj_forward(model, data)
    q_home = model.key_qpos[home][qadr]
    peak = 0.0
    for step in range(1000):
        tau = control(q_home)
        peak = max(peak, float(np.max(np.abs(tau))))
        data.ctrl[:] = np.clip(tau, lo, hi)
        for _ in range(10):
            mujoco.mj_step(model, data)
        if not healthy():
            return step + 1, peak
    return 1000, peak


def zero(q_home):
    return np.zeros(model.nu)


def clipped(limit):
    global lo, hi
    lo = np.maximum(model.actuator_ctrlrange[:, 0], -limit)
    hi = np.minimum(model.actuator_ctrlrange[:, 1], limit)


def pd(kp, kd):
    return lambda q_home: kp * (q_home - data.qpos[qadr]) - kd * data.qvel[vadr]


cases = [("zero torque", zero, 60.0)]
cases += [(f"PD hold of home (kp {kp:g}, kd {kd:g}), clipped to ±{limit:g} N·m", pd(kp, kd), limit) for kp, kd, limit in
          [(100, 2, 60), (150, 5, 60), (300, 10, 60), (300, 10, 300), (600, 20, 300), (1000, 30, 300)]]
for name, control, limit in cases:
    clipped(limit)
    runs = [episode(control, 100 + k) for k in range(episodes)]
    steps = [s for s, _ in runs]
    whole = sum(s == 1000 for s in steps)
    print(
        f"{name}: {whole} of {episodes} episodes up for 1,000 steps; steps up min {min(steps)} median {int(np.median(steps))} max {max(steps)}; "
        f"largest torque asked {max(p for _, p in runs):.1f} N·m"
    )
