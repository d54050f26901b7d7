"""The operating-room model: loading, names and ids, and the tray's bookkeeping.

``assets/`` is installed as the package data ``or_env.assets``; :func:`asset_path` finds its
files for editable and regular installs alike. :func:`load_room` compiles
``operating_room.xml`` and adds two inactive weld constraints per instrument (magnet-instrument
and hand-instrument), named ``grip_<body>`` and ``hand_<body>``: the grasp and the surgeon's hold
switch them on (controllers.weld.weld_attach). :class:`Room` gathers the ids everything else
needs; :class:`Tray` keeps track of where each instrument is.
"""

from __future__ import annotations

import importlib.resources
import re
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from controllers.handover import ArmBinding, Item, on_spots
from ttsnet.checks import finite_array
from ttsnet.errors import ConfigError, InputError

ROOM_XML = "operating_room.xml"
ARM_XML = "ur5e.xml"
ARM_JOINTS = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
INSTRUMENT_PREFIX = "instrument_"

# Geoms that make up the surgeon, the patient and the table, by name prefix: the arm touching
# any of them is a collision (tests and info["robot_contacts"] count them).
_FORBIDDEN_PREFIXES = ("surgeon_", "patient_", "table_", "anaesthesia", "pedestal", "tray",
                       "mayo_", "basin", "kinect", "floor")


def room_point(where: str, value) -> np.ndarray:
    """``value`` as a point of the room (x, y, z in m), else a ConfigError naming ``where``."""
    point = finite_array(value, (3,))
    if point is None:
        raise ConfigError(f"{where} must be 3 finite coordinates (x, y, z in m), got {value!r}")
    return point


def asset_path(name: str) -> Path:
    """Path of an asset file (e.g. ``"operating_room.xml"``) in the installed package data."""
    if not isinstance(name, str) or not name or "/" in name or "\\" in name:
        raise InputError(f"asset_path: expected a file name like 'operating_room.xml', got {name!r}")
    path = Path(str(importlib.resources.files("or_env.assets").joinpath(name)))
    if not path.is_file():
        raise InputError(f"asset_path: no asset {name!r} in {path.parent}")
    return path


def instrument_kind(body_name: str) -> str:
    """``instrument_hemostat2`` -> ``hemostat`` (the replicate index is dropped)."""
    if not body_name.startswith(INSTRUMENT_PREFIX):
        raise InputError(f"{body_name!r} is not an instrument body (prefix {INSTRUMENT_PREFIX!r})")
    return re.sub(r"\d+$", "", body_name[len(INSTRUMENT_PREFIX):])


def load_room() -> mujoco.MjModel:
    """The compiled room with its weld constraints (inactive)."""
    spec = mujoco.MjSpec.from_file(str(asset_path(ROOM_XML)))
    bodies = [b.name for b in spec.bodies if b.name.startswith(INSTRUMENT_PREFIX)]
    for body in bodies:
        for holder, prefix in (("magnet", "grip_"), ("surgeon_hand", "hand_")):
            eq = spec.add_equality()
            eq.name = prefix + body
            eq.type = mujoco.mjtEq.mjEQ_WELD
            eq.objtype = mujoco.mjtObj.mjOBJ_BODY
            eq.name1 = holder
            eq.name2 = body
            eq.active = False
            eq.solref = [0.01, 1.0]
    return spec.compile()


def load_arm() -> mujoco.MjModel:
    """The arm alone (for inverse kinematics); its base pose equals the room's."""
    return mujoco.MjModel.from_xml_path(str(asset_path(ARM_XML)))


def _id(model, objtype, name: str) -> int:
    i = mujoco.mj_name2id(model, objtype, name)
    if i < 0:
        raise InputError(f"the room model has no {objtype.name[6:].lower()} named {name!r}")
    return i


@dataclass(frozen=True)
class SurgeonBinding:
    """Mocap ids of the surgeon figure and its finger actuators."""

    head: int
    upperarm: int
    forearm: int
    hand: int
    hand_body: int
    palm_site: int
    finger_actuators: np.ndarray
    shoulder: np.ndarray  # world position of the right shoulder joint (m)
    head_position: np.ndarray  # world position of the head's centre (m)


