"""Motion: mink IK, ruckig trajectories and the fetch-and-present state machine in the room."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from controllers.handover import TRANSITIONS, _always, HandoverConfig, HandoverController, Phase
from controllers.ik import ArmIK, IKConfig, UnreachableTargetError
from controllers.trajectory import UR5E_LIMITS, ArmLimits, JointTrajectory, MotionScale
from controllers.weld import weld_attach
from or_env.channels import CHANNEL_NAMES
from or_env.env import EnvConfig
from or_env.scene import Room, load_arm, load_room
from or_env.surgeon import SurgeonConfig, SyntheticSurgeon
from or_env.surgeon_figure import SurgeonFigure
from ttsnet.errors import ConfigError, InputError

DT = 0.002
VMAX = np.asarray(UR5E_LIMITS.velocity)
AMAX = np.asarray(UR5E_LIMITS.acceleration)
DOWN = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


class Rig:
    """The room with the arm's controller and the surgeon holding a hand out (waiting)."""

    def __init__(self):
        self.model = load_room()
        self.room = Room(self.model)
        self.data = mujoco.MjData(self.model)
        self.ik = ArmIK(load_arm(), "tcp")
        self.ctl = HandoverController(self.model, self.data, self.room.arm, self.ik,
                                      JointTrajectory(), hand_site=self.room.surgeon.palm_site,
                                      spares=self.room.spares, items=self.room.items)
        surgeon = SyntheticSurgeon(SurgeonConfig(n_subjects=1, n_trials=1))
        frame = surgeon.waiting_frames("S01", 40, np.random.default_rng(0))[20]
        SurgeonFigure(self.room, CHANNEL_NAMES).pose(self.data, frame, ready=True, holding=False)
        mujoco.mj_forward(self.model, self.data)
        self.palm = self.data.site_xpos[self.room.surgeon.palm_site].copy()
        self.ctl.handover_target = self.palm.copy()
        self.t = 0.0
        self.max_speed = np.zeros(6)
        self.max_accel = np.zeros(6)
        self.contacts = []
        self.range_ok = True

    def run_until(self, done, limit_s=15.0):
        d, arm = self.data, self.room.arm
        start = self.t
        v_prev = d.qvel[arm.dof_adr].copy()
        while not done() and self.t - start < limit_s:
            self.ctl.control(self.t)
            mujoco.mj_step(self.model, d)
            self.t += DT
            v = d.qvel[arm.dof_adr]
            self.max_speed = np.maximum(self.max_speed, np.abs(v))
            self.max_accel = np.maximum(self.max_accel, np.abs(v - v_prev) / DT)
            v_prev = v.copy()
            q = d.qpos[arm.qpos_adr]
            self.range_ok &= bool(np.all(q >= self.room.joint_range[:, 0])
                                  and np.all(q <= self.room.joint_range[:, 1]))
            if self.room.robot_contact_count(d):
                self.contacts.extend(self.room.robot_contacts(d))
        return done()

    def begin(self, command, phase):
        """From home, ``command`` (fetch or stage) the scalpel and run until ``phase``."""
        self.ctl.reset(self.t)
        mujoco.mj_forward(self.model, self.data)
        scalpel = self.room.items[0]
        command(self.t, scalpel)
        assert self.run_until(lambda: self.ctl.phase == phase)
        return scalpel

    def handle(self, item):
        return self.data.xpos[item.body] + self.data.xmat[item.body].reshape(3, 3) @ item.handle_in_body


@pytest.fixture(scope="module")
def rig():
    return Rig()


