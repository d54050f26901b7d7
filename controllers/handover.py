"""The scrub-nurse motion: fetch an instrument from its tray slot and present it, handle first.

A fetch runs through these phases (:class:`Phase`), each a jerk-limited joint move to an IK goal
or a dwell:

    idle -> to_slot (above the slot) -> descend (tool face on the instrument) -> grasp (magnet on)
    -> lift -> transit (short of the surgeon's hand) -> to_handover (handle into the palm)
    -> present (holding still, following the hand) -> release (magnet off, the surgeon's hand
    holds it) -> retreat -> home -> idle

and putting an instrument back (cancel, or a different instrument requested while one is held):

    return (above its slot) -> place -> ungrasp (magnet off) -> lift -> (to_slot of the next
    instrument | home)

Commands while busy (this is what the environment's actions map to):
- ``fetch(item)`` for the instrument already being fetched or held: nothing changes.
- ``fetch(item)`` while moving to another slot empty-handed: re-planned to the new slot from the
  current state.
- ``fetch(item)`` while holding another instrument: that one is put back first, then ``item`` is
  fetched.
- ``fetch(item)`` during release, retreat or the lift after putting one back: ``item`` is fetched
  when that motion ends.
- ``cancel()``: a held instrument is put back, then home; empty-handed, straight home (after
  lifting clear of the tray when it was descending).
- ``prepare(slot)``: pre-positioning. An empty-handed arm with no job (idle, going home, or
  already prepared) moves above ``slot`` and waits there (``prepare -> ready``), so that a
  fetch that follows starts close to the tray; anything else ignores it. ``fetch`` from there
  goes to its slot, ``cancel`` goes home.

Grasping is a weld equality constraint between the magnet and the instrument (an electromagnetic
gripper), switched on only when the tool face is within ``grasp_tolerance`` of the instrument's
grip site; the instrument then follows the tool physically. Handover is the same for the
surgeon's hand (:func:`weld_attach`, used by the environment).

Units: metres, radians, seconds (simulation clock).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum

import mujoco
import numpy as np

from controllers.ik import ArmIK
from controllers.trajectory import JointTrajectory
from ttsnet.errors import ConfigError, InputError


class Phase(IntEnum):
    """The arm's current motion phase (the value is what observations carry)."""

    IDLE = 0
    TO_SLOT = 1
    DESCEND = 2
    GRASP = 3
    LIFT = 4
    TRANSIT = 5
    TO_HANDOVER = 6
    PRESENT = 7
    RELEASE = 8
    RETREAT = 9
    RETURN = 10
    PLACE = 11
    UNGRASP = 12
    HOME = 13
    PREPARE = 14
    READY = 15


PHASE_NAMES: tuple[str, ...] = tuple(p.name.lower() for p in Phase)
_DWELLS = (Phase.GRASP, Phase.RELEASE, Phase.UNGRASP)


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


@dataclass(frozen=True)
class Item:
    """One physical instrument as the controller sees it (ids in the room model)."""

    name: str  # body name, e.g. "instrument_hemostat2"
    kind: str  # instrument kind, e.g. "hemostat"
    body: int
    grip_site: int  # site on the top face, frame = tool frame at grasp
    weld: int  # equality id of the magnet-instrument weld
    grip_in_body: tuple[np.ndarray, np.ndarray]  # grip site (pos, rotation) in the body frame
    handle_in_body: np.ndarray  # handle point (pos) in the body frame
    slot_grip: tuple[np.ndarray, np.ndarray]  # world grip-site pose when resting in its slot


@dataclass(frozen=True)
class ArmBinding:
    """Where the arm lives in the room model: joint addresses and actuator ids, in joint order."""

    qpos_adr: np.ndarray
    dof_adr: np.ndarray
    position_actuators: np.ndarray
    velocity_actuators: np.ndarray
    base_position: np.ndarray  # world position of the arm's base (m)
    tcp_site: int  # the tool-centre-point site (magnet face)


