"""Inverse kinematics to joint goals with mink (differential IK iterated to convergence).

The arm's IK runs on a model of the arm alone (``assets/ur5e.xml``), so the instruments' free
joints of the room never enter the quadratic programme. A pose target is a tool-centre-point
position (metres, world frame) and rotation matrix; the solution is a joint vector (radians).

Joint limits are kept with a margin (``IKConfig.limit_margin``, rad) through mink's
``ConfigurationLimit``; the result is clipped into the margin-shrunk range as a last guard
(mink integrates a first-order step, which can overshoot a limit by a hair). The residual of
every solve is checked: a target the arm cannot reach within the tolerances raises
:class:`UnreachableTargetError` instead of returning the closest miss.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mink
import mujoco
import numpy as np
import qpsolvers
from ttsnet.checks import finite_array, is_int, is_real
from ttsnet.errors import ConfigError, InputError


class UnreachableTargetError(InputError):
    """The IK did not reach the target within tolerance (the message says by how much)."""


@dataclass(frozen=True)
class IKConfig:
    """Iteration and tolerance settings of :class:`ArmIK`."""

    max_iterations: int = 300
    dt: float = 0.1  # s, pseudo time step of the differential IK integration
    damping: float = 1e-4  # regularisation of the QP's joint velocities
    lm_damping: float = 1.0  # Levenberg-Marquardt damping of the pose task: keeps long moves
    # (a new slot far from the seed) on the seed's elbow/wrist branch instead of overshooting
    position_tolerance: float = 1e-3  # m
    orientation_tolerance: float = 5e-3  # rad
    limit_margin: float = 0.05  # rad kept clear of every joint limit
    solver: str = "daqp"

    def __post_init__(self) -> None:
        # written as "not x > 0", never "x <= 0": NaN must fail the check, not pass it
        n = self.max_iterations
        if not is_int(n, low=1):
            raise ConfigError(f"IKConfig.max_iterations must be an integer >= 1, got {n!r}")
        for name, strict in (("dt", True), ("position_tolerance", True),
                             ("orientation_tolerance", True), ("damping", False),
                             ("lm_damping", False), ("limit_margin", False)):
            value = getattr(self, name)
            if not is_real(value) or not (value > 0 if strict else value >= 0):
                raise ConfigError(f"IKConfig.{name} must be a finite number {'>' if strict else '>='} 0, "
                                  f"got {value!r}")
        if self.solver not in qpsolvers.available_solvers:
            raise ConfigError(f"IKConfig.solver must be an installed QP solver "
                              f"{sorted(qpsolvers.available_solvers)}, got {self.solver!r}")


def _check_pose(position, rotation) -> tuple[np.ndarray, np.ndarray]:
    p, r = finite_array(position, (3,)), finite_array(rotation, (3, 3))
    if p is None:
        raise InputError(f"IK target position must be 3 finite numbers (m), got {position!r}")
    if r is None:
        raise InputError(f"IK target rotation must be a finite 3x3 matrix of numbers, got "
                         f"{rotation!r}")
    if np.abs(r.T @ r - np.eye(3)).max() > 1e-6 or np.linalg.det(r) < 0:
        raise InputError("IK target rotation must be a proper rotation matrix (orthonormal, det 1)")
    return p, r


class ArmIK:
    """Tool pose -> joint vector for a fixed-base arm whose model has only the arm's joints.

    ``site`` names the tool-centre-point site. ``solve`` starts from ``seed`` (use the previous
    goal, so that consecutive goals stay on one elbow/wrist branch and the joint-space motion
    between them stays short).
    """

    def __init__(self, model: mujoco.MjModel, site: str, config: IKConfig = IKConfig()):
        if not isinstance(model, mujoco.MjModel):
            raise InputError(f"ArmIK needs a mujoco.MjModel, got {type(model).__name__}")
        if model.nq != model.nv or np.any(model.jnt_type != mujoco.mjtJoint.mjJNT_HINGE):
            raise InputError("ArmIK needs a model of hinge joints only (the arm alone)")
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site) < 0:
            raise InputError(f"ArmIK: the model has no site named {site!r}")
        spans = (model.jnt_range[:, 1] - model.jnt_range[:, 0])[model.jnt_limited.astype(bool)]
        narrowest = float(spans.min()) if spans.size else np.inf
        if not 2.0 * config.limit_margin < narrowest:  # no joint angle would be left to move in
            raise ConfigError(f"IKConfig.limit_margin must be below half the narrowest joint range "
                              f"({narrowest / 2:.4f} rad), got {config.limit_margin!r}")
        self.model = model
        self.site = site
        self.config = config
        self.low = model.jnt_range[:, 0] + config.limit_margin
        self.high = model.jnt_range[:, 1] - config.limit_margin
        self._configuration = mink.Configuration(model)
        self._task = mink.FrameTask(site, "site", position_cost=1.0, orientation_cost=1.0,
                                    lm_damping=config.lm_damping)
        self._limits = [mink.ConfigurationLimit(model, min_distance_from_limits=config.limit_margin)]
        # forward kinematics alone, without mink's Jacobian bookkeeping: planners call it often
        self._fk = mujoco.MjData(model)
        self._site_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site)
        self.last_iterations = 0

    @property
    def n_joints(self) -> int:
        return self.model.nq

    def forward(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Tool position (m) and rotation matrix at joint vector ``q`` (rad)."""
        d = self._fk
        d.qpos[:] = self._check_q(q, "q")
        mujoco.mj_kinematics(self.model, d)
        return d.site_xpos[self._site_id].copy(), d.site_xmat[self._site_id].reshape(3, 3).copy()

    def forward_many(self, qs) -> tuple[np.ndarray, np.ndarray]:
        """Tool positions (n, 3) m and rotation matrices (n, 3, 3) at joint vectors ``qs`` (n, 6) rad."""
        arr = np.asarray(qs, dtype=float)
        if arr.ndim != 2 or arr.shape[1] != self.n_joints or not np.all(np.isfinite(arr)):
            raise InputError(f"ArmIK: qs must be (n, {self.n_joints}) finite joint angles (rad), "
                             f"got shape {arr.shape}")
        d, site = self._fk, self._site_id
        pos, rot = np.empty((len(arr), 3)), np.empty((len(arr), 9))
        for i, q in enumerate(arr):
            d.qpos[:] = q
            mujoco.mj_kinematics(self.model, d)
            pos[i], rot[i] = d.site_xpos[site], d.site_xmat[site]
        return pos, rot.reshape(-1, 3, 3)

    def solve(self, position, rotation, seed, fallbacks: Sequence = ()) -> np.ndarray:
        """Joint vector (rad) putting the tool at ``position`` with ``rotation``.

        Starts from ``seed``; if that does not converge (differential IK is local), each of
        ``fallbacks`` is tried in turn. Raises :class:`UnreachableTargetError` when no start
        reaches the tolerances. Seeds outside the margin-shrunk limits are clipped into them.
        """
        p, r = _check_pose(position, rotation)
        cfg = self.config
        self._task.set_target(mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(r), p))
        closest = (np.inf, np.inf, np.inf)  # (miss in tolerances, position, rotation residual)
        for start in (seed, *fallbacks):
            q, pos_err, rot_err = self._descend(np.clip(self._check_q(start, "seed"), self.low,
                                                        self.high))
            if pos_err <= cfg.position_tolerance and rot_err <= cfg.orientation_tolerance:
                return q
            miss = max(pos_err / cfg.position_tolerance, rot_err / cfg.orientation_tolerance)
            closest = min(closest, (miss, pos_err, rot_err))
        _, pos_err, rot_err = closest
        raise UnreachableTargetError(
            f"IK cannot reach tool position {np.round(p, 4).tolist()} m: closest residual "
            f"{pos_err * 1000:.1f} mm / {np.degrees(rot_err):.2f} deg after "
            f"{cfg.max_iterations} iterations from {1 + len(fallbacks)} start(s) (tolerance "
            f"{cfg.position_tolerance * 1000:.1f} mm / {np.degrees(cfg.orientation_tolerance):.2f}"
            f" deg, joint margin {cfg.limit_margin} rad)")

    def _descend(self, q0: np.ndarray) -> tuple[np.ndarray, float, float]:
        cfg = self.config
        conf = self._configuration
        conf.update(q0)
        err = self._task.compute_error(conf)
        self.last_iterations = cfg.max_iterations  # steps taken by the last descent
        for i in range(cfg.max_iterations):
            if np.linalg.norm(err[:3]) <= cfg.position_tolerance \
                    and np.linalg.norm(err[3:]) <= cfg.orientation_tolerance:
                self.last_iterations = i
                break
            vel = mink.solve_ik(conf, [self._task], cfg.dt, cfg.solver, damping=cfg.damping,
                                limits=self._limits)
            conf.integrate_inplace(vel, cfg.dt)
            err = self._task.compute_error(conf)
        q = np.clip(conf.q.copy(), self.low, self.high)
        conf.update(q)
        err = self._task.compute_error(conf)
        return q, float(np.linalg.norm(err[:3])), float(np.linalg.norm(err[3:]))

    def _check_q(self, q, what: str) -> np.ndarray:
        arr = finite_array(q, (self.n_joints,))
        if arr is None:
            raise InputError(f"ArmIK: {what} must be {self.n_joints} finite joint angles (rad), "
                             f"got {q!r}")
        return arr