def test_every_instrument_is_handed_over_from_home_within_limits_and_without_collision(rig):
    d, room = rig.data, rig.room
    for i, item in enumerate(room.items):
        rig.ctl.reset(rig.t)
        mujoco.mj_forward(rig.model, d)
        rig.ctl.fetch(rig.t, item)
        assert rig.run_until(lambda: rig.ctl.phase == Phase.PRESENT), item.name
        assert np.linalg.norm(rig.handle(item) - rig.palm) < EnvConfig().capture_radius, item.name
        # the surgeon's hand closes on it, the magnet lets go, the arm goes home
        released = rig.ctl.release(rig.t)
        weld_attach(rig.model, d, room.hand_welds[i])
        assert rig.run_until(lambda: rig.ctl.phase == Phase.IDLE), item.name
        held_at = rig.handle(released).copy()
        rig.run_until(lambda: False, limit_s=0.3)
        assert np.linalg.norm(rig.handle(released) - held_at) < 0.005  # still in the hand
        assert d.eq_active[item.weld] == 0
        d.eq_active[room.hand_welds[i]] = 0
        a = room.item_qpos[i]  # back into the slot for the next fetch of this rig
        d.qpos[a:a + 7] = room.slot_qpos[i]
        d.qvel[room.item_dof[i]:room.item_dof[i] + 6] = 0
    assert rig.contacts == []
    assert rig.range_ok
    assert np.all(rig.max_speed <= VMAX), rig.max_speed
    assert np.all(rig.max_accel <= AMAX), rig.max_accel
    assert sum(w.number for w in d.warning) == 0


def test_changing_the_instrument_mid_way_puts_the_held_one_back_first(rig):
    d, room = rig.data, rig.room
    rig.ctl.reset(rig.t)
    mujoco.mj_forward(rig.model, d)
    scalpel, hemostat, needle = room.items[0], room.items[5], room.items[9]
    rig.ctl.fetch(rig.t, hemostat)
    assert rig.run_until(lambda: rig.ctl.phase == Phase.DESCEND)
    rig.ctl.fetch(rig.t, needle)  # empty-handed: re-planned to the needle
    assert rig.run_until(lambda: rig.ctl.held is needle)
    rig.ctl.fetch(rig.t, scalpel)  # holding the needle: it goes back first
    assert rig.run_until(lambda: rig.ctl.phase == Phase.PRESENT)
    assert rig.ctl.held is scalpel
    phases = [p.phase for p in rig.ctl.log]
    assert Phase.PLACE in phases and Phase.UNGRASP in phases
    i = room.items.index(needle)
    a = room.item_qpos[i]
    assert np.linalg.norm(d.qpos[a:a + 3] - room.slot_qpos[i, :3]) < 0.005
    rig.ctl.cancel(rig.t)  # put the scalpel back and go home
    assert rig.run_until(lambda: rig.ctl.phase == Phase.IDLE)
    a = room.item_qpos[0]
    assert rig.ctl.held is None and np.linalg.norm(d.qpos[a:a + 3] - room.slot_qpos[0, :3]) < 0.005
    assert rig.contacts == []


def test_parked_instruments_rest_on_the_spare_spots_and_are_fetched_from_there(rig):
    d, room = rig.data, rig.room
    rig.ctl.reset(rig.t)
    mujoco.mj_forward(rig.model, d)
    retractor, needle, scalpel = room.items[2], room.items[9], room.items[0]
    spots = []
    for item in (retractor, needle):
        assert rig.ctl.park(rig.t, item)
        assert rig.run_until(lambda: rig.ctl.phase == Phase.IDLE), item.name
        gap = np.linalg.norm(room.spares - d.xpos[item.body], axis=1)
        spots.append(int(np.argmin(gap)))
        assert gap.min() < 0.01, item.name  # at rest on the spot, at its resting height
    assert sorted(spots) == list(range(len(room.spares)))  # each on its own spot
    assert not rig.ctl.park(rig.t, scalpel)  # no spot left: refused, nothing moves
    assert rig.ctl.phase == Phase.IDLE
    rig.ctl.stage(rig.t, retractor)
    assert rig.run_until(lambda: rig.ctl.phase == Phase.STAGED)
    descend = next(p for p in rig.ctl.log[::-1] if p.phase == Phase.DESCEND)
    assert descend.item == retractor.name
    assert rig.ctl.held is retractor
    assert rig.ctl.park(rig.t, retractor)  # the held one back onto the free spot
    assert rig.run_until(lambda: rig.ctl.phase == Phase.IDLE)
    assert np.linalg.norm(room.spares - d.xpos[retractor.body], axis=1).min() < 0.01
    assert rig.contacts == []
    for item in (retractor, needle):  # back into their slots for the tests that follow
        i = room.items.index(item)
        a = room.item_qpos[i]
        d.qpos[a:a + 7] = room.slot_qpos[i]
        d.qvel[room.item_dof[i]:room.item_dof[i] + 6] = 0