class Room:
    """Ids and fixed data of one compiled room model."""

    def __init__(self, model: mujoco.MjModel):
        self.model = model
        m, obj = model, mujoco.mjtObj
        jids = [_id(m, obj.mjOBJ_JOINT, j) for j in ARM_JOINTS]
        base = _id(m, obj.mjOBJ_BODY, "ur5e_base")
        self.arm = ArmBinding(
            qpos_adr=np.array([m.jnt_qposadr[j] for j in jids]),
            dof_adr=np.array([m.jnt_dofadr[j] for j in jids]),
            position_actuators=np.array([_id(m, obj.mjOBJ_ACTUATOR, f"{j}_pos") for j in ARM_JOINTS]),
            velocity_actuators=np.array([_id(m, obj.mjOBJ_ACTUATOR, f"{j}_vel") for j in ARM_JOINTS]),
            base_position=m.body_pos[base].copy(),
            tcp_site=_id(m, obj.mjOBJ_SITE, "tcp"),
        )
        self.joint_range = m.jnt_range[jids].copy()
        data = mujoco.MjData(m)
        mujoco.mj_forward(m, data)  # instruments at their slots (qpos0)
        items = []
        for b in range(m.nbody):
            name = m.body(b).name
            if not name.startswith(INSTRUMENT_PREFIX):
                continue
            kind = instrument_kind(name)
            suffix = name[len(INSTRUMENT_PREFIX) + len(kind):]
            grip = _id(m, obj.mjOBJ_SITE, f"grip_{kind}{suffix}")
            handle = _id(m, obj.mjOBJ_SITE, f"handle_{kind}{suffix}")
            grip_rot = np.empty(9)
            mujoco.mju_quat2Mat(grip_rot, m.site_quat[grip])
            items.append(Item(
                name=name, kind=kind, body=b, grip_site=grip,
                weld=_id(m, obj.mjOBJ_EQUALITY, f"grip_{name}"),
                grip_in_body=(m.site_pos[grip].copy(), grip_rot.reshape(3, 3)),
                handle_in_body=m.site_pos[handle].copy(),
                slot_grip=(data.site_xpos[grip].copy(), data.site_xmat[grip].reshape(3, 3).copy()),
            ))
        if not items:
            raise InputError(f"{ROOM_XML} has no instrument bodies (prefix {INSTRUMENT_PREFIX!r})")
        self.items: tuple[Item, ...] = tuple(items)
        self.hand_welds = np.array([_id(m, obj.mjOBJ_EQUALITY, f"hand_{it.name}") for it in items])
        self.item_qpos = np.array([m.jnt_qposadr[m.body_jntadr[it.body]] for it in items])
        self.item_dof = np.array([m.jnt_dofadr[m.body_jntadr[it.body]] for it in items])
        self.slot_qpos = np.stack([m.qpos0[a:a + 7] for a in self.item_qpos])
        self.basin_drop = data.site_xpos[_id(m, obj.mjOBJ_SITE, "basin_drop")].copy()
        # spare spots (sites spare_*, in the order the model lists them): instrument body origins
        # at rest, world (m)
        spare_sites = [i for i in range(m.nsite) if m.site(i).name.startswith("spare_")]
        self.spares = data.site_xpos[spare_sites].reshape(-1, 3).copy()
        up = _id(m, obj.mjOBJ_BODY, "surgeon_upperarm")
        head = _id(m, obj.mjOBJ_BODY, "surgeon_head")
        hand = _id(m, obj.mjOBJ_BODY, "surgeon_hand")
        self.surgeon = SurgeonBinding(
            head=m.body_mocapid[head], upperarm=m.body_mocapid[up],
            forearm=m.body_mocapid[_id(m, obj.mjOBJ_BODY, "surgeon_forearm")],
            hand=m.body_mocapid[hand], hand_body=hand,
            palm_site=_id(m, obj.mjOBJ_SITE, "surgeon_palm"),
            finger_actuators=np.array([_id(m, obj.mjOBJ_ACTUATOR, "surgeon_fingers"),
                                       _id(m, obj.mjOBJ_ACTUATOR, "surgeon_thumb")]),
            shoulder=m.body_pos[up].copy(), head_position=m.body_pos[head].copy(),
        )
        robot_bodies = {b for b in range(m.nbody)
                        if m.body(b).name.startswith("ur5e_") or m.body(b).name == "magnet"}
        self.robot_geoms = np.array([g for g in range(m.ngeom) if m.geom_bodyid[g] in robot_bodies])
        self.forbidden_geoms = np.array([g for g in range(m.ngeom)
                                         if m.geom(g).name.startswith(_FORBIDDEN_PREFIXES)])
        self._robot_mask = np.zeros(m.ngeom, bool)
        self._robot_mask[self.robot_geoms] = True
        # The separation guard's pairs: the wrist and the gripper against the surgeon's arm.
        tool_bodies = {_id(m, obj.mjOBJ_BODY, b) for b in ("ur5e_link4", "ur5e_link5", "ur5e_link6", "magnet")}
        person_bodies = {up, hand, _id(m, obj.mjOBJ_BODY, "surgeon_forearm")}
        self.guard_geoms = (
            np.array([g for g in self.robot_geoms if m.geom_bodyid[g] in tool_bodies]),
            np.array([g for g in range(m.ngeom) if m.geom_bodyid[g] in person_bodies
                      and (m.geom_contype[g] or m.geom_conaffinity[g])]))
        self._forbidden_mask = np.zeros(m.ngeom, bool)
        self._forbidden_mask[self.forbidden_geoms] = True

    @property
    def kinds(self) -> tuple[str, ...]:
        """Instrument kinds present on the tray, in order of first appearance."""
        return tuple(dict.fromkeys(it.kind for it in self.items))

    def robot_contact_count(self, data: mujoco.MjData) -> int:
        """Number of contacts between the arm and the room, patient or surgeon."""
        g = data.contact.geom[:data.ncon]
        if g.size == 0:
            return 0
        r, f = self._robot_mask[g], self._forbidden_mask[g]
        return int(np.count_nonzero((r[:, 0] & f[:, 1]) | (r[:, 1] & f[:, 0])))

    def robot_contacts(self, data: mujoco.MjData) -> list[tuple[str, str, float]]:
        """Contacts between the arm and the room, patient or surgeon: (arm geom, other, depth m)."""
        out = []
        for c in data.contact[:data.ncon]:
            g1, g2 = c.geom1, c.geom2
            if self._robot_mask[g1] and self._forbidden_mask[g2]:
                out.append((self.model.geom(g1).name, self.model.geom(g2).name, -c.dist))
            elif self._robot_mask[g2] and self._forbidden_mask[g1]:
                out.append((self.model.geom(g2).name, self.model.geom(g1).name, -c.dist))
        return out


