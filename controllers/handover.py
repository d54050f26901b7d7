"""The scrub-nurse motion: fetch an instrument from its tray slot, stage it, present it handle first.

A fetch runs through these phases (:class:`Phase`), each a jerk-limited joint move to an IK goal,
a dwell, or a hold:

    idle -> to_slot (above the slot) -> descend (tool face on the instrument) -> grasp (magnet on)
    -> lift -> transit (to the staging pose, short of the surgeon's hand)
    -> staged (holding there, out of the surgeon's way, until presented)
    -> to_handover (handle into the palm) -> present (following the hand) -> release (magnet off,
    the surgeon's hand holds it) -> retreat -> home -> idle

and putting an instrument down (cancel, a different instrument requested while one is held, or
``park``):

    return (above where it goes) -> place -> ungrasp (magnet off) -> lift -> (to_slot of the next
    instrument | home)

Where it goes (the cheap swap, issue 13 item 3): with spare spots (``spares``, on the spare tray
beside the handover point), an instrument put down on the way to another one goes to whichever
of its own slot and the free spare spots makes the shorter path on to the next instrument; a
``park`` sets it on a spare spot; a cancel puts it back in its slot. Instruments are fetched from
wherever they rest.

Every transition taken when a leg ends is one row of :data:`TRANSITIONS` (from phase, condition,
to phase, goal, effect, blended); the commands below only set the job and re-plan the leg in
progress.

Commands while busy (this is what the environment's actions map to):
- ``fetch(item)``: fetch and present. For the instrument already being fetched or held: it is
  presented (at once if staged, on arrival otherwise). While moving to another slot
  empty-handed: re-planned to the new slot. While holding another instrument: that one is put
  back first. During release, retreat or the lift after putting one back: when that motion ends.
- ``stage(item)``: the same as ``fetch`` but the instrument waits at the staging pose
  (``staged``) until ``present()``; for the instrument already being fetched it changes nothing.
- ``present()``: present the held or fetched instrument (from ``staged`` at once).
- ``cancel()``: a held instrument is put back, then home; empty-handed, straight home (after
  lifting clear of the tray when it was descending).
- ``park(item)``: fetch ``item`` (or take the held one) and set it down on the free spare spot
  nearest to the arm, then go home (the runner-up guess waits beside the hand). A fetch or stage
  of another instrument meanwhile lets it be parked first; one of ``item`` takes it to the hand.
- ``prepare(slot)``: pre-positioning. An empty-handed arm with no job (idle, going home, or
  already prepared) moves above ``slot`` and waits there (``prepare -> ready``), so that a
  fetch that follows starts close to the tray; anything else ignores it.

Motion (issue 13, item 2): free-space legs use the trajectory's limits (the full UR5e limits by
default); a leg whose tool path comes within ``near_hand_distance`` of the surgeon's hand is
time-scaled so that the tool (and the handle it carries) moves at most ``near_hand_speed`` there;
legs that need not stop at their goal (``blended`` rows) hand over to the next leg
``blend_s`` before they end, so the arm flows through the waypoint. In ``present`` the arm
tracks the palm (re-planned whenever the hand has moved ``retarget_distance``) without leaving
``present``.

Grasping is a weld equality constraint between the magnet and the instrument (an electromagnetic
gripper), switched on only when the tool face is within ``grasp_tolerance`` of the instrument's
grip site; the instrument then follows the tool physically. Handover is the same for the
surgeon's hand (:func:`controllers.weld.weld_attach`, used by the environment).

Units: metres, radians, seconds (simulation clock).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from typing import Callable, NamedTuple

import mujoco
import numpy as np

from controllers.ik import ArmIK, UnreachableTargetError
from controllers.trajectory import JointTrajectory
from controllers.weld import weld_attach, weld_detach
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
    STAGED = 16


PHASE_NAMES: tuple[str, ...] = tuple(p.name.lower() for p in Phase)
_DWELLS = (Phase.GRASP, Phase.RELEASE, Phase.UNGRASP)
_HOLDS = (Phase.IDLE, Phase.READY, Phase.STAGED, Phase.PRESENT)
# Empty-handed phases in which the separation guard moves the arm out of the surgeon's way.
_YIELDING = (Phase.RELEASE, Phase.RETREAT, Phase.HOME, Phase.PREPARE, Phase.READY, Phase.IDLE,
             Phase.TO_SLOT)
# Holding an instrument in these, it is put down when the leg ends: already on its way down, or
# still grasping or lifting it clear of the tray (a put-down started there would drag it).
_PUTTING_DOWN = (Phase.RETURN, Phase.PLACE, Phase.UNGRASP, Phase.GRASP, Phase.LIFT)
# Legs that end above a tray, or (home, after a cancel) may start there: they must not pass
# lower than ``approach_dip`` below their goal and their start.
_NO_SAG = (Phase.TO_SLOT, Phase.RETURN, Phase.PREPARE, Phase.HOME)
# How far above such a goal the leg's first part is taken when the direct one sags (m, tried in
# turn): a switch while coming down at full speed needed 15 cm; from some states none helps,
# and the leg in progress is finished first instead.
_VIA_RISES = (0.05, 0.1, 0.15, 0.2, 0.3)
# Phases in which the arm waits (for the surgeon or a command) rather than works.
WAITING_PHASES = (Phase.IDLE, Phase.READY, Phase.STAGED)


SPOT_RADIUS = 0.03  # m: an instrument whose body is this close (horizontally) to a spare spot is on it


def on_spots(positions: np.ndarray, spots: np.ndarray) -> np.ndarray:
    """(n, S) bool: instrument body ``positions`` (n, 3) lying on spare ``spots`` (S, 3), m."""
    gap = np.linalg.norm(np.asarray(positions)[:, None, :2] - np.asarray(spots)[None, :, :2], axis=-1)
    return gap <= SPOT_RADIUS


def _as_slice(index: np.ndarray):
    index = np.asarray(index)
    if index.size and np.array_equal(index, np.arange(index[0], index[0] + index.size)):
        return slice(int(index[0]), int(index[0]) + index.size)
    return index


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

    @property
    def handle_in_tool(self) -> np.ndarray:
        """The handle point in the tool frame while held (the tool frame is the grip site's)."""
        pos, rot = self.grip_in_body
        return rot.T @ (np.asarray(self.handle_in_body) - pos)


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
    """Geometry and timing of the fetch-and-present motion (m, s, m/s)."""

    # Home: tool 0.5 m above the pedestal's front, pointing down, elbow up.
    home_q: tuple[float, ...] = (-2.01, -2.25, 1.82, -1.14, -1.571, -2.01)
    approach_height: float = 0.03  # above the grip site for approach and lift (issue 13: 3 cm)
    # A leg to a point above a slot may pass this far below it at most: a blend across the tray
    # sags ~5 mm, but a re-plan from a fast move (a fetch switched on the way to another slot)
    # can sag onto the tray, since ruckig's synchronised profile from a moving state strays far
    # from the joint segment; such a leg goes through a point higher above its goal first (or
    # the end of the leg in progress), see HandoverController._plan.
    approach_dip: float = 0.01
    pre_handover_distance: float = 0.03  # retreat short of the handover pose, along the handle
    pre_handover_height: float = 0.01  # retreat above the handover pose
    # The staging pose: this far short of the handover pose along the handle and above it, so the
    # instrument waits outside near_hand_distance of the palm and above the surgeon's forearm
    # (at 6 cm and 3 cm the forearm ran into the waiting arm in 78 frames of 12 procedures).
    stage_distance: float = 0.15
    stage_height: float = 0.10
    # ... and while the surgeon's open hand is held out and waiting (``hand_out``, what the
    # robot's camera sees) it waits this close instead, so that presenting takes a short move.
    poised_distance: float = 0.06
    poised_height: float = 0.03
    max_replan_turn: float = 0.8  # rad: a poised re-plan turning any joint further is not taken
    # The handle is laid across the palm (perpendicular to the forearm), not along the line from
    # the arm's base, when the hand's pose is known.
    handle_across_palm: bool = True
    # After a release the magnet leaves straight up: the hand closes round the handle below it
    # and the surgeon's forearm follows the hand back, under and behind the tool.
    retreat_height: float = 0.12
    retreat_distance: float = 0.0  # and back along the handle (0: straight up)
    # Separation guard: an arm presenting, or empty-handed (releasing, retreating, going home or
    # to the tray), that finds the surgeon's arm within guard_distance of its wrist or gripper
    # moves away from it, up and out, by guard_step beyond that distance (presenting: it holds
    # the handle out higher); the person's geoms are given to the controller.
    guard_distance: float = 0.05
    guard_step: float = 0.05
    guard_wait: float = 1.0  # s the guard's retreat waits at most while the arm stays close
    grasp_tolerance: float = 0.01  # between tool face and grip site to switch the magnet on
    dwell: float = 0.05  # magnet switching (grasp, release, ungrasp): an electromagnet's ~50 ms
    retarget_distance: float = 0.01  # the hand's movement that re-plans the presentation
    # The handle is held this far above the palm: the hand closes up onto it, and the magnet
    # stays clear of the glove and the forearm.
    handover_clearance: float = 0.07
    # Cartesian speed limit beside a person (issue 13: 0.25 m/s within 10 cm of the hand); legs
    # are planned to speed_margin of it, leaving room for the servos' tracking error.
    near_hand_distance: float = 0.10
    near_hand_speed: float = 0.25
    speed_margin: float = 0.88
    brake_margin: float = 0.02  # legs are planned against a zone this much wider
    # ... and wider still by the hand's speed times this (s): a hand coming towards a moving tool
    # must find it slow already (speed and separation monitoring, as in ISO/TS 15066).
    hand_anticipation_s: float = 0.3
    # a presentation does not chase a palm moving faster than near_hand_speed, unless it has not
    # moved for this long (s; it is posed once a 50 ms cue frame); the palm's first move after
    # such a pause is timed over this long
    hand_still_s: float = 0.1
    speed_check_dt: float = 0.02  # s between the samples a planned leg is checked at
    blend_s: float = 0.08  # a blended leg hands over this long before it ends (0: always stop)

    def __post_init__(self) -> None:
        if len(self.home_q) != 6 or not all(np.isfinite(self.home_q)):
            raise ConfigError(f"HandoverConfig.home_q must be 6 finite angles, got {self.home_q}")
        for name in ("approach_height", "pre_handover_distance", "grasp_tolerance", "dwell",
                     "max_replan_turn",
                     "retarget_distance", "stage_distance", "near_hand_distance", "retreat_height",
                     "guard_distance", "guard_step", "guard_wait",
                     "near_hand_speed", "speed_check_dt", "hand_still_s"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"HandoverConfig.{name} must be > 0, got {getattr(self, name)}")
        for name in ("pre_handover_height", "handover_clearance", "stage_height", "blend_s",
                     "retreat_distance", "hand_anticipation_s", "poised_distance", "poised_height",
                     "brake_margin", "approach_dip"):
            if not getattr(self, name) >= 0:
                raise ConfigError(f"HandoverConfig.{name} must be >= 0, got {getattr(self, name)}")
        if not 0.0 < self.speed_margin <= 1.0:
            raise ConfigError(f"HandoverConfig.speed_margin must lie in (0, 1], got {self.speed_margin}")


@dataclass
class PhaseChange:
    """One entry of the controller's phase log."""

    time: float  # s
    phase: Phase
    item: str | None  # instrument carried or fetched, if any


class Transition(NamedTuple):
    """One row of the phase machine: when leg ``source`` ends and ``when`` holds, go to ``target``.

    ``goal`` gives the joint goal of a move (None for a dwell or a hold), ``effect`` runs first
    (magnet on/off), ``blended`` lets the arm flow into the next leg without stopping.
    """

    source: Phase
    when: Callable[["HandoverController"], bool]
    target: Phase
    goal: Callable[["HandoverController"], np.ndarray] | None = None
    effect: Callable[["HandoverController"], None] | None = None
    blended: bool = False


def _always(c: "HandoverController") -> bool:
    return True


def _at_grip(c: "HandoverController") -> bool:
    tcp = c.data.site_xpos[c.arm.tcp_site]
    return bool(np.linalg.norm(tcp - c.data.site_xpos[c.job.grip_site]) <= c.config.grasp_tolerance)


def _holding_job(c: "HandoverController") -> bool:
    return c.held is not None and c.held is c.job


def _holding_other(c: "HandoverController") -> bool:
    return c.held is not None


def _has_job(c: "HandoverController") -> bool:
    return c.job is not None


def _grasp(c: "HandoverController") -> None:
    weld_attach(c.model, c.data, c.job.weld)
    c.held = c.job


def _let_go(c: "HandoverController") -> None:
    weld_detach(c.data, c.held.weld)


def _dropped(c: "HandoverController") -> None:
    if c.held is c._parking and c.held is c.job:  # a park is done
        c.job = None
    c.held = None
    c._parking = None


def _parking(c: "HandoverController") -> bool:
    return c.held is not None and c.held is c._parking


# The whole phase machine: rows are tried in order for the leg that just ended.
TRANSITIONS: tuple[Transition, ...] = (
    Transition(Phase.TO_SLOT, _always, Phase.DESCEND, lambda c: c._solve(*c._grip_now(c.job))),
    Transition(Phase.DESCEND, _at_grip, Phase.GRASP, effect=_grasp),
    # not there yet (servo lag, or the instrument moved): aim again
    Transition(Phase.DESCEND, _always, Phase.DESCEND, lambda c: c._solve(*c._grip_now(c.job))),
    Transition(Phase.GRASP, _always, Phase.LIFT, lambda c: c._lift_goal),
    Transition(Phase.LIFT, _parking, Phase.RETURN, lambda c: c._return_goal(), blended=True),
    Transition(Phase.LIFT, _holding_job, Phase.TRANSIT, lambda c: c._stage_goal(), blended=True),
    # a different instrument was asked for meanwhile: put this one back
    Transition(Phase.LIFT, _holding_other, Phase.RETURN, lambda c: c._return_goal(), blended=True),
    Transition(Phase.LIFT, _has_job, Phase.TO_SLOT, lambda c: c._above_slot(c.job), blended=True),
    Transition(Phase.LIFT, _always, Phase.HOME, lambda c: c.home_q, blended=True),
    Transition(Phase.TRANSIT, lambda c: c.present_wanted, Phase.TO_HANDOVER,
               lambda c: c._handover_goal(), blended=True),
    Transition(Phase.TRANSIT, _always, Phase.STAGED),
    Transition(Phase.TO_HANDOVER, _always, Phase.PRESENT, effect=lambda c: c._mark_presented()),
    Transition(Phase.PREPARE, _always, Phase.READY),
    Transition(Phase.RELEASE, _always, Phase.RETREAT, lambda c: c._retreat_goal()),
    Transition(Phase.RETREAT, _has_job, Phase.TO_SLOT, lambda c: c._above_slot(c.job), blended=True),
    Transition(Phase.RETREAT, _always, Phase.HOME, lambda c: c.home_q, blended=True),
    Transition(Phase.HOME, _has_job, Phase.TO_SLOT, lambda c: c._above_slot(c.job)),
    Transition(Phase.HOME, _always, Phase.IDLE),
    Transition(Phase.RETURN, _always, Phase.PLACE, lambda c: c._solve(*c._put_down)),
    Transition(Phase.PLACE, _always, Phase.UNGRASP, effect=_let_go),
    Transition(Phase.UNGRASP, _always, Phase.LIFT, lambda c: c._lift_goal, effect=_dropped),
)
_ROWS: dict[Phase, tuple[Transition, ...]] = {
    p: tuple(r for r in TRANSITIONS if r.source == p) for p in Phase}


class HandoverController:
    """The fetch-stage-present state machine driving the arm's servos in a room model.

    Call :meth:`control` before every physics step: it advances the phases and writes the
    servo set-points. ``handover_target`` (set by the caller) is where the handle should go: the
    surgeon's palm, in world coordinates. With ``hand_site`` (the palm's site in the room
    model) the controller also keeps the speed limit against the hand itself, and records the
    peak tool speed near it (``max_speed_near_hand``, m/s). ``spares``: (S, 3) world positions
    where an instrument's body may be set down (spare spots, at its resting height), with
    ``items`` every instrument that could occupy one. ``shoulder``: the surgeon's shoulder
    (world, m), from which a hand not yet at the handover point will reach it.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, arm: ArmBinding, ik: ArmIK,
                 trajectory: JointTrajectory, config: HandoverConfig = HandoverConfig(),
                 hand_site: int | None = None, guard: tuple | None = None,
                 spares: np.ndarray | None = None, items: tuple[Item, ...] = (),
                 shoulder: np.ndarray | None = None):
        self.model, self.data, self.arm = model, data, arm
        self.ik, self.traj, self.config = ik, trajectory, config
        self.hand_site = hand_site
        # the servos' ctrl entries, as slices where they are contiguous (every physics step writes them)
        self._position_ctrl = _as_slice(arm.position_actuators)
        self._velocity_ctrl = _as_slice(arm.velocity_actuators)
        # (the tool's geom ids, the person's geom ids) for the separation guard; None: no guard
        self._guard_pairs = None if guard is None else \
            [(int(a), int(b)) for a in guard[0] for b in guard[1]]
        self._fromto = np.zeros(6)
        self.shoulder = None if shoulder is None else np.asarray(shoulder, dtype=float).reshape(3)
        self.spares = np.zeros((0, 3)) if spares is None else np.asarray(spares, dtype=float).reshape(-1, 3)
        self._items = tuple(items)
        if len(self.spares) and not self._items:
            raise InputError("HandoverController: spare spots need the items that could occupy them")
        self.home_q = np.asarray(config.home_q, dtype=float)
        self.handover_target = np.zeros(3)
        # Set by the caller each step: the surgeon's open hand is held out, waiting (the staged
        # instrument then waits at the poised pose)
        self.hand_out = False
        self.reset(0.0)

    # ------------------------------------------------------------------ state
    def reset(self, t: float) -> None:
        """Put the arm at home, at rest, holding nothing (also sets qpos)."""
        self.data.qpos[self.arm.qpos_adr] = self.home_q
        self.data.qvel[self.arm.dof_adr] = 0.0
        self.traj.hold(t, self.home_q)
        self.job: Item | None = None  # the instrument to fetch (and stage or present)
        self.held: Item | None = None  # the instrument on the magnet
        self.present_wanted = False  # the job goes on to the hand (else it waits staged)
        self._parking: Item | None = None  # this instrument goes to a spare spot when put down
        self._put_down: tuple[np.ndarray, np.ndarray] | None = None  # grip pose it is put down at
        self._poised = False  # the staging goal is the poised pose (the hand was out)
        self._phase = Phase.IDLE
        self._dwell_end = 0.0
        self._then: np.ndarray | None = None  # the rest of a leg split at the zone near the hand
        self._then_blend = False
        self._no_sag = False  # the current leg must not sag onto a tray (``_NO_SAG``)
        self._planned_hand = np.zeros(3)
        self._present_rot = np.eye(3)
        self._presented_at: np.ndarray | None = None
        self._settled = b""  # a target (bytes) found within retarget_distance of the presentation
        self._lift_goal = self.home_q.copy()
        self.log: list[PhaseChange] = [PhaseChange(t, Phase.IDLE, None)]
        self._at_rest = False
        self.max_speed_near_hand = 0.0  # m/s, tool centre point within reach of the palm
        self.max_handle_speed_near_hand = 0.0  # m/s, a carried handle within reach of the palm
        self._last_points: tuple[np.ndarray, np.ndarray] | None = None
        self._last_t = t
        self._last_held: Item | None = None
        self._next_speed_check = t  # the peak speeds (and the guard) are sampled every speed_check_dt
        # end of the guard's last move away from the surgeon (-inf: none since the last retreat)
        self._yield_end = -np.inf
        self.clearance = np.inf  # m, tool to the surgeon's arm at the last check (guard only)
        self.guard_moves = 0  # how often the guard moved the arm away this episode
        self._palm_seen = b""  # the palm's position at the last check against the plan (bytes)
        self._palm_last: tuple[float, np.ndarray, bytes] | None = None  # (time s, position m, bytes)
        self._palm_far = b""  # a palm found out of the tool's reach ...
        self._next_hand_check = 0.0  # ... is checked again from this time (s)
        self.hand_speed = 0.0  # m/s, the palm's speed between its last two poses
        self._write_ctrl(t)

    @property
    def phase(self) -> Phase:
        return self._phase

    @property
    def busy(self) -> bool:
        return self._phase != Phase.IDLE

    @property
    def presenting(self) -> Item | None:
        """The instrument held out at the surgeon's hand, if any."""
        return self.held if self._phase == Phase.PRESENT else None

    # ------------------------------------------------------------------ commands
    def fetch(self, t: float, item: Item) -> None:
        """Fetch ``item`` and present it (see the module docstring for commands while busy)."""
        if item is self.held or item is self.job:  # already on it: present it (staged: at once)
            self._resume(t, item)
            self.present(t)
            return
        self.present_wanted = True
        self._new_job(t, item)

    def stage(self, t: float, item: Item) -> None:
        """Fetch ``item`` to the staging pose and hold it there until :meth:`present`."""
        if item is self.held or item is self.job:
            self._resume(t, item)
            return
        self.present_wanted = False
        self._new_job(t, item)

    def present(self, t: float) -> bool:
        """Present the held or fetched instrument; False (nothing changes) if there is none."""
        if self.job is None:
            return False
        self.present_wanted = True
        if self._phase == Phase.STAGED:
            self._move(t, Phase.TO_HANDOVER, self._handover_goal())
        return True

    def cancel(self, t: float) -> None:
        """Give up the current job: put a held instrument back, then go home."""
        self.job = None
        self._parking = None
        self.present_wanted = False
        ph = self._phase
        if self.held is not None:
            if ph not in _PUTTING_DOWN:
                self._move(t, Phase.RETURN, self._return_goal())
        elif ph in (Phase.TO_SLOT, Phase.PREPARE, Phase.READY):
            self._move(t, Phase.HOME, self.home_q)
        elif ph == Phase.DESCEND:
            self._move(t, Phase.LIFT, self._lift_goal)

    def prepare(self, t: float, near: Item) -> bool:
        """Pre-position above ``near``'s slot if the arm is free; True if it moves (or is there)."""
        ph = self._phase
        if self.held is not None or self.job is not None or ph not in (
                Phase.IDLE, Phase.HOME, Phase.PREPARE, Phase.READY):
            return False
        if ph == Phase.IDLE or ph == Phase.HOME:
            self._move(t, Phase.PREPARE, self._above(near.slot_grip))
        return True

    def park(self, t: float, item: Item) -> bool:
        """Set ``item`` down on the free spare spot nearest the arm; False (nothing changes) if
        no spot is free or ``item`` is being presented or handed over."""
        if not self._free_spares(item) or (item is self.held and self._phase in (
                Phase.TO_HANDOVER, Phase.PRESENT)):
            return False
        self._parking = item
        self.present_wanted = False
        if item is self.held:
            self.job = item
            if self._phase not in _PUTTING_DOWN:
                self._move(t, Phase.RETURN, self._return_goal())
        elif item is not self.job:
            self._new_job(t, item)
        return True

    def release(self, t: float) -> Item:
        """The surgeon's hand has the presented instrument: magnet off, then retreat."""
        item = self.presenting
        if item is None:
            raise InputError("release: the arm is not presenting an instrument")
        weld_detach(self.data, item.weld)
        self.held = None
        self.job = None
        self.present_wanted = False
        self._dwell(t, Phase.RELEASE)
        return item

    def check_reach(self, target) -> None:
        """Raise :class:`UnreachableTargetError`, naming the instrument and the pose, unless every
        kind of ``items`` can be staged, poised and presented with the palm at ``target`` (world,
        m). Each pose is solved from home, the fallback of every solve in an episode: a pose
        found from there is never out of reach later."""
        c = self.config
        for item in {it.kind: it for it in self._items}.values():
            pos, rot = self._tcp_for_handover(item, np.asarray(target, dtype=float))
            for name, distance, height in (("staging", c.stage_distance, c.stage_height),
                                           ("poised", c.poised_distance, c.poised_height),
                                           ("handover", 0.0, 0.0)):
                tool = pos - distance * rot[:, 0] + np.array([0.0, 0.0, height])
                try:
                    self.ik.solve(tool, rot, self.home_q)
                except UnreachableTargetError as err:
                    raise UnreachableTargetError(f"the {name} pose of the {item.kind}: {err}") from None

    # ------------------------------------------------------------------ per physics step
    def control(self, t: float) -> None:
        """Advance the phase machine to time ``t`` (s) and write the servo set-points."""
        if self.hand_site is not None and t >= self._next_speed_check:
            self._watch_speed(t)
            if self._guard_pairs is not None:
                self.clearance = self._clearance()
                if t >= self._yield_end and (self._phase == Phase.PRESENT or (
                        self._phase in _YIELDING and self.held is None)):
                    self._guard(t)
        ph = self._phase
        if self.hand_site is not None and not self._at_rest and ph not in _DWELLS and self._hand_moved(t):
            # the hand moved since this leg was planned: plan it again against where it is now
            self._plan(t, self.traj.goal if self._then is None else self._then)
        if self._then is not None and self.traj.end_time - t <= (self.config.blend_s if self._then_blend else 0.0):
            self._plan_limited(t, self._then)  # the second part of a split leg
        if ph in _DWELLS:
            if t >= self._dwell_end:
                self._leg_done(t)
        elif ph == Phase.PRESENT:
            self._follow_hand(t)
        elif ph == Phase.STAGED and self.hand_out != self._poised:
            self._poise(t)
        elif ph not in _HOLDS and self._then is None:
            remaining = self.traj.end_time - t
            # the guard's retreat waits where it is while the surgeon's arm is still close (for
            # guard_wait at most: a surgeon who stays there must not block the next fetch)
            crowded = ph == Phase.RETREAT and t < self._yield_end + self.config.guard_wait \
                and self.clearance < 2.0 * self.config.guard_distance
            if not crowded and (remaining <= 0.0 or (
                    remaining <= self.config.blend_s and self._next_row().blended)):
                self._leg_done(t)
        if not self._at_rest:
            self._write_ctrl(t)

    # ------------------------------------------------------------------ internals
    def _new_job(self, t: float, item: Item) -> None:
        self.job = item
        ph = self._phase
        if self.held is not None:
            if ph not in _PUTTING_DOWN:
                self._move(t, Phase.RETURN, self._return_goal())
        elif ph in (Phase.IDLE, Phase.HOME, Phase.TO_SLOT, Phase.PREPARE, Phase.READY):
            self._move(t, Phase.TO_SLOT, self._above_slot(item))
        elif ph == Phase.DESCEND:
            self._move(t, Phase.LIFT, self._lift_goal)
        # release, retreat, ungrasp, lift: the job starts when that leg ends

    def _resume(self, t: float, item: Item) -> None:
        """The job is ``item`` again; an instrument on its way back to its slot turns round."""
        self.job = item
        if self._parking is item:
            self._parking = None
        if item is self.held and self._phase in (Phase.RETURN, Phase.PLACE):
            self._move(t, Phase.LIFT, self._lift_goal)

    def _write_ctrl(self, t: float) -> None:
        q, v = self.traj.setpoint(t)
        self.data.ctrl[self._position_ctrl] = q
        self.data.ctrl[self._velocity_ctrl] = v
        # at rest the set-points stay constant: skip re-writing them every physics step
        self._at_rest = self.traj.finished(t)

    def _set_phase(self, t: float, phase: Phase) -> None:
        self._phase = phase
        carried = self.held or self.job
        self.log.append(PhaseChange(t, phase, carried.name if carried else None))

    def _move(self, t: float, phase: Phase, goal) -> None:
        goal = np.asarray(goal, dtype=float)
        if phase in (Phase.TO_SLOT, Phase.RETURN):
            self._lift_goal = goal  # where to lift back to after descend / place
        self._no_sag = phase in _NO_SAG
        self._plan(t, goal)
        self._at_rest = False
        self._set_phase(t, phase)

    def _dwell(self, t: float, phase: Phase) -> None:
        self._dwell_end = t + self.config.dwell
        self._set_phase(t, phase)

    def _next_row(self) -> Transition:
        return next(r for r in _ROWS[self._phase] if r.when(self))

    def _leg_done(self, t: float) -> None:
        if self._phase == Phase.RETREAT:
            self._yield_end = -np.inf  # a guard's retreat is over
        row = self._next_row()
        if row.effect is not None:
            row.effect(self)
        if row.goal is not None:
            self._move(t, row.target, row.goal(self))
        elif row.target in _DWELLS:
            self._dwell(t, row.target)
        else:
            self._set_phase(t, row.target)

    # ------------------------------------------------------------------ the speed limit near the hand
    def _hands(self) -> np.ndarray:
        """Where the surgeon's hand is: the palm when its site is known, else the target."""
        if self.hand_site is None:
            return self.handover_target[None]
        return self.data.site_xpos[self.hand_site][None].copy()

    def _hand_moved(self, t: float) -> bool:
        """The palm moved by ``retarget_distance`` since the leg was planned, within reach of it."""
        palm = self.data.site_xpos[self.hand_site]
        # the figure is posed once a cue frame, not every physics step: a palm that has not moved
        # since it was last found close to the plan's needs no check, one out of reach a check
        # every speed_check_dt (the tool covers a few cm of the 0.3 m margin in that time)
        seen = palm.tobytes()
        if seen == self._palm_seen or (seen == self._palm_far and t < self._next_hand_check):
            return False
        self._track_hand(palm)
        if np.linalg.norm(palm - self._planned_hand) <= self.config.retarget_distance:
            self._palm_seen = seen
            return False
        reach = self.config.near_hand_distance + self.config.brake_margin + 0.3
        if np.linalg.norm(palm - self.data.site_xpos[self.arm.tcp_site]) < reach:
            return True
        self._palm_far, self._next_hand_check = seen, t + self.config.speed_check_dt
        return False

    def _track_hand(self, palm: np.ndarray) -> None:
        """The palm's speed (m/s) between the last two poses it was seen in; after a pause
        longer than ``hand_still_s`` the move is taken over ``hand_still_s`` (a hand that starts
        off is not read as slow because it rested before)."""
        if self._palm_last is not None and palm.tobytes() == self._palm_last[2]:
            return
        t = float(self.data.time)
        if self._palm_last is not None and t > self._palm_last[0]:
            dt = min(t - self._palm_last[0], self.config.hand_still_s)
            self.hand_speed = float(np.linalg.norm(palm - self._palm_last[1])) / dt
        self._palm_last = (t, palm.copy(), palm.tobytes())

    def _tool_points(self, qs: np.ndarray) -> np.ndarray:
        """(n, 1 or 2, 3): tool centre point and, while holding, the carried handle, at joint
        vectors ``qs`` (n, 6)."""
        pos, rot = self.ik.forward_many(qs)
        if self.held is None:
            return pos[:, None]
        return np.stack([pos, pos + rot @ self.held.handle_in_tool], axis=1)

    def _plan(self, t: float, goal: np.ndarray) -> None:
        """Plan a leg to ``goal`` (:meth:`_plan_limited`). A leg of ``_NO_SAG`` (``_no_sag``)
        passes at most ``approach_dip`` below its goal and its start: one that would pass lower
        goes first to a point straight above ``goal`` (raised by each of
        ``_VIA_RISES`` in turn) or else to the end of the leg in progress, and blends from there
        into the move onto ``goal``; when none stays clear, the one that passes highest."""
        if not self._no_sag:
            self._plan_limited(t, goal)
            return
        pos, rot = self.ik.forward(goal)
        floor = min(pos[2], self.ik.forward(self.traj.sample(t)[0])[0][2]) - self.config.approach_dip
        # the rest of a leg in progress was clear when it was planned
        kept = None if self.traj.finished(t) or np.allclose(self.traj.goal, goal) else self.traj.goal
        best, best_first = -np.inf, goal
        for first in self._first_parts(goal, pos, rot, kept):
            self._plan_limited(t, first, split=first is goal)
            if first is not goal:
                self._then, self._then_blend = goal, True
            lowest = self._lowest(t)
            if lowest >= floor:
                return
            if lowest > best:
                best, best_first = lowest, first
        self._plan_limited(t, best_first, split=best_first is goal)
        if best_first is not goal:
            self._then, self._then_blend = goal, True

    def _first_parts(self, goal: np.ndarray, pos: np.ndarray, rot: np.ndarray, kept):
        """Where a leg to ``goal`` that must not sag may go first (:meth:`_plan`): ``goal`` itself,
        points straight above it, the end of the leg in progress (``kept``, None: none)."""
        yield goal
        for rise in _VIA_RISES:
            try:
                yield self._solve(pos + np.array([0.0, 0.0, rise]), rot)
            except UnreachableTargetError:
                break
        if kept is not None:
            yield kept

    def _lowest(self, t: float) -> float:
        """The tool centre point's lowest height (m, world) on the trajectory from ``t`` on."""
        n = max(2, int(math.ceil((self.traj.end_time - t) / self.config.speed_check_dt)) + 1)
        qs = np.array([self.traj.setpoint(s)[0] for s in np.linspace(t, self.traj.end_time, n)])
        return float(self.ik.forward_many(qs)[0][:, 2].min())

    def _plan_limited(self, t: float, goal: np.ndarray, split: bool = True) -> None:
        """Plan to ``goal`` keeping the speed limit near the hand.

        A leg that only leaves the zone near the hand (or only enters it) is split at the zone's
        edge: the part inside is time-scaled, the part outside runs at full speed, the second
        part following the first without a stop (``_then``). A leg that passes through the zone
        is time-scaled as a whole.
        """
        c = self.config
        limit = c.near_hand_speed * c.speed_margin
        hands = self._hands()
        self._planned_hand = hands[0]
        slow = 1.0
        q0, v0, a0 = self.traj.sample(t)
        self._then = None
        for _ in range(6):
            duration = self.traj.plan(t, q0, v0, a0, goal, slow)
            if duration < 1e-6:  # already there
                return
            n = max(2, int(math.ceil(duration / c.speed_check_dt)) + 1)
            times = np.linspace(t, t + duration, n)
            samples = [self.traj.setpoint(s) for s in times]
            qs = np.array([q for q, _ in samples])  # (n, 6) positions along the leg
            points = self._tool_points(qs)
            # planned against a zone wider by brake_margin: room to slow down for a hand coming closer
            zone = c.near_hand_distance + c.brake_margin + self.hand_speed * c.hand_anticipation_s
            near = np.min(np.linalg.norm(points[:, :, None] - hands[None, None], axis=-1),
                          axis=(1, 2)) <= zone
            if not near.any():
                return
            if split and slow == 1.0 and not near.all():
                inside = np.flatnonzero(near)
                first, last = int(inside[0]), int(inside[-1])
                if first == 0 and near[:last + 1].all():  # leaves the zone: slow part first
                    self._plan_limited(t, qs[last + 1], split=False)
                    self._then, self._then_blend = goal, True
                    return
                if last == n - 1 and near[first:].all() and first > 1:
                    # enters it: the fast part first, to rest at the zone's edge (no blend: the
                    # slow part must not start at the fast part's speed)
                    self.traj.plan(t, q0, v0, a0, qs[first - 1])
                    self._then, self._then_blend = goal, False
                    return
            seg_near = near[1:] | near[:-1]
            speed = np.max(np.linalg.norm(np.diff(points, axis=0), axis=-1), axis=1) / np.diff(times)
            peak = float(speed[seg_near].max())
            if peak <= limit:
                return
            # the fastest joint's share of its limit, scaled to bring the tool's peak to the limit
            used = float(np.max(np.abs(np.array([v for _, v in samples])) / self.traj.max_velocity))
            slow = float(np.clip(min(slow, used) * 0.97 * limit / peak, 0.02, 1.0))

    def _watch_speed(self, t: float) -> None:
        """Record the peak speeds within ``near_hand_distance`` of the palm: of the tool centre
        point (``max_speed_near_hand``) and of a carried instrument's handle
        (``max_handle_speed_near_hand``; it also moves when the surgeon's hand pushes it about
        on the magnet)."""
        d, held = self.data, self.held
        tcp = d.site_xpos[self.arm.tcp_site].copy()
        handle = tcp if held is None else \
            d.xpos[held.body] + d.xmat[held.body].reshape(3, 3) @ held.handle_in_body
        last, dt = self._last_points, t - self._last_t
        # a grasp or a release swaps the second point between the TCP and a handle: no speed there
        same = self._last_held is held
        self._last_points, self._last_t, self._last_held = (tcp, handle), t, held
        self._next_speed_check = t + self.config.speed_check_dt - 1e-9
        palm = d.site_xpos[self.hand_site]
        self._track_hand(palm)
        if last is None or dt <= 0 or not same:
            return
        r2 = self.config.near_hand_distance ** 2
        a, b = tcp - palm, handle - palm
        if a @ a <= r2:
            u = tcp - last[0]
            self.max_speed_near_hand = max(self.max_speed_near_hand, math.sqrt(u @ u) / dt)
        if held is not None and b @ b <= r2:
            w = handle - last[1]
            self.max_handle_speed_near_hand = max(self.max_handle_speed_near_hand, math.sqrt(w @ w) / dt)

    def _poise(self, t: float) -> None:
        """The hand came out (or went back): wait closer to it (or clear of it again), unless
        the pose is out of reach or on another arm configuration (a swing across the room)."""
        self._poised = self.hand_out
        try:
            goal = self._stage_goal()
        except UnreachableTargetError:
            return
        if np.max(np.abs(goal - self.traj.goal)) > self.config.max_replan_turn:
            return
        self._plan_limited(t, goal)
        self._at_rest = False

    def _clearance(self) -> float:
        """Distance (m) from the wrist and gripper to the surgeon's arm, up to 2 guard distances
        (inf beyond); the witness segment of the nearest pair is left in ``_fromto``."""
        c, m, d = self.config, self.model, self.data
        if np.linalg.norm(d.site_xpos[self.hand_site] - d.site_xpos[self.arm.tcp_site]) > 0.6:
            return np.inf  # the forearm is shorter than this: nothing of the arm is near the tool
        nearest, fromto = 2.0 * c.guard_distance, None
        for tool, person in self._guard_pairs:
            dist = mujoco.mj_geomDistance(m, d, tool, person, nearest, self._fromto)
            if dist < nearest:
                nearest, fromto = dist, self._fromto.copy()
        if fromto is None:
            return np.inf
        self._fromto[:] = fromto
        return float(nearest)

    def _guard(self, t: float) -> None:
        """Move away, up and out, from the surgeon's arm when it comes within ``guard_distance``
        of the tool (the phase becomes ``retreat``, which waits up to ``guard_wait`` while the
        arm stays close; what follows is what follows a retreat)."""
        c, d = self.config, self.data
        nearest = self.clearance
        if nearest >= c.guard_distance:
            return
        tcp = d.site_xpos[self.arm.tcp_site]
        # out horizontally, along the witness segment; it flips inside a penetration (and has no
        # direction at a touch): then away from the palm ...
        away = self._fromto[:3] - self._fromto[3:]
        away[2] = 0.0
        if nearest < 0 or away @ away < 1e-18:
            away = tcp - d.site_xpos[self.hand_site]
            away[2] = 0.0
        n = np.linalg.norm(away)
        direction = np.array([0.0, 0.0, 1.0]) + (away / n if n > 1e-9 else 0.0)  # ... and up
        direction /= np.linalg.norm(direction)
        _, rot = self.ik.forward(self.traj.sample(t)[0])
        try:
            goal = self._solve(tcp + (c.guard_distance - nearest + c.guard_step) * direction, rot)
        except UnreachableTargetError:
            return  # nowhere to go from here: carry on
        self.guard_moves += 1
        if self._phase == Phase.PRESENT:  # hold the handle out higher, still presenting
            self._plan_limited(t, goal)
            self._at_rest = False
        else:
            self._move(t, Phase.RETREAT, goal)
        self._yield_end = self.traj.end_time if self._then is None else t + 0.2

    # ------------------------------------------------------------------ goals
    def _solve(self, position, rotation) -> np.ndarray:
        return self.ik.solve(position, rotation, self.traj.goal, fallbacks=(self.home_q,))

    def _above(self, pose) -> np.ndarray:
        pos, rot = pose
        return self._solve(pos + np.array([0.0, 0.0, self.config.approach_height]), rot)

    def _above_slot(self, item: Item) -> np.ndarray:
        return self._above(self._grip_now(item))

    def _return_goal(self) -> np.ndarray:
        self._put_down = self._put_down_pose()
        return self._above(self._put_down)

    def _spare_grip(self, item: Item, spot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The grip-site pose of ``item`` resting on spare ``spot`` as it rests in its slot."""
        grip_pos, grip_rot = item.grip_in_body
        slot_pos, slot_rot = item.slot_grip
        body_rot = slot_rot @ grip_rot.T
        return spot + body_rot @ grip_pos, slot_rot.copy()

    def _free_spares(self, item: Item) -> list[int]:
        """Spare spots with no instrument other than ``item`` on them (:func:`on_spots`)."""
        others = [it.body for it in self._items if it is not item]
        taken = on_spots(self.data.xpos[others], self.spares).any(axis=0)
        return [s for s in range(len(self.spares)) if not taken[s]]

    def _put_down_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Where the held instrument goes: a spare spot when parking (the nearest free one); on
        the way to another instrument, whichever of its slot and the free spare spots makes the
        shorter path from the tool to there and on to that instrument; else its slot."""
        item, tcp = self.held, self.data.site_xpos[self.arm.tcp_site]
        spares = [self._spare_grip(item, self.spares[s]) for s in self._free_spares(item)]
        if self._parking is item and spares:
            return min(spares, key=lambda pose: np.linalg.norm(pose[0] - tcp))
        if self.job is None or self.job is item or not spares:
            return item.slot_grip
        nxt = self._grip_now(self.job)[0]
        return min([item.slot_grip] + spares,
                   key=lambda pose: np.linalg.norm(pose[0] - tcp) + np.linalg.norm(nxt - pose[0]))

    def _grip_now(self, item: Item) -> tuple[np.ndarray, np.ndarray]:
        return (self.data.site_xpos[item.grip_site].copy(),
                self.data.site_xmat[item.grip_site].reshape(3, 3).copy())

    def _handle_direction(self, palm: np.ndarray) -> np.ndarray:
        """Horizontal unit vector along which the handle points into the hand.

        From the arm's base towards the palm; with ``handle_across_palm`` and the hand's frame
        known, across the palm instead (perpendicular to the forearm, the instrument's body on
        the arm's side): the magnet then holds the instrument beside the hand, never above the
        wrist and forearm, which follow the hand back after the take. A hand still farther than
        ``near_hand_distance`` from ``palm`` (an instrument presented before the hand is there)
        will arrive with the forearm pointing from the shoulder to ``palm``: that direction is
        crossed instead of the forearm's present one (with ``shoulder`` known).
        """
        d = palm - self.arm.base_position
        d[2] = 0.0
        d /= max(np.linalg.norm(d), 1e-9)
        if not self.config.handle_across_palm or self.hand_site is None:
            return d
        hand = self.data.site_xpos[self.hand_site]
        if self.shoulder is not None and np.linalg.norm(hand - palm) > self.config.near_hand_distance:
            forearm = palm - self.shoulder
        else:
            forearm = self.data.site_xmat[self.hand_site].reshape(3, 3)[:, 0].copy()
        forearm[2] = 0.0
        n = np.linalg.norm(forearm)
        if n < 0.3:  # the forearm points steeply up or down: no horizontal direction to cross
            return d
        across = np.array([-forearm[1], forearm[0], 0.0]) / n
        return across if across @ d >= 0.0 else -across

    def _tcp_for_handover(self, item: Item, palm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tool pose that puts the item's handle just above ``palm``, lying flat, handle first."""
        d = self._handle_direction(palm)
        palm = palm + np.array([0.0, 0.0, self.config.handover_clearance])
        up = np.array([0.0, 0.0, 1.0])
        body_rot = np.column_stack([np.cross(d, up), d, up])  # body y = handle direction
        body_pos = palm - body_rot @ item.handle_in_body
        grip_pos, grip_rot = item.grip_in_body
        return body_pos + body_rot @ grip_pos, body_rot @ grip_rot

    def _back_off(self, pos: np.ndarray, rot: np.ndarray, distance: float, height: float) -> np.ndarray:
        """Joint goal ``distance`` short of the tool pose ``pos, rot`` along the handle, ``height`` above."""
        handle_dir = rot[:, 0]  # tool x = instrument handle direction
        return self._solve(pos - distance * handle_dir + np.array([0.0, 0.0, height]), rot)

    def _stage_goal(self) -> np.ndarray:
        c = self.config
        distance, height = (c.poised_distance, c.poised_height) if self._poised else \
            (c.stage_distance, c.stage_height)
        return self._back_off(*self._tcp_for_handover(self.held, self.handover_target), distance, height)

    def _handover_goal(self) -> np.ndarray:
        pos, rot = self._tcp_for_handover(self.held, self.handover_target)
        self._present_rot = rot
        return self._solve(pos, rot)

    def _tracking_goal(self) -> np.ndarray:
        """The presentation moved to the palm without turning: a turn would swing the handle."""
        rot = self._present_rot
        handle = self.handover_target + np.array([0.0, 0.0, self.config.handover_clearance])
        return self._solve(handle - rot @ self.held.handle_in_tool, rot)

    def _retreat_goal(self) -> np.ndarray:
        c = self.config
        return self._back_off(*self.ik.forward(self.traj.goal), c.retreat_distance, c.retreat_height)

    def _mark_presented(self) -> None:
        self._presented_at = self.handover_target.copy()
        self._settled = b""

    def _follow_hand(self, t: float) -> None:
        """Track the palm while presenting: re-plan to it, staying in ``present``. A palm moving
        faster than ``near_hand_speed`` (a hand still on its way) is not chased until it slows
        down or has not moved for ``hand_still_s``."""
        target = self.handover_target
        # the target is set once a cue frame, this runs every physics step: a target already
        # found close to the presentation needs no second look
        key = target.tobytes()
        if self._presented_at is None or key == self._settled:
            return
        if np.linalg.norm(target - self._presented_at) <= self.config.retarget_distance:
            self._settled = key
            return
        if self.hand_site is not None:
            self._track_hand(self.data.site_xpos[self.hand_site])
            if self.hand_speed > self.config.near_hand_speed and \
                    t - self._palm_last[0] < self.config.hand_still_s:
                return
        self._presented_at = target.copy()
        self._plan_limited(t, self._tracking_goal())
        self._at_rest = False