def test_a_swap_sets_the_wrong_instrument_down_on_a_spare_spot_when_that_path_is_shorter(rig):
    d, room = rig.data, rig.room
    rig.ctl.reset(rig.t)
    mujoco.mj_forward(rig.model, d)
    needle, scalpel = room.items[9], room.items[0]
    rig.ctl.stage(rig.t, needle)  # its slot is the far end of the tray
    assert rig.run_until(lambda: rig.ctl.phase == Phase.STAGED)
    rig.ctl.fetch(rig.t, scalpel)  # wrong one staged: via a spare spot is shorter than via its slot
    assert rig.run_until(lambda: rig.ctl.phase == Phase.PRESENT)
    assert np.linalg.norm(room.spares - d.xpos[needle.body], axis=1).min() < 0.01
    rig.ctl.cancel(rig.t)  # a cancel puts the scalpel back into its own slot
    assert rig.run_until(lambda: rig.ctl.phase == Phase.IDLE)
    assert np.linalg.norm(d.xpos[scalpel.body] - room.slot_qpos[0, :3]) < 0.005
    assert rig.contacts == []
    i = room.items.index(needle)  # back into its slot for the tests that follow
    a = room.item_qpos[i]
    d.qpos[a:a + 7] = room.slot_qpos[i]
    d.qvel[room.item_dof[i]:room.item_dof[i] + 6] = 0


def test_ik_reaches_the_whole_handover_box_within_joint_margins(rig):
    cfg = EnvConfig()
    ik = rig.ik
    home = rig.ctl.home_q
    for x in (cfg.handover_low[0], cfg.handover_high[0]):
        for y in (cfg.handover_low[1], cfg.handover_high[1]):
            for z in (cfg.handover_low[2], cfg.handover_high[2]):
                for item in rig.room.items:
                    pos, rot = rig.ctl._tcp_for_handover(item, np.array([x, y, z]))
                    q = ik.solve(pos, rot, home)
                    assert np.all(q >= ik.low) and np.all(q <= ik.high)
                    p, r = ik.forward(q)
                    assert np.linalg.norm(p - pos) <= ik.config.position_tolerance


def test_ik_raises_a_clear_error_for_an_unreachable_target(rig):
    with pytest.raises(UnreachableTargetError, match=r"cannot reach tool position .* residual"):
        rig.ik.solve([2.5, 0.0, 1.0], DOWN, rig.ctl.home_q)
    with pytest.raises(ValueError, match="rotation"):
        rig.ik.solve([0.6, -0.2, 1.3], np.ones((3, 3)), rig.ctl.home_q)
    with pytest.raises(ValueError, match="position"):
        rig.ik.solve([0.6, np.nan, 1.3], DOWN, rig.ctl.home_q)
    for position, rotation in (("abc", DOWN), ([0.6, -0.2, 1.3], "abc"),
                               ([0.6, -0.2, 1.3], [[1, 0], [0, 1]])):
        with pytest.raises(InputError, match="IK target"):  # not numpy's own ValueError
            rig.ik.solve(position, rotation, rig.ctl.home_q)


def test_an_unreachable_target_reports_the_closest_miss_of_all_starts():
    ik = ArmIK(load_arm(), "tcp")
    q0 = np.array([0, -1.2, 1.5, -1.9, -1.57, 0.0])
    edge = q0.copy()
    edge[2] = np.pi - 0.02  # inside the 0.05 rad joint margin: reached only to a few mm
    position, rotation = ik.forward(edge)
    messages = []
    for fallbacks in ((), (ik.high,)):  # a far start misses by more: the closer miss is kept
        with pytest.raises(UnreachableTargetError) as info:
            ik.solve(position, rotation, q0, fallbacks=fallbacks)
        messages.append(str(info.value).split("closest residual ")[1].split(" after")[0])
    assert messages[0] == messages[1]
    assert ik.last_iterations == ik.config.max_iterations  # the steps of a descent that missed


