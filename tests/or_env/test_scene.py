"""The operating-room model: assets, the UR5e's kinematics, instruments, welds, tray bookkeeping."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from controllers.weld import weld_attach, weld_detach
from or_env.channels import INSTRUMENTS
from or_env.scene import BASIN, HAND, TRAY, Room, Tray, asset_path, instrument_kind, load_arm, \
    load_room

ROOT = Path(__file__).resolve().parents[2]

# UR5e DH parameters (Universal Robots), written out independently of the MJCF.
UR5E_D = (0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996)
UR5E_A = (0.0, -0.425, -0.3922, 0.0, 0.0, 0.0)
UR5E_ALPHA = (np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0)


def dh_flange(q):
    t = np.eye(4)
    for qi, d, a, al in zip(q, UR5E_D, UR5E_A, UR5E_ALPHA):
        ct, st, ca, sa = np.cos(qi), np.sin(qi), np.cos(al), np.sin(al)
        t = t @ np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st],
                          [0, sa, ca, d], [0, 0, 0, 1]])
    return t


@pytest.fixture(scope="module")
def room():
    return Room(load_room())


def test_asset_path_finds_every_xml_and_rejects_bad_names():
    for name in ("operating_room.xml", "ur5e.xml", "instruments.xml"):
        assert asset_path(name).is_file()
    with pytest.raises(ValueError, match="no asset"):
        asset_path("missing.xml")
    with pytest.raises(ValueError, match="file name"):
        asset_path("../pyproject.toml")


def test_physics_runs_at_2ms_with_gravity_compensated_arm(room):
    m = room.model
    assert m.opt.timestep == pytest.approx(0.002)
    arm_bodies = [b for b in range(m.nbody) if m.body(b).name.startswith("ur5e_link")]
    assert len(arm_bodies) == 6 and all(m.body_gravcomp[b] == 1.0 for b in arm_bodies)
    assert len(room.arm.position_actuators) == 6 and len(room.arm.velocity_actuators) == 6


def test_arm_forward_kinematics_equals_the_ur5e_dh_model():
    m = load_arm()
    d = mujoco.MjData(m)
    flange = m.body("magnet").id
    base = m.body_pos[m.body("ur5e_base").id]
    for q in (np.zeros(6), np.array([0.3, -1.2, 1.5, -0.8, 0.6, 2.0]),
              np.array([-2.0, -2.2, 1.8, -1.1, -1.57, -2.0])):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        expected = dh_flange(q)
        np.testing.assert_allclose(d.xpos[flange] - base, expected[:3, 3], atol=1e-6)
        np.testing.assert_allclose(d.xmat[flange].reshape(3, 3), expected[:3, :3], atol=1e-6)


def test_arm_joint_ranges_are_the_ur5e_data_sheet_values(room):
    np.testing.assert_allclose(room.joint_range[:, 1], [2 * np.pi, 2 * np.pi, np.pi] + [2 * np.pi] * 3,
                               atol=1e-3)
    np.testing.assert_allclose(room.joint_range[:, 0], -room.joint_range[:, 1])


def test_tray_holds_every_instrument_kind_with_repeated_hemostats(room):
    assert set(room.kinds) == set(INSTRUMENTS)
    kinds = [it.kind for it in room.items]
    assert kinds.count("hemostat") == 4 and kinds.count("forceps") == 2
    m = room.model
    for it in room.items:
        mass = m.body_mass[it.body]
        length = 2 * max(m.geom_size[g][1] for g in range(m.ngeom)
                         if m.geom_bodyid[g] == it.body and m.geom_contype[g])
        assert 0.02 <= mass <= 0.1, it.name
        assert 0.13 <= length <= 0.22, it.name


def test_instrument_kind_parses_replicated_names():
    assert instrument_kind("instrument_hemostat3") == "hemostat"
    assert instrument_kind("instrument_scalpel") == "scalpel"
    with pytest.raises(ValueError, match="not an instrument"):
        instrument_kind("tray")


def test_instruments_rest_in_their_slots(room):
    m = room.model
    d = mujoco.MjData(m)
    for _ in range(500):
        mujoco.mj_step(m, d)
    for i, a in enumerate(room.item_qpos):
        assert np.linalg.norm(d.qpos[a:a + 3] - room.slot_qpos[i, :3]) < 2e-3
    assert sum(w.number for w in d.warning) == 0


def test_weld_attach_holds_without_a_jump_and_detach_releases(room):
    m = room.model
    d = mujoco.MjData(m)
    it = room.items[0]
    mujoco.mj_forward(m, d)
    before = d.xpos[it.body].copy()
    weld_attach(m, d, room.hand_welds[0])  # the hand (mocap) holds the scalpel where it is
    d.mocap_pos[room.surgeon.hand] += np.array([0.0, 0.0, 0.1])
    for _ in range(250):
        mujoco.mj_step(m, d)
    np.testing.assert_allclose(d.xpos[it.body] - before, [0, 0, 0.1], atol=5e-3)
    weld_detach(d, room.hand_welds[0])
    for _ in range(250):
        mujoco.mj_step(m, d)
    assert d.xpos[it.body][2] < before[2] + 0.05  # fell back down


def test_tray_restocks_a_kind_only_when_none_is_left(room):
    m = room.model
    d = mujoco.MjData(m)
    tray = Tray(room)
    scalpel = tray.available("scalpel")
    tray.set(scalpel, HAND)
    tray.discard(d, scalpel)  # the only scalpel: straight back to its slot
    assert tray.where[tray.index(scalpel)] == TRAY
    h0 = tray.available("hemostat")
    tray.set(h0, HAND)
    tray.discard(d, h0)  # three more on the tray: this one stays in the basin
    assert tray.where[tray.index(h0)] == BASIN and tray.count("hemostat") == 3
    assert np.linalg.norm(d.qpos[room.item_qpos[tray.index(h0)]:][:2] - room.basin_drop[:2]) < 0.15
