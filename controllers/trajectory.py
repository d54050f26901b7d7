"""Jerk-limited joint trajectories with ruckig, re-planned from the current state on a new goal.

Every motion of the arm is a point-to-point move in joint space from the current position,
velocity and acceleration to a joint goal at rest, time-optimal under per-joint velocity,
acceleration and jerk limits and synchronised so that all joints arrive together (the tool path
stays close to the straight joint-space segment). A new goal during a move (the policy changed
its mind) re-plans from the state the current trajectory has at that instant, so position,
velocity and acceleration stay continuous.

Speed near a person is limited in Cartesian space by the caller (``controllers.handover``),
which re-plans a leg with ``plan(..., slow=k)``: the joint speed limits times k, acceleration and
jerk limits unchanged (so a leg that starts moving is braked as hard as before, never sent on a
long slow excursion), and the tool speed of the synchronised move drops about k-fold.

Units: radians, seconds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from ruckig import InputParameter, Result, Ruckig, RuckigError, Synchronization, Trajectory
from ttsnet.checks import finite_array, is_real
from ttsnet.errors import ConfigError, InputError

_TWO_PI = 2.0 * np.pi


@dataclass(frozen=True)
class ArmLimits:
    """Joint position range (rad), speed (rad/s), acceleration (rad/s^2), jerk (rad/s^3)."""

    position_low: tuple[float, ...]
    position_high: tuple[float, ...]
    velocity: tuple[float, ...]
    acceleration: tuple[float, ...]
    jerk: tuple[float, ...]

    def __post_init__(self) -> None:
        n = len(self.position_low)
        fields = {"position_high": self.position_high, "velocity": self.velocity,
                  "acceleration": self.acceleration, "jerk": self.jerk}
        for name, values in fields.items():
            if len(values) != n:
                raise ConfigError(f"ArmLimits.{name} has {len(values)} entries, position_low has {n}")
        if n == 0 or any(lo >= hi for lo, hi in zip(self.position_low, self.position_high)):
            raise ConfigError("ArmLimits: every position_low must be below its position_high")
        for name in ("velocity", "acceleration", "jerk"):
            if any(not np.isfinite(v) or v <= 0 for v in fields[name]):
                raise ConfigError(f"ArmLimits.{name} must be positive and finite, got {fields[name]}")

    @property
    def n_joints(self) -> int:
        return len(self.position_low)


# UR5e (Universal Robots UR5e data sheet): every joint +-360 deg and +-180 deg/s; the elbow is
# kept to +-180 deg (the forearm meets the upper arm beyond). The data sheet states no joint
# acceleration or jerk; 5 rad/s^2 and 50 rad/s^3 are this project's choice for the arm's hard
# limits (URScript's default joint move uses 1.4 rad/s^2); tests check motions against them.
UR5E_LIMITS = ArmLimits(
    position_low=(-_TWO_PI, -_TWO_PI, -np.pi, -_TWO_PI, -_TWO_PI, -_TWO_PI),
    position_high=(_TWO_PI, _TWO_PI, np.pi, _TWO_PI, _TWO_PI, _TWO_PI),
    velocity=(np.pi,) * 6,
    acceleration=(5.0,) * 6,
    jerk=(50.0,) * 6,
)


@dataclass(frozen=True)
class MotionScale:
    """Fractions of the arm's limits that free-space motions are planned with.

    The default is the UR5e's full limits (issue 13, item 2): speed near the surgeon is limited in
    Cartesian space (``HandoverConfig.near_hand_speed``), not by a slower arm everywhere.
    ``CAUTIOUS_SCALE`` is the earlier, uniformly slower motion.
    """

    velocity: float = 1.0  # 180 deg/s
    # 4.5 rad/s^2: the servos track a planned acceleration with ~5 % overshoot, kept under 5
    acceleration: float = 0.9
    jerk: float = 1.0  # 50 rad/s^3

    def __post_init__(self) -> None:
        for name in ("velocity", "acceleration", "jerk"):
            v = getattr(self, name)
            if not 0.0 < v <= 1.0:
                raise ConfigError(f"MotionScale.{name} must lie in (0, 1], got {v}")


# The motion before issue 13: half speed, 60 % acceleration and jerk, everywhere.
CAUTIOUS_SCALE = MotionScale(velocity=0.5, acceleration=0.6, jerk=0.6)


# The InputParameter fields plan() sets: all a pickled trajectory needs to be recomputed
_PLAN_FIELDS = ("max_velocity", "max_acceleration", "max_jerk", "current_position",
                "current_velocity", "current_acceleration", "target_position", "target_velocity",
                "target_acceleration")


class JointTrajectory:
    """The arm's current joint trajectory: plan, sample, re-plan (times in seconds, sim clock)."""

    def __init__(self, limits: ArmLimits = UR5E_LIMITS, scale: MotionScale = MotionScale()):
        self.limits = limits
        self.scale = scale
        n = limits.n_joints
        self._otg = Ruckig(n)
        self._input = InputParameter(n)
        self._vmax = np.array([v * scale.velocity for v in limits.velocity])
        self._amax = np.array([a * scale.acceleration for a in limits.acceleration])
        self._jmax = np.array([j * scale.jerk for j in limits.jerk])
        self._traj = Trajectory(n)
        self._low = np.asarray(limits.position_low)
        self._high = np.asarray(limits.position_high)
        self._t0 = 0.0
        self._duration = 0.0
        self._goal = np.zeros(n)
        self._moving = False
        self._planned: tuple[dict, Synchronization] | None = None  # the last plan's input
        self.plans = 0  # number of ruckig calculations so far (for benchmarks)

    @property
    def goal(self) -> np.ndarray:
        return self._goal.copy()

    @property
    def max_velocity(self) -> np.ndarray:
        """The joint speed limits motions are planned with (rad/s, before any ``slow``)."""
        return self._vmax.copy()

    @property
    def end_time(self) -> float:
        return self._t0 + self._duration

    def hold(self, t: float, q) -> None:
        """Stand still at ``q`` from time ``t`` on."""
        self._goal = self._check_q(q, "hold position")
        self._t0 = float(t)
        self._duration = 0.0
        self._moving = False

    def plan(self, t: float, q, v, a, goal, slow: float = 1.0) -> float:
        """Move from state (q, v, a) at time ``t`` to ``goal`` at rest; returns the duration (s).

        ``slow`` in (0, 1] scales the joint speed limits; a state faster than that is braked first.
        """
        q, v, a, goal = self._check_state(q, v, a, goal)
        if not is_real(t):
            raise InputError(f"JointTrajectory.plan: t must be a finite time (s), got {t!r}")
        if not is_real(slow) or not 0.0 < slow <= 1.0:
            raise InputError(f"JointTrajectory.plan: slow must lie in (0, 1], got {slow!r}")
        inp = self._input
        inp.max_velocity = (self._vmax * slow).tolist()
        inp.max_acceleration = self._amax.tolist()
        inp.max_jerk = self._jmax.tolist()
        inp.current_position = q.tolist()
        inp.current_velocity = v.tolist()
        inp.current_acceleration = a.tolist()
        inp.target_position = goal.tolist()
        inp.target_velocity = [0.0] * goal.size
        inp.target_acceleration = [0.0] * goal.size
        sync = Synchronization.Time
        try:
            result = self._calculate()
        except RuckigError:
            # ruckig's time synchronisation can fail numerically on a tiny move from a moving
            # state; the joints then each take their own time-optimal profile (the move is short)
            sync = inp.synchronization = Synchronization.No
            try:
                result = self._calculate()
            except RuckigError as err:
                result = err
            finally:
                inp.synchronization = Synchronization.Time
        if result not in (Result.Working, Result.Finished):
            raise InputError(f"ruckig could not plan from {np.round(q, 4).tolist()} to "
                             f"{np.round(goal, 4).tolist()} rad with slow={slow!r}: {result}")
        self._planned = ({k: list(getattr(inp, k)) for k in _PLAN_FIELDS}, sync)
        self.plans += 1
        self._goal = goal
        self._t0 = float(t)
        self._duration = float(self._traj.duration)
        self._moving = True
        return self._duration

    def _calculate(self):
        """ruckig's result for the current input; a result code its binding has no name for is
        returned as a message (a ValueError from the binding otherwise)."""
        try:
            return self._otg.calculate(self._input, self._traj)
        except ValueError as err:
            if "-101" in str(err):  # ErrorTrajectoryDuration, not in the binding's Result
                return "the move would last longer than ruckig can time (its ErrorTrajectoryDuration)"
            return f"ruckig result {err}"

    def retarget(self, t: float, goal, slow: float = 1.0) -> float:
        """Re-plan to ``goal`` from the state this trajectory has at time ``t``."""
        q, v, a = self.sample(t)
        return self.plan(t, q, v, a, goal, slow)

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity, acceleration at time ``t`` (held at the ends)."""
        if not self._moving or t >= self._t0 + self._duration:
            z = np.zeros_like(self._goal)
            return self._goal.copy(), z, z.copy()
        pos, vel, acc = self._traj.at_time(max(0.0, float(t) - self._t0))
        return np.asarray(pos), np.asarray(vel), np.asarray(acc)

    def setpoint(self, t: float) -> tuple:
        """Position and velocity at time ``t`` as plain sequences (the servo set-points written
        every physics step, without the arrays :meth:`sample` builds)."""
        if not self._moving or t >= self._t0 + self._duration:
            return self._goal, (0.0,) * self._goal.size
        pos, vel, _ = self._traj.at_time(max(0.0, float(t) - self._t0))
        return pos, vel

    def __getstate__(self) -> dict:
        # ruckig's objects do not pickle: keep the last plan's input and recompute it on load
        state = self.__dict__.copy()
        for name in ("_otg", "_input", "_traj"):
            del state[name]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        n = self.limits.n_joints
        self._otg, self._input, self._traj = Ruckig(n), InputParameter(n), Trajectory(n)
        if self._planned is not None:  # the same input gives ruckig the same trajectory
            fields, sync = self._planned
            for name, value in fields.items():
                setattr(self._input, name, value)
            self._input.synchronization = sync
            self._otg.calculate(self._input, self._traj)
            self._input.synchronization = Synchronization.Time

    def finished(self, t: float) -> bool:
        return not self._moving or t >= self._t0 + self._duration

    def _check_state(self, q, v, a, goal) -> np.ndarray:
        """``(q, v, a, goal)`` as one (4, n) array, checked at once: the env plans dozens of
        legs a handover, so the common, valid case costs one conversion; a bad one is named by
        the per-vector checks."""
        try:
            state = np.array((q, v, a, goal), dtype=float)
        except (TypeError, ValueError):
            state = None
        # the goal must lie in the joint range; the current position need not (a re-plan that
        # reverses a fast joint can overshoot it, and ruckig plans back from there)
        if state is None or state.shape != (4, self._low.size) or not np.isfinite(state).all() \
                or (state[3] < self._low).any() or (state[3] > self._high).any():
            self._check_q(goal, "goal"), self._check_vector(q, "position")
            self._check_vector(v, "velocity"), self._check_vector(a, "acceleration")
        return state

    def _check_vector(self, x, what: str) -> np.ndarray:
        arr = finite_array(x, self._low.shape)
        if arr is None:
            raise InputError(f"JointTrajectory: {what} must be {self._low.size} finite numbers "
                             f"(one per joint), got {x!r}")
        return arr

    def _check_q(self, q, what: str) -> np.ndarray:
        arr = finite_array(q, self._low.shape)
        if arr is None:
            raise InputError(f"JointTrajectory: {what} must be {self._low.size} finite angles "
                             f"(rad), got {q!r}")
        if np.any(arr < self._low) or np.any(arr > self._high):
            raise InputError(f"JointTrajectory: {what} {np.round(arr, 4).tolist()} lies outside "
                             f"the joint range {self._low.round(4).tolist()} .. "
                             f"{self._high.round(4).tolist()} rad")
        return arr