def test_ik_settings_that_would_fail_at_the_first_solve_are_config_errors_naming_the_field():
    for bad, message in [(dict(dt=float("nan")), "IKConfig.dt must be a finite number > 0, got nan"),
                         (dict(damping=float("nan")), "IKConfig.damping must be a finite number >= 0"),
                         (dict(position_tolerance=float("nan")), "IKConfig.position_tolerance must be"),
                         (dict(max_iterations=2.5), "IKConfig.max_iterations must be an integer >= 1, got 2.5"),
                         (dict(max_iterations=True), "IKConfig.max_iterations must be an integer"),
                         (dict(limit_margin=-0.1), "IKConfig.limit_margin must be a finite number >= 0"),
                         (dict(solver="nope"), r"IKConfig.solver must be an installed QP solver \[.*'daqp'"
                                               r".*\], got 'nope'")]:
        with pytest.raises(ConfigError, match=message):
            IKConfig(**bad)
    assert IKConfig(max_iterations=np.int64(50)).max_iterations == 50
    # the elbow's +-pi leaves no angle to move in with a margin of pi (mink: NoSolutionFound)
    with pytest.raises(ConfigError, match=r"limit_margin must be below half the narrowest joint "
                                          r"range \(3.1416 rad\), got 3.2"):
        ArmIK(load_arm(), "tcp", IKConfig(limit_margin=3.2))


def test_trajectory_stays_within_its_limits_and_replans_continuously():
    scale = MotionScale()
    traj = JointTrajectory(UR5E_LIMITS, scale)
    q0 = np.array([-2.0, -2.2, 1.8, -1.1, -1.57, -2.0])
    goal_a = q0 + np.array([1.2, 0.5, -0.7, 0.3, 0.0, 2.0])
    goal_b = q0 + np.array([-0.8, 0.2, 0.4, -0.5, 0.3, -1.0])
    duration = traj.plan(0.0, q0, np.zeros(6), np.zeros(6), goal_a)
    t_switch = 0.4 * duration
    before = traj.sample(t_switch)
    traj.retarget(t_switch, goal_b)
    after = traj.sample(t_switch)
    for x, y in zip(before, after):
        np.testing.assert_allclose(x, y, atol=1e-9)
    ts = np.arange(0.0, traj.end_time + 0.1, 0.002)
    samples = np.array([np.concatenate(traj.sample(t)) for t in ts])
    v, a = samples[:, 6:12], samples[:, 12:]
    assert np.all(np.abs(v) <= VMAX * scale.velocity + 1e-6)
    assert np.all(np.abs(a) <= AMAX * scale.acceleration + 1e-6)
    np.testing.assert_allclose(samples[-1, :6], goal_b, atol=1e-9)
    assert traj.finished(traj.end_time)


def test_trajectory_rejects_goals_outside_the_joint_range():
    traj = JointTrajectory()
    with pytest.raises(ValueError, match="outside the joint range"):
        traj.plan(0.0, np.zeros(6), np.zeros(6), np.zeros(6), [0, 0, 4.0, 0, 0, 0])
    with pytest.raises(ValueError, match="6 finite angles"):
        traj.plan(0.0, np.zeros(6), np.zeros(6), np.zeros(6), [0, 0, 0])
    with pytest.raises(ValueError, match="velocity"):
        ArmLimits((-1.0,), (1.0,), (0.0,), (1.0,), (1.0,))