TRAY, ROBOT, HAND, BASIN = "tray", "robot", "hand", "basin"


class Tray:
    """Where each instrument is: in its tray slot, on the magnet, in the surgeon's hand, or used.

    Restocking rule (the circulating nurse's job, not modelled as motion): used instruments go to
    the basin; when a kind has none left on the tray, the used ones of that kind in the basin
    are put back into their slots (moved kinematically, cleaned off-screen).
    """

    def __init__(self, room: Room):
        self.room = room
        self.where = [TRAY] * len(room.items)
        self._bodies = np.array([it.body for it in room.items])

    def reset(self) -> None:
        self.where = [TRAY] * len(self.room.items)

    def index(self, item: Item) -> int:
        return self.room.items.index(item)

    def available(self, kind: str, data: mujoco.MjData | None = None,
                  near: np.ndarray | None = None) -> Item | None:
        """An instrument of ``kind`` resting on a tray (the Mayo tray or a spare spot), or None:
        the one nearest to ``near`` (world, m; with ``data``), else the first."""
        resting = [it for it, w in zip(self.room.items, self.where) if it.kind == kind and w == TRAY]
        if not resting or data is None or near is None:
            return resting[0] if resting else None
        return min(resting, key=lambda it: float(np.linalg.norm(data.xpos[it.body] - near)))

    def on_spares(self, data: mujoco.MjData) -> list[Item | None]:
        """The instrument resting on each spare spot (:func:`controllers.handover.on_spots`), or None."""
        if not len(self.room.spares):
            return []
        on = on_spots(data.xpos[self._bodies], self.room.spares) & (np.asarray(self.where) == TRAY)[:, None]
        return [self.room.items[int(np.argmax(on[:, s]))] if on[:, s].any() else None
                for s in range(on.shape[1])]

    def count(self, kind: str) -> int:
        return sum(1 for it, w in zip(self.room.items, self.where) if it.kind == kind and w == TRAY)

    def set(self, item: Item, where: str) -> None:
        if where not in (TRAY, ROBOT, HAND, BASIN):
            raise InputError(f"Tray.set: unknown location {where!r}")
        self.where[self.index(item)] = where

    def sync_robot(self, held: Item | None) -> None:
        """Record what the magnet holds; an instrument no longer held was set down on a tray."""
        for i, (it, w) in enumerate(zip(self.room.items, self.where)):
            if it is held:
                self.where[i] = ROBOT
            elif w == ROBOT:
                self.where[i] = TRAY

    def discard(self, data: mujoco.MjData, item: Item) -> None:
        """Lay a used instrument in the basin; restock its kind if the tray has none left."""
        i = self.index(item)
        self.where[i] = BASIN
        in_basin = sum(1 for w in self.where if w == BASIN)
        offset = np.array([-0.1 + 0.03 * ((in_basin - 1) % 7), 0.0, 0.004 * ((in_basin - 1) // 7)])
        self._place(data, i, self.room.basin_drop + offset, np.array([1.0, 0, 0, 0]))
        if self.count(item.kind) == 0:
            for j, (it, w) in enumerate(zip(self.room.items, self.where)):
                if it.kind == item.kind and w == BASIN:
                    self.where[j] = TRAY
                    self._place(data, j, self.room.slot_qpos[j, :3], self.room.slot_qpos[j, 3:])

    def _place(self, data: mujoco.MjData, i: int, pos, quat) -> None:
        a, v = self.room.item_qpos[i], self.room.item_dof[i]
        data.qpos[a:a + 3] = pos
        data.qpos[a + 3:a + 7] = quat
        data.qvel[v:v + 6] = 0.0
