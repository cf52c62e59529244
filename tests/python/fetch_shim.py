"""Make gymnasium-robotics 1.4.2's Fetch environments run with mujoco 3.17 (reference harness only).

gymnasium-robotics' ``mujoco_utils.get/set_joint_qpos/qvel`` test a joint's type with
``joint_type in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE)``. With mujoco 3.17
``model.jnt_type[i]`` is a numpy integer, and ``in`` on a tuple of ``mjtJoint`` enum members no
longer matches it, so ``gym.make("FetchReach-v4")`` fails on an assertion in the first
``set_joint_qpos``. :func:`install` wraps those four functions so that they see a model whose
``jnt_type`` yields ``mujoco.mjtJoint`` values; nothing else changes (the functions' own code
runs, with the same arithmetic). This file is the only place gnrel touches gymnasium-robotics,
and it is used by the reference harness (``fetch_replay.py``) only, never by the Rust
environment. ``tests/tests/suite/parity.rs`` checks that the shim is still needed and that it works.
"""
import mujoco
from gymnasium_robotics.utils import mujoco_utils

_WRAPPED = ("get_joint_qpos", "get_joint_qvel", "set_joint_qpos", "set_joint_qvel")


class _TypedJoints:
    """A view of an ``MjModel`` whose ``jnt_type`` holds ``mujoco.mjtJoint`` members."""

    def __init__(self, model):
        self.model = model
        self.jnt_type = [mujoco.mjtJoint(int(t)) for t in model.jnt_type]

    def __getattr__(self, name):
        return getattr(self.model, name)


class _Mujoco:
    """``mujoco`` as ``mujoco_utils`` sees it: the same module, except that ``mj_name2id``
    accepts the view (MuJoCo's C functions need the real model)."""

    def __getattr__(self, name):
        return getattr(mujoco, name)

    @staticmethod
    def mj_name2id(model, kind, name):
        return mujoco.mj_name2id(model.model if isinstance(model, _TypedJoints) else model, kind, name)


def _fixed(fn):
    def call(model, data, name, *rest):
        return fn(_TypedJoints(model), data, name, *rest)

    call.__wrapped__ = fn
    return call


def needed():
    """Whether the unpatched check fails with the installed mujoco (the reason for the shim)."""
    xml = '<mujoco><worldbody><body><joint type="hinge"/><geom size="1"/></body></worldbody></mujoco>'
    t = mujoco.MjModel.from_xml_string(xml).jnt_type[0]
    return t not in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE)


def install():
    """Wraps the four joint accessors (idempotent); ``mujoco_utils`` alone sees the change."""
    mujoco_utils.mujoco = _Mujoco()
    for name in _WRAPPED:
        fn = getattr(mujoco_utils, name)
        if not hasattr(fn, "__wrapped__"):
            setattr(mujoco_utils, name, _fixed(fn))