def test_trajectory_plan_rejects_a_bad_current_state_time_or_slow_with_an_input_error():
    traj, z, goal = JointTrajectory(), np.zeros(6), np.full(6, 0.5)
    for args, message in [((0.0, np.zeros(5), z, z), r"position must be 6 finite numbers"),
                          ((0.0, np.zeros(7), z, z), r"position must be 6 finite numbers"),
                          ((0.0, z, 0.0, z), r"velocity must be 6 finite numbers \(one per joint\), got 0.0"),
                          ((0.0, z, z, [np.nan] * 6), r"acceleration must be 6 finite numbers"),
                          ((float("nan"), z, z, z), r"t must be a finite time \(s\), got nan")]:
        with pytest.raises(InputError, match=message):
            traj.plan(*args, goal)
    # too slow for ruckig to time: its code -101 has no name in the binding (a raw ValueError)
    with pytest.raises(InputError, match="would last longer than ruckig can time"):
        traj.plan(0.0, z, z, z, goal, slow=1e-9)
    with pytest.raises(InputError, match="slow must lie in"):
        traj.plan(0.0, z, z, z, goal, slow=float("nan"))
    assert traj.plan(0.0, z, z, z, goal) > 0 and not traj.finished(0.1) and traj.finished(10.0)
    # a fast reversal may carry the elbow past its range: the plan back from there still works
    assert traj.plan(0.0, [0, 0, 3.2, 0, 0, 0], z, z, goal) > 0
    with pytest.raises(InputError, match=r"goal \[0.0, 0.0, 4.0, 0.0, 0.0, 0.0\] lies outside"):
        traj.plan(0.0, z, z, z, [0, 0, 4.0, 0, 0, 0])


def test_every_leg_that_ends_has_a_transition_and_an_unconditional_last_row():
    holds = {Phase.IDLE, Phase.READY, Phase.STAGED, Phase.PRESENT}
    for phase in set(Phase) - holds:
        rows = [r for r in TRANSITIONS if r.source == phase]
        assert rows, phase
        assert rows[-1].when is _always, phase  # the machine never stalls at a leg's end
    assert not any(r.source in holds for r in TRANSITIONS)  # holds end only by a command


def test_a_staged_instrument_waits_clear_of_the_hand_then_is_presented_within_the_speed_limit(rig):
    scalpel = rig.begin(rig.ctl.stage, Phase.STAGED)
    rig.run_until(lambda: False, limit_s=0.5)
    assert rig.ctl.phase == Phase.STAGED and rig.ctl.presenting is None  # it waits
    staged_gap = np.linalg.norm(rig.handle(scalpel) - rig.palm)
    assert staged_gap > EnvConfig().capture_radius * 0.5
    rig.ctl.max_speed_near_hand = 0.0
    start = rig.t
    assert rig.ctl.present(rig.t)
    assert rig.run_until(lambda: rig.ctl.phase == Phase.PRESENT)
    # the final approach from the staging pose (15 cm back, 10 cm up), its last 12 cm at the
    # speed limit near the hand
    assert rig.t - start < 1.6
    assert np.linalg.norm(rig.handle(scalpel) - rig.palm) < EnvConfig().capture_radius
    assert 0.05 < rig.ctl.max_speed_near_hand <= HandoverConfig().near_hand_speed
    assert rig.contacts == []


def test_a_presentation_waits_for_a_fast_palm_to_settle_before_following_it(rig):
    rig.begin(rig.ctl.fetch, Phase.PRESENT)
    assert rig.run_until(lambda: rig.ctl.traj.finished(rig.t))
    presented = rig.ctl.traj.goal.copy()
    hand = rig.room.surgeon.hand
    start = rig.data.mocap_pos[hand].copy()
    for k in range(1, 4):  # the palm comes on at 1 m/s: 5 cm a 50 ms cue frame
        step = np.array([0.0, 0.05 * k, 0.0])
        rig.data.mocap_pos[hand] = start + step
        mujoco.mj_kinematics(rig.model, rig.data)  # the palm site where the env poses it
        rig.ctl.handover_target = rig.palm + step
        rig.run_until(lambda: False, limit_s=0.05)
        assert np.array_equal(rig.ctl.traj.goal, presented), k  # not chased
    rig.run_until(lambda: False, limit_s=HandoverConfig().hand_still_s + 0.02)  # it has stopped
    assert not np.array_equal(rig.ctl.traj.goal, presented)  # followed now
    assert rig.ctl.phase == Phase.PRESENT
    rig.data.mocap_pos[hand] = start
    rig.ctl.handover_target = rig.palm.copy()
    rig.ctl.cancel(rig.t)
    assert rig.run_until(lambda: rig.ctl.phase == Phase.IDLE)
    assert rig.contacts == []


