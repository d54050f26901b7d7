"""Holding an instrument in MuJoCo: a weld equality constraint switched on where the bodies are.

The nurse's electromagnet and the surgeon's hand both hold an instrument this way
(:mod:`controllers.handover` for the magnet, :mod:`or_env.env` for the hand): the scene declares
one inactive weld per (holder, instrument) pair, and switching it on freezes their current
relative pose, so nothing jumps.
"""

from __future__ import annotations

import mujoco
import numpy as np

from ttsnet.errors import InputError


def weld_attach(model: mujoco.MjModel, data: mujoco.MjData, eq_id: int) -> None:
    """Switch weld ``eq_id`` on, holding body2 at its current pose relative to body1.

    MuJoCo's weld keeps ``xpos1 + R1 relpos == xpos2 + R2 anchor`` and ``q1 * relquat == q2``;
    with the anchor at body2's origin the relative pose is read from the current kinematics, so
    switching on makes nothing jump.
    """
    if model.eq_type[eq_id] != mujoco.mjtEq.mjEQ_WELD:
        raise InputError(f"equality {eq_id} is not a weld")
    mujoco.mj_kinematics(model, data)
    b1, b2 = model.eq_obj1id[eq_id], model.eq_obj2id[eq_id]
    r1 = data.xmat[b1].reshape(3, 3)
    rel_pos = r1.T @ (data.xpos[b2] - data.xpos[b1])
    q1_inv = np.empty(4)
    mujoco.mju_negQuat(q1_inv, data.xquat[b1])
    rel_quat = np.empty(4)
    mujoco.mju_mulQuat(rel_quat, q1_inv, data.xquat[b2])
    model.eq_data[eq_id, 0:3] = 0.0
    model.eq_data[eq_id, 3:6] = rel_pos
    model.eq_data[eq_id, 6:10] = rel_quat
    model.eq_data[eq_id, 10] = 1.0
    data.eq_active[eq_id] = 1


def weld_detach(data: mujoco.MjData, eq_id: int) -> None:
    """Switch weld ``eq_id`` off."""
    data.eq_active[eq_id] = 0