@dataclass(frozen=True)
class HandoverConfig:
    """Geometry and timing of the fetch-and-present motion."""

    # Home: tool 0.5 m above the pedestal's front, pointing down, elbow up.
    home_q: tuple[float, ...] = (-2.01, -2.25, 1.82, -1.14, -1.571, -2.01)
    approach_height: float = 0.08  # m above the grip site for approach and lift
    pre_handover_distance: float = 0.10  # m short of the handover pose, along the handle
    pre_handover_height: float = 0.04  # m above the handover pose
    grasp_tolerance: float = 0.01  # m between tool face and grip site to switch the magnet on
    dwell: float = 0.15  # s, magnet switching (grasp, release, ungrasp)
    retarget_distance: float = 0.03  # m the hand must move before the presentation follows it
    # The handle is held this far above the palm (m): the hand closes up onto it, and the magnet
    # stays clear of the glove and the forearm.
    handover_clearance: float = 0.035

    def __post_init__(self) -> None:
        if len(self.home_q) != 6 or not all(np.isfinite(self.home_q)):
            raise ConfigError(f"HandoverConfig.home_q must be 6 finite angles, got {self.home_q}")
        for name in ("approach_height", "pre_handover_distance", "grasp_tolerance", "dwell",
                     "retarget_distance"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"HandoverConfig.{name} must be > 0, got {getattr(self, name)}")
        if self.pre_handover_height < 0 or self.handover_clearance < 0:
            raise ConfigError("HandoverConfig.pre_handover_height and handover_clearance must be "
                             ">= 0")


@dataclass
class PhaseChange:
    """One entry of the controller's phase log."""

    time: float  # s
    phase: Phase
    item: str | None  # instrument carried or fetched, if any


@dataclass
class _Leg:
    phase: Phase
    end: float = 0.0  # dwell end time (s); moves end when their trajectory does
    extra: dict = field(default_factory=dict)


