"""The surgeon figure's pose kernels: quaternions and the arm's two-link inverse kinematics."""

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from or_env.surgeon_figure import FigureConfig, SurgeonFigure, _frame_quat, arm_pose, head_quat

finite = st.floats(-2.0, 2.0, allow_nan=False)
vectors = st.tuples(finite, finite, finite).map(np.array).filter(lambda v: v @ v > 1e-4)


def _mujoco_frame_quat(x_axis):
    x = x_axis / np.linalg.norm(x_axis)
    z = np.array([0.0, 0.0, 1.0]) - x[2] * x
    z = z / np.linalg.norm(z) if z @ z > 1e-12 else np.array([1.0, 0.0, 0.0])
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.column_stack([x, np.cross(z, x), z]).ravel())
    return q


def _same_rotation(a, b):
    return min(np.abs(a - b).max(), np.abs(a + b).max())


@settings(max_examples=200, deadline=None)
@given(vectors.filter(lambda v: abs(v[2]) < 0.999 * np.linalg.norm(v)))
def test_frame_quaternion_matches_mujocos_matrix_conversion(x_axis):
    assert _same_rotation(_frame_quat(x_axis), _mujoco_frame_quat(x_axis)) < 1e-9


@settings(max_examples=100, deadline=None)
@given(finite, finite, finite)
def test_head_quaternion_is_yaw_then_pitch_then_roll(yaw, pitch, roll):
    parts = []
    for axis, angle in (((0, 0, 1), -yaw), ((1, 0, 0), pitch), ((0, 1, 0), roll)):
        q = np.empty(4)
        mujoco.mju_axisAngle2Quat(q, np.array(axis, dtype=float), angle)
        parts.append(q)
    want = np.empty(4)
    mujoco.mju_mulQuat(want, parts[0], parts[1])
    mujoco.mju_mulQuat(want, want, parts[2])
    assert _same_rotation(head_quat(yaw, pitch, roll), want) < 1e-12


@pytest.mark.parametrize("palm", [(0.45, -0.01, 1.26), (0.2, -0.06, 1.17), (0.3, -0.2, 1.3)])
def test_arm_keeps_its_segment_lengths_and_puts_the_wrist_before_the_palm(palm):
    cfg = FigureConfig()
    shoulder, palm = np.array([0.1, -0.45, 1.45]), np.array(palm)
    elbow, wrist, _, _ = arm_pose(shoulder, palm, cfg.upper_arm, cfg.forearm, cfg.wrist_to_palm)
    assert np.linalg.norm(elbow - shoulder) == pytest.approx(cfg.upper_arm, abs=1e-9)
    assert np.linalg.norm(wrist - elbow) == pytest.approx(cfg.forearm, abs=1e-9)
    assert np.linalg.norm(palm - wrist) == pytest.approx(cfg.wrist_to_palm, abs=1e-9)
    assert elbow[2] < (shoulder[2] + wrist[2]) / 2  # the elbow hangs down


def test_a_tracking_jump_moves_the_figures_palm_at_most_at_the_hand_speed_limit():
    import mujoco as mj

    from or_env.channels import CHANNEL_NAMES, RATE_HZ
    from or_env.scene import Room, load_room

    model = load_room()
    room, data = Room(model), mj.MjData(model)
    from or_env.surgeon import SurgeonConfig, SyntheticSurgeon

    figure = SurgeonFigure(room, CHANNEL_NAMES)
    surgeon = SyntheticSurgeon(SurgeonConfig(n_subjects=1, n_trials=1))
    base = surgeon.waiting_frames("S01", 40, np.random.default_rng(0))[20]
    x = CHANNEL_NAMES.index("kinect.handRight_x")
    palms = []
    for shift in (0.0, 0.18, 0.18, 0.18):  # the Kinect's hand jumps 18 cm between two frames
        frame = base.copy()
        frame[x] += shift  # towards the surgeon's left: room -x, inside the arm's reach
        figure.pose(data, frame, ready=True, holding=False)
        mj.mj_kinematics(model, data)
        palms.append(data.site_xpos[room.surgeon.palm_site].copy())
    steps = np.linalg.norm(np.diff(palms, axis=0), axis=1)
    most = FigureConfig().max_hand_speed / RATE_HZ
    # the limit holds the palm's target; the site swings a little with the forearm's turn
    assert steps.max() <= 1.05 * most
    assert np.linalg.norm(palms[-1] - palms[0]) == pytest.approx(0.18, abs=0.01)  # two frames late