def test_the_presentation_tracks_a_moving_palm_without_leaving_present(rig):
    d, room = rig.data, rig.room
    rig.ctl.reset(rig.t)
    mujoco.mj_forward(rig.model, d)
    forceps = room.items[1]
    rig.ctl.fetch(rig.t, forceps)
    assert rig.run_until(lambda: rig.ctl.phase == Phase.PRESENT)
    moved = rig.palm + np.array([0.05, 0.04, 0.02])
    rig.ctl.handover_target = moved
    phases = set()
    t_end = rig.t + 1.5
    while rig.t < t_end:
        rig.run_until(lambda: False, limit_s=0.05)
        phases.add(rig.ctl.phase)
    assert phases == {Phase.PRESENT}
    handle_to_target = np.linalg.norm(rig.handle(forceps) - (moved + [0, 0, HandoverConfig().handover_clearance]))
    assert handle_to_target < 0.01
    rig.ctl.handover_target = rig.palm.copy()
    rig.ctl.cancel(rig.t)
    assert rig.run_until(lambda: rig.ctl.phase == Phase.IDLE)
    assert rig.contacts == []


def test_a_tiny_move_from_a_moving_state_is_planned_where_ruckig_cannot_synchronise():
    # a state met in an episode: ruckig's time synchronisation fails numerically on it
    q = [-1.435801136442022, -1.71275272189951, 1.736602862876259, -1.595439579029393,
         -1.570816742190833, -1.8708709597167]
    v = [-0.01907022763955019, 0.07075124282529424, -0.0707512428252938, 0.02389709151550396,
         -3.371886854166932e-05, 0.07049263278269863]
    a = [0, -2.659910577919759, 2.659910577919751, 0, 0, -2.432485846372995]
    goal = [-1.436443204881925, -1.711498108704897, 1.735348249681646, -1.594690731864514,
            -1.570818511692468, -1.869616542569818]
    traj = JointTrajectory()
    duration = traj.plan(0.0, q, v, a, goal)
    assert 0.0 < duration < 0.2
    np.testing.assert_allclose(traj.sample(duration)[0], goal, atol=1e-9)


def test_the_handle_is_laid_across_the_palm_perpendicular_to_the_forearm(rig):
    scalpel = rig.begin(rig.ctl.fetch, Phase.PRESENT)
    handle_dir = rig.data.xmat[scalpel.body].reshape(3, 3)[:, 1]  # body y: along the handle
    forearm = rig.data.site_xmat[rig.room.surgeon.palm_site].reshape(3, 3)[:, 0]
    forearm = forearm - forearm[2] * np.array([0.0, 0.0, 1.0])
    assert abs(handle_dir @ forearm) / np.linalg.norm(forearm) < 0.1
    assert rig.contacts == []


def test_a_handle_presented_before_the_hand_arrives_crosses_the_line_from_the_shoulder(rig):
    ctl, shoulder = rig.ctl, rig.room.surgeon.shoulder
    target = rig.palm + np.array([0.25, 0.10, 0.05])  # the hand is still 27 cm away
    try:
        ctl.shoulder = shoulder
        d = ctl._handle_direction(target)
        reach = (target - shoulder) * np.array([1.0, 1.0, 0.0])
        assert abs(d @ reach) / np.linalg.norm(reach) < 1e-9  # across the arm that will come
        assert d @ (target - rig.room.arm.base_position) > 0  # the instrument on the arm's side
        near = ctl._handle_direction(rig.palm)  # the hand is there: its own forearm is crossed
        forearm = rig.data.site_xmat[rig.room.surgeon.palm_site].reshape(3, 3)[:, 0] * [1.0, 1.0, 0.0]
        assert abs(near @ forearm) / np.linalg.norm(forearm) < 1e-9
    finally:
        ctl.shoulder = None