class HandoverController:
    """The fetch-and-present state machine driving the arm's servos in a room model.

    Call :meth:`control` before every physics step: it advances the phases and writes the
    servo set-points. ``handover_target`` (set by the caller) is where the handle should go: the
    surgeon's palm, in world coordinates.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, arm: ArmBinding, ik: ArmIK,
                 trajectory: JointTrajectory, config: HandoverConfig = HandoverConfig()):
        self.model, self.data, self.arm = model, data, arm
        self.ik, self.traj, self.config = ik, trajectory, config
        self.home_q = np.asarray(config.home_q, dtype=float)
        self.handover_target = np.zeros(3)
        self.reset(0.0)

    # ------------------------------------------------------------------ state
    def reset(self, t: float) -> None:
        """Put the arm at home, at rest, holding nothing (also sets qpos)."""
        self.data.qpos[self.arm.qpos_adr] = self.home_q
        self.data.qvel[self.arm.dof_adr] = 0.0
        self.traj.hold(t, self.home_q)
        self.job: Item | None = None  # the instrument to fetch and present
        self.held: Item | None = None  # the instrument on the magnet
        self.go_home_after = False
        self._leg = _Leg(Phase.IDLE)
        self._presented_at: np.ndarray | None = None
        self._lift_goal = self.home_q.copy()
        self.log: list[PhaseChange] = [PhaseChange(t, Phase.IDLE, None)]
        self._at_rest = False
        self._write_ctrl(t)

    @property
    def phase(self) -> Phase:
        return self._leg.phase

    @property
    def busy(self) -> bool:
        return self._leg.phase != Phase.IDLE

    @property
    def presenting(self) -> Item | None:
        """The instrument held still at the surgeon's hand, if any."""
        return self.held if self._leg.phase == Phase.PRESENT else None

    # ------------------------------------------------------------------ commands
    def fetch(self, t: float, item: Item) -> None:
        """Fetch ``item`` and present it (see the module docstring for commands while busy)."""
        if item is self.held:
            self.job = item
            if self._leg.phase in (Phase.RETURN, Phase.PLACE):  # was being put back: carry on
                self._move(t, Phase.LIFT, self._lift_goal)
            return
        if item is self.job:
            return
        self.job = item
        ph = self._leg.phase
        if self.held is not None:
            if ph not in (Phase.RETURN, Phase.PLACE, Phase.UNGRASP):
                self._start_return(t)
        elif ph in (Phase.IDLE, Phase.HOME, Phase.TO_SLOT, Phase.PREPARE, Phase.READY):
            self._move(t, Phase.TO_SLOT, self._above_slot(item))
        elif ph == Phase.DESCEND:
            self._move(t, Phase.LIFT, self._lift_goal)
        # release, retreat, ungrasp, lift: the job starts when that leg ends

    def cancel(self, t: float) -> None:
        """Give up the current job: put a held instrument back, then go home."""
        self.job = None
        ph = self._leg.phase
        if self.held is not None:
            if ph not in (Phase.RETURN, Phase.PLACE, Phase.UNGRASP):
                self._start_return(t)
        elif ph in (Phase.TO_SLOT, Phase.PREPARE, Phase.READY):
            self._move(t, Phase.HOME, self.home_q)
        elif ph == Phase.DESCEND:
            self._move(t, Phase.LIFT, self._lift_goal)

    def prepare(self, t: float, near: Item) -> bool:
        """Pre-position above ``near``'s slot if the arm is free; True if it moves (or is there)."""
        ph = self._leg.phase
        if self.held is not None or self.job is not None or ph not in (
                Phase.IDLE, Phase.HOME, Phase.PREPARE, Phase.READY):
            return False
        if ph == Phase.IDLE or ph == Phase.HOME:
            self._move(t, Phase.PREPARE, self._above(near.slot_grip))
        return True

    def release(self, t: float) -> Item:
        """The surgeon's hand has the presented instrument: magnet off, then retreat."""
        item = self.presenting
        if item is None:
            raise InputError("release: the arm is not presenting an instrument")
        weld_detach(self.data, item.weld)
        self.held = None
        self.job = None
        self._dwell(t, Phase.RELEASE)
        return item

    # ------------------------------------------------------------------ per physics step
    def control(self, t: float) -> None:
        """Advance the phase machine to time ``t`` (s) and write the servo set-points."""
        leg = self._leg
        if leg.phase in _DWELLS:
            if t >= leg.end:
                self._leg_done(t)
        elif leg.phase == Phase.PRESENT:
            self._follow_hand(t)
        elif leg.phase not in (Phase.IDLE, Phase.READY) and self.traj.finished(t):
            self._leg_done(t)
        if not self._at_rest:
            self._write_ctrl(t)

    # ------------------------------------------------------------------ internals
    def _write_ctrl(self, t: float) -> None:
        q, v, _ = self.traj.sample(t)
        self.data.ctrl[self.arm.position_actuators] = q
        self.data.ctrl[self.arm.velocity_actuators] = v
        # at rest the set-points stay constant: skip re-writing them every physics step
        self._at_rest = self.traj.finished(t)

    def _set_leg(self, t: float, leg: _Leg) -> None:
        self._leg = leg
        carried = self.held or self.job
        self.log.append(PhaseChange(t, leg.phase, carried.name if carried else None))

    def _move(self, t: float, phase: Phase, goal) -> None:
        goal = np.asarray(goal, dtype=float)
        if phase in (Phase.TO_SLOT, Phase.RETURN):
            self._lift_goal = goal  # where to lift back to after descend / place
        self.traj.retarget(t, goal)
        self._at_rest = False
        self._set_leg(t, _Leg(phase))

    def _dwell(self, t: float, phase: Phase) -> None:
        self._set_leg(t, _Leg(phase, end=t + self.config.dwell))

    def _solve(self, position, rotation) -> np.ndarray:
        return self.ik.solve(position, rotation, self.traj.goal, fallbacks=(self.home_q,))

    def _above(self, pose) -> np.ndarray:
        pos, rot = pose
        return self._solve(pos + np.array([0.0, 0.0, self.config.approach_height]), rot)

    def _above_slot(self, item: Item) -> np.ndarray:
        return self._above(self._grip_now(item))

    def _grip_now(self, item: Item) -> tuple[np.ndarray, np.ndarray]:
        return (self.data.site_xpos[item.grip_site].copy(),
                self.data.site_xmat[item.grip_site].reshape(3, 3).copy())

    def _tcp_for_handover(self, item: Item, palm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tool pose that puts the item's handle just above ``palm``, lying flat, handle first."""
        palm = palm + np.array([0.0, 0.0, self.config.handover_clearance])
        d = palm - self.arm.base_position
        d[2] = 0.0
        d /= max(np.linalg.norm(d), 1e-9)
        up = np.array([0.0, 0.0, 1.0])
        body_rot = np.column_stack([np.cross(d, up), d, up])  # body y = handle direction
        body_pos = palm - body_rot @ item.handle_in_body
        grip_pos, grip_rot = item.grip_in_body
        return body_pos + body_rot @ grip_pos, body_rot @ grip_rot

    def _pre_handover(self, pos: np.ndarray, rot: np.ndarray) -> np.ndarray:
        """Joint goal short of (and above) the tool pose ``pos, rot`` along the handle."""
        handle_dir = rot[:, 0]  # tool x = instrument handle direction
        c = self.config
        back = pos - c.pre_handover_distance * handle_dir + np.array([0, 0, c.pre_handover_height])
        return self._solve(back, rot)

    def _start_return(self, t: float) -> None:
        self._move(t, Phase.RETURN, self._above(self.held.slot_grip))

    def _follow_hand(self, t: float) -> None:
        if self._presented_at is None or np.linalg.norm(
                self.handover_target - self._presented_at) <= self.config.retarget_distance:
            return
        self._move(t, Phase.TO_HANDOVER, self._solve(*self._tcp_for_handover(
            self.held, self.handover_target)))
        self._presented_at = self.handover_target.copy()

    def _leg_done(self, t: float) -> None:
        ph, c = self._leg.phase, self.config
        if ph == Phase.TO_SLOT:
            self._move(t, Phase.DESCEND, self._solve(*self._grip_now(self.job)))
        elif ph == Phase.DESCEND:
            tcp = self.data.site_xpos[self.arm.tcp_site]
            if np.linalg.norm(tcp - self.data.site_xpos[self.job.grip_site]) <= c.grasp_tolerance:
                weld_attach(self.model, self.data, self.job.weld)
                self.held = self.job
                self._dwell(t, Phase.GRASP)
            else:  # not there yet (servo lag or the instrument moved): aim again
                self._move(t, Phase.DESCEND, self._solve(*self._grip_now(self.job)))
        elif ph == Phase.GRASP:
            self._move(t, Phase.LIFT, self._lift_goal)
        elif ph == Phase.LIFT:
            if self.held is not None and self.held is self.job:
                pos, rot = self._tcp_for_handover(self.held, self.handover_target)
                self._move(t, Phase.TRANSIT, self._pre_handover(pos, rot))
            elif self.held is not None:  # a different instrument was asked for meanwhile
                self._start_return(t)
            elif self.job is not None:
                self._move(t, Phase.TO_SLOT, self._above_slot(self.job))
            else:
                self._move(t, Phase.HOME, self.home_q)
        elif ph == Phase.TRANSIT:
            self._presented_at = self.handover_target.copy()
            self._move(t, Phase.TO_HANDOVER, self._solve(*self._tcp_for_handover(
                self.held, self._presented_at)))
        elif ph == Phase.TO_HANDOVER:
            self._set_leg(t, _Leg(Phase.PRESENT))
        elif ph == Phase.PREPARE:
            self._set_leg(t, _Leg(Phase.READY))
        elif ph == Phase.RELEASE:
            pos, rot = self.ik.forward(self.traj.goal)
            self._move(t, Phase.RETREAT, self._pre_handover(pos, rot))
        elif ph in (Phase.RETREAT, Phase.HOME):
            if self.job is not None:
                self._move(t, Phase.TO_SLOT, self._above_slot(self.job))
            elif ph == Phase.RETREAT:
                self._move(t, Phase.HOME, self.home_q)
            else:
                self._set_leg(t, _Leg(Phase.IDLE))
        elif ph == Phase.RETURN:
            self._move(t, Phase.PLACE, self._solve(*self.held.slot_grip))
        elif ph == Phase.PLACE:
            weld_detach(self.data, self.held.weld)
            self._dwell(t, Phase.UNGRASP)
        elif ph == Phase.UNGRASP:
            self.held = None
            self._move(t, Phase.LIFT, self._lift_goal)
