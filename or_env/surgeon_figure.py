"""The surgeon's kinematic figure, posed every frame from the cue channels it is shown with.

What the video shows is what the sensors measured:
- head: yaw, pitch and roll from ``kinect.head_yaw/pitch/roll`` (yaw + turns towards the nurse,
  i.e. towards the surgeon's right, pitch - looks down at the patient);
- right hand: ``kinect.handRight_x/y/z`` relative to ``kinect.head_x/y/z``, carried into the room
  (Kinect x to the surgeon's left = room -x, Kinect y up = room z, Kinect z away from the camera
  = room -y, since the Kinect faces the surgeon across the table) and added to the figure's
  head; the arm follows by two-link inverse kinematics (elbow down and out);
- fingers: open when ``kinect.handRight_state`` >= 0.5, closed otherwise or while holding an
  instrument.
Relative positions make the figure independent of where the subject stood in the Kinect's view.
A dropout (NaN) holds the last valid value. A corpus without these channels shows the hand held
out at ``nominal_hand`` while the surgeon waits for an instrument, at rest otherwise.

Lengths in metres, angles in radians.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np
from numba import njit

from or_env.channels import RATE_HZ
from or_env.scene import Room, room_point
from ttsnet.errors import ConfigError

_HEAD = ("kinect.head_x", "kinect.head_y", "kinect.head_z")
_HAND = ("kinect.handRight_x", "kinect.handRight_y", "kinect.handRight_z")
_ANGLES = ("kinect.head_yaw", "kinect.head_pitch", "kinect.head_roll")
_STATE = "kinect.handRight_state"


@dataclass(frozen=True)
class FigureConfig:
    """Body dimensions of the figure and its default poses."""

    upper_arm: float = 0.30  # m, shoulder to elbow (matches the mocap capsule in the MJCF)
    forearm: float = 0.26  # m, elbow to wrist
    wrist_to_palm: float = 0.05  # m, wrist to the palm site along the hand
    rest_hand: tuple[float, float, float] = (0.2, -0.06, 1.17)  # m, over the incision
    nominal_hand: tuple[float, float, float] = (0.45, -0.01, 1.26)  # m, held out to the nurse
    # The figure is the surgeon's body, the Kinect a noisy measurement of it: a tracking jump
    # (the hand "moving" 18 cm in one frame) would teleport the mocap arm through whatever is
    # there. The palm follows the measurement at most this fast (m/s), about the peak speed of a
    # human reaching movement.
    max_hand_speed: float = 2.0
    finger_closed: float = 1.3  # rad
    thumb_closed: float = 1.0  # rad

    def __post_init__(self) -> None:
        for name in ("upper_arm", "forearm", "wrist_to_palm", "max_hand_speed"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"FigureConfig.{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("rest_hand", "nominal_hand"):
            room_point(f"FigureConfig.{name}", getattr(self, name))


def kinect_to_room(v: np.ndarray) -> np.ndarray:
    """A Kinect-frame displacement (x left, y up, z away from camera) in room axes."""
    return np.array([-v[0], -v[2], v[1]])


def room_to_kinect(v: np.ndarray) -> np.ndarray:
    """A room-axes displacement in the Kinect frame (the inverse of :func:`kinect_to_room`)."""
    return np.array([-v[0], v[2], -v[1]])


@njit(cache=True)
def _frame_quat(x_axis: np.ndarray) -> np.ndarray:
    """Quaternion (w, x, y, z) of a frame with the given x axis and its z axis as close to up as
    possible."""
    x = x_axis / max(np.sqrt(x_axis @ x_axis), 1e-9)
    z = np.array([0.0, 0.0, 1.0]) - x[2] * x
    nz = np.sqrt(z @ z)
    z = z / nz if nz > 1e-6 else np.array([1.0, 0.0, 0.0])
    y = np.array([z[1] * x[2] - z[2] * x[1], z[2] * x[0] - z[0] * x[2], z[0] * x[1] - z[1] * x[0]])
    # rotation matrix with columns x, y, z to a quaternion (Shepperd's method)
    m00, m11, m22 = x[0], y[1], z[2]
    tr = m00 + m11 + m22
    q = np.empty(4)
    if tr > 0.0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q[0], q[1], q[2], q[3] = 0.25 * s, (y[2] - z[1]) / s, (z[0] - x[2]) / s, (x[1] - y[0]) / s
    elif m00 > m11 and m00 > m22:
        s = 2.0 * np.sqrt(1.0 + m00 - m11 - m22)
        q[0], q[1], q[2], q[3] = (y[2] - z[1]) / s, 0.25 * s, (y[0] + x[1]) / s, (z[0] + x[2]) / s
    elif m11 > m22:
        s = 2.0 * np.sqrt(1.0 + m11 - m00 - m22)
        q[0], q[1], q[2], q[3] = (z[0] - x[2]) / s, (y[0] + x[1]) / s, 0.25 * s, (z[1] + y[2]) / s
    else:
        s = 2.0 * np.sqrt(1.0 + m22 - m00 - m11)
        q[0], q[1], q[2], q[3] = (x[1] - y[0]) / s, (z[0] + x[2]) / s, (z[1] + y[2]) / s, 0.25 * s
    return q / np.sqrt(q @ q)


@njit(cache=True)
def _mul_quat(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.array([a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
                     a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
                     a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
                     a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]])


@njit(cache=True)
def head_quat(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """The head's orientation: + yaw turns the face (+y) towards +x, then pitch about x, roll
    about y (rad)."""
    q_yaw = np.array([np.cos(-yaw / 2), 0.0, 0.0, np.sin(-yaw / 2)])
    q_pitch = np.array([np.cos(pitch / 2), np.sin(pitch / 2), 0.0, 0.0])
    q_roll = np.array([np.cos(roll / 2), 0.0, np.sin(roll / 2), 0.0])
    return _mul_quat(_mul_quat(q_yaw, q_pitch), q_roll)


@njit(cache=True)
def arm_pose(shoulder: np.ndarray, palm: np.ndarray, upper_arm: float, forearm: float,
             wrist_to_palm: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Two-link inverse kinematics of the right arm, elbow down and out: ``(elbow, wrist,
    upper-arm quaternion, forearm quaternion)`` for the palm at ``palm`` (m, room frame)."""
    reach = palm - shoulder
    wrist = palm - wrist_to_palm * reach / max(np.sqrt(reach @ reach), 1e-9)
    w = wrist - shoulder
    dist = np.sqrt(w @ w)
    u = w / max(dist, 1e-9)
    d = min(max(dist, 0.1), upper_arm + forearm - 1e-4)
    wrist = shoulder + d * u
    pole = np.array([0.4, 0.0, -1.0])  # the elbow hangs down and a little out
    n = pole - (pole @ u) * u
    n = n / max(np.sqrt(n @ n), 1e-9)
    cos_a = (upper_arm * upper_arm + d * d - forearm * forearm) / (2 * upper_arm * d)
    a = np.arccos(min(max(cos_a, -1.0), 1.0))
    elbow = shoulder + upper_arm * (np.cos(a) * u + np.sin(a) * n)
    return elbow, wrist, _frame_quat(elbow - shoulder), _frame_quat(wrist - elbow)