def test_the_guard_moves_an_idle_arm_up_and_away_from_a_forearm_that_comes_close(rig):
    d, m, sb = rig.data, rig.model, rig.room.surgeon
    saved = d.mocap_pos.copy(), d.mocap_quat.copy()
    ctl = HandoverController(rig.model, d, rig.room.arm, rig.ik, JointTrajectory(),
                             hand_site=sb.palm_site, guard=rig.room.guard_geoms)
    ctl.reset(rig.t)
    mujoco.mj_forward(m, d)
    tcp = d.site_xpos[rig.room.arm.tcp_site].copy()
    # the forearm's capsule (radius 36 mm, along its body x) lying 2 cm under the magnet face
    d.mocap_pos[sb.forearm] = tcp - np.array([0.13, 0.0, 0.036 + 0.02])
    d.mocap_quat[sb.forearm] = (1.0, 0.0, 0.0, 0.0)
    d.mocap_pos[sb.hand] = tcp + np.array([0.13, 0.0, -0.056])  # the hand beyond it
    d.mocap_quat[sb.hand] = (1.0, 0.0, 0.0, 0.0)
    mujoco.mj_forward(m, d)
    forearm_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "surgeon_forearm_geom")
    face = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "magnet_face")
    before = mujoco.mj_geomDistance(m, d, face, forearm_geom, 1.0, None)
    try:
        t = rig.t
        for _ in range(500):  # 1 s
            ctl.control(t)
            mujoco.mj_step(m, d)
            t += DT
        after = mujoco.mj_geomDistance(m, d, face, forearm_geom, 1.0, None)
        assert ctl.guard_moves >= 1
        assert before < HandoverConfig().guard_distance < after
        assert d.site_xpos[rig.room.arm.tcp_site][2] > tcp[2] + 0.02  # up
        assert rig.room.robot_contact_count(d) == 0
        assert ctl.phase == Phase.RETREAT  # waiting there while the forearm stays close ...
        for _ in range(1000):  # 2 s more
            ctl.control(t)
            mujoco.mj_step(m, d)
            t += DT
        phases = [change.phase for change in ctl.log]
        # ... but not for ever: after guard_wait it goes on (home), the guard watching again
        assert Phase.HOME in phases[phases.index(Phase.RETREAT):]
    finally:
        d.mocap_pos[:], d.mocap_quat[:] = saved
        ctl.reset(rig.t)
        rig.ctl.reset(rig.t)
        mujoco.mj_forward(m, d)


def test_a_hand_coming_towards_the_tool_widens_the_zone_it_is_slowed_in(rig):
    ctl = rig.ctl
    ctl.reset(rig.t)
    assert ctl.hand_speed == 0.0
    palm = rig.data.site_xpos[rig.room.surgeon.palm_site].copy()
    ctl._track_hand(palm)
    rig.data.time += 0.05
    ctl._track_hand(palm + np.array([0.05, 0.0, 0.0]))  # 5 cm in one 50 ms frame
    assert ctl.hand_speed == pytest.approx(1.0)
    ctl.reset(rig.t)


def test_a_staged_instrument_waits_closer_while_the_hand_is_held_out_and_clear_again_after(rig):
    scalpel = rig.begin(rig.ctl.stage, Phase.STAGED)
    rig.run_until(lambda: False, limit_s=0.5)
    far = np.linalg.norm(rig.handle(scalpel) - rig.palm)
    try:
        rig.ctl.hand_out = True
        rig.run_until(lambda: False, limit_s=2.0)
        near = np.linalg.norm(rig.handle(scalpel) - rig.palm)
        assert rig.ctl.phase == Phase.STAGED and rig.ctl.presenting is None  # still waiting
        assert near < far - 0.05
        rig.ctl.hand_out = False
        rig.run_until(lambda: False, limit_s=2.0)
        assert np.linalg.norm(rig.handle(scalpel) - rig.palm) == pytest.approx(far, abs=0.01)
        assert rig.ctl.max_speed_near_hand <= HandoverConfig().near_hand_speed
        assert rig.contacts == []
    finally:
        rig.ctl.hand_out = False
        rig.ctl.reset(rig.t)