class SurgeonFigure:
    """Poses the figure's mocap bodies and fingers from one frame of cue channels."""

    def __init__(self, room: Room, channels: Sequence[str], config: FigureConfig = FigureConfig()):
        self.room, self.config = room, config
        index = {c: i for i, c in enumerate(channels)}
        self._head = [index[c] for c in _HEAD] if all(c in index for c in _HEAD) else None
        self._hand = [index[c] for c in _HAND] if all(c in index for c in _HAND) else None
        self._angles = [index.get(c) for c in _ANGLES]
        self._state = index.get(_STATE)
        self.reset()

    def reset(self) -> None:
        self._last = {"head": None, "hand": None, "angles": np.zeros(3), "state": 0.0}
        self._palm: np.ndarray | None = None  # where the palm was posed last (m)
        self.hand_open = False

    def _valid(self, key: str, values: np.ndarray):
        if np.all(np.isfinite(values)):
            self._last[key] = values
        return self._last[key]

    def hand_target(self, frame: np.ndarray, ready: bool) -> np.ndarray:
        """Where the frame puts the surgeon's palm (room frame, m)."""
        cfg = self.config
        if self._head is None or self._hand is None:
            return np.asarray(cfg.nominal_hand if ready else cfg.rest_hand, dtype=float)
        head = self._valid("head", frame[self._head])
        hand = self._valid("hand", frame[self._hand])
        if head is None or hand is None:  # nothing valid seen yet this episode
            return np.asarray(cfg.rest_hand, dtype=float)
        return self.room.surgeon.head_position + kinect_to_room(hand - head)

    def held_out(self, frame: np.ndarray) -> np.ndarray:
        """A copy of ``frame`` in which the right hand is open and held out at ``nominal_hand``
        (in the frame's own Kinect coordinates, from its head position): how a surgeon waits for
        an instrument. Channels this corpus lacks, or a head position that is a dropout, stay
        as they are."""
        out = np.array(frame, dtype=float)
        if self._state is not None:
            out[self._state] = 1.0
        if self._head is not None and self._hand is not None \
                and np.all(np.isfinite(out[self._head])):
            reach = np.asarray(self.config.nominal_hand, float) - self.room.surgeon.head_position
            out[self._hand] = out[self._head] + room_to_kinect(reach)
        return out

    def pose(self, data: mujoco.MjData, frame: np.ndarray, ready: bool, holding: bool) -> None:
        """Set head, arm and hand mocap poses and the finger set-points for ``frame``."""
        cfg, sb = self.config, self.room.surgeon
        angles = np.array([np.nan if i is None else frame[i] for i in self._angles])
        angles = np.where(np.isfinite(angles), angles, self._last["angles"])
        self._last["angles"] = angles
        yaw, pitch, roll = angles
        data.mocap_quat[sb.head] = head_quat(yaw, pitch, roll)

        palm = self.hand_target(frame, ready)
        if self._palm is not None:
            step = palm - self._palm
            most = cfg.max_hand_speed / RATE_HZ  # posed once a cue frame
            n = float(np.sqrt(step @ step))
            if n > most:
                palm = self._palm + step * (most / n)
        self._palm = palm
        elbow, wrist, upper_q, fore_q = arm_pose(np.asarray(sb.shoulder, dtype=float), palm,
                                                 cfg.upper_arm, cfg.forearm, cfg.wrist_to_palm)
        data.mocap_pos[sb.upperarm] = sb.shoulder
        data.mocap_quat[sb.upperarm] = upper_q
        data.mocap_pos[sb.forearm] = elbow
        data.mocap_quat[sb.forearm] = fore_q
        data.mocap_pos[sb.hand] = wrist
        data.mocap_quat[sb.hand] = fore_q

        if self._state is not None:
            state = frame[self._state]
            if np.isfinite(state):
                self._last["state"] = float(state)
            self.hand_open = self._last["state"] >= 0.5
        else:
            self.hand_open = ready
        closed = holding or not self.hand_open
        data.ctrl[sb.finger_actuators] = (cfg.finger_closed, cfg.thumb_closed) if closed else (0, 0)
