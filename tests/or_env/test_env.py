"""The Gymnasium environment: API conformance, determinism, timeline rules, rendering, robustness."""

from __future__ import annotations

import re
import warnings
from dataclasses import replace
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.actions import n_actions
import or_env
from or_env.channels import INSTRUMENTS
from or_env.env import FETCH0, PREPARE, EnvConfig, ScrubNurseEnv
from or_env.procedure import ProcedureGrammar
from or_env.speech import SpeechConfig
from or_env.surgeon import SurgeonConfig, SyntheticSurgeon
from or_env.surgeon.behaviour import Distractors, RequestCues, WorkRhythm
from or_env.surgeon.config import WaitingConfig
from or_env.surgeon.difficulty import DIFFICULTIES
from or_env.surgeon.emotiv import EpocConfig
from or_env.surgeon.kinect import KinectConfig
from or_env.surgeon.myo import MyoConfig
from or_env.surgeon.observe import Dropouts, Resolution, Sensors
from or_env.surgeon.style import StyleConfig
from or_env.timeline import SurgeonTimeline
from or_env.video import VideoWriter, write_video
from ttsnet.corpus import Event, save_corpus
from ttsnet.errors import ConfigError

DOCS = Path(__file__).resolve().parents[2] / "docs" / "ENVIRONMENT.md"


@pytest.fixture(scope="module")
def env():
    e = ScrubNurseEnv()
    yield e
    e.close()


def test_the_documented_gymnasium_make_example_runs_as_written(capsys):
    text = DOCS.read_text()
    block = re.search(r"## Quick start\s+```python\n(.*?)```", text, re.S).group(1)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # gymnasium's passive checker warns on any misfit
        exec(compile(block, str(DOCS), "exec"), {})
    assert capsys.readouterr().out.strip() != ""


def test_check_env_passes_without_warnings():
    e = ScrubNurseEnv()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(e, skip_render_check=True)
    e.close()
    assert [str(w.message) for w in caught] == []


def _rollout(e, seed, actions):
    obs, _ = e.reset(seed=seed)
    out = [obs]
    for a in actions:
        obs, r, term, trunc, info = e.step(a)
        out.append((obs, r, info["phase_name"]))
        if term or trunc:
            break
    return e.subject, e.trial, out


def _same(a, b):
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (tuple, list)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return bool(np.array_equal(a, b))


def test_reset_with_the_same_seed_gives_identical_episodes(env):
    actions = [6, 0, 0, 3] + [0] * 60 + [1] + [0] * 30
    first = _rollout(env, 7, actions)
    second = _rollout(env, 7, actions)
    assert _same(first, second)
    other = _rollout(env, 8, actions)
    assert not _same(first, other)


def test_make_vec_async_runs_two_environments():
    vec = gym.make_vec(or_env.ENV_ID, num_envs=2, vectorization_mode="async")
    try:
        obs, _ = vec.reset(seed=3)
        assert obs["cues"].shape == (2, 20, 50)
        for _ in range(3):
            obs, reward, term, trunc, info = vec.step(np.array([2, 0]))
        assert obs["phase"][0] != 0 and obs["phase"][1] == 0  # only env 0 was told to fetch
    finally:
        vec.close()


def test_random_actions_in_200_short_episodes_give_no_nan_and_no_mujoco_warning():
    # 200 episodes x 25 steps (1.25 s of simulated time each; actions change every 50 ms, so the
    # arm is retargeted constantly) over 4 cached trials, to keep the test near 10 s.
    e = gym.make(or_env.ENV_ID, max_episode_steps=25)
    rng = np.random.default_rng(0)
    steps = 0
    for episode in range(200):
        obs, info = e.reset(seed=episode, options={"subject": f"S0{1 + episode % 4}", "trial": 1})
        while True:
            obs, reward, term, trunc, info = e.step(int(rng.integers(e.action_space.n)))
            steps += 1
            assert np.isfinite(reward)
            assert all(np.all(np.isfinite(v)) for v in obs.values())
            assert e.observation_space.contains(obs)
            if term or trunc:
                break
        assert info["mujoco_warnings"] == 0
        assert np.all(np.isfinite(e.unwrapped.data.qpos))
    assert steps == 200 * 25
    e.close()


@settings(max_examples=30, deadline=None)
@given(st.one_of(st.integers(max_value=-1), st.integers(min_value=n_actions(len(INSTRUMENTS))),
                 st.floats(), st.booleans(), st.lists(st.integers(0, 8), min_size=1, max_size=3),
                 st.text(max_size=3)))
def test_invalid_actions_raise_a_clear_value_error(env, action):
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(action)


def test_an_integer_beyond_64_bits_is_an_action_out_of_range(env):
    env.reset(seed=0)
    with pytest.raises(ValueError, match=f"action {10**20} out of range"):
        env.step(10**20)


def test_prepare_hovers_over_the_tray_and_a_following_fetch_starts_from_there(env):
    from controllers.handover import PHASE_NAMES

    obs, info = env.reset(seed=0, options={"subject": "S01", "trial": 1})
    home_tcp = env.controller.ik.forward(env.controller.home_q)[0]
    obs, _, _, _, info = env.step(PREPARE)
    assert info["phase_name"] == "prepare" and info["ignored"] == ""
    for _ in range(200):
        obs, _, _, _, info = env.step(0)
        if info["phase_name"] == "ready":
            break
    assert PHASE_NAMES[obs["phase"]] == "ready"
    tcp = env.data.site_xpos[env.room.arm.tcp_site]
    slot = env._ready_item.slot_grip[0]
    assert np.linalg.norm(tcp[:2] - slot[:2]) < 0.02 and np.linalg.norm(tcp - home_tcp) > 0.1
    kind = info["oracle"]["requested"]
    obs, _, _, _, info = env.step(FETCH0 + env.instruments.index(kind))
    assert info["phase_name"] == "to_slot"
    for _ in range(400):
        obs, _, _, _, info = env.step(0)
        if info["phase_name"] == "present":
            break
    assert info["phase_name"] == "present"
    obs, _, _, _, info = env.step(PREPARE)  # holding an instrument: ignored, with the reason
    assert "empty-handed" in info["ignored"]


def test_park_sets_instruments_on_the_spare_spots_the_observation_shows_them_and_a_full_tray_refuses(env):
    from controllers.actions import park

    obs, info = env.reset(seed=0, options={"subject": "S01", "trial": 1})
    k, contacts = len(env.instruments), 0
    assert obs["spare"].tolist() == [0] * len(env.room.spares)
    for kind in ("needle", "retractor"):
        obs, _, _, _, info = env.step(park(env.instruments.index(kind), k))
        assert info["ignored"] == ""
        for _ in range(200):
            obs, _, _, _, info = env.step(0)
            contacts += info["robot_contacts"]
            if info["phase_name"] in ("home", "idle") and not obs["held"]:
                break
        assert (env.instruments.index(kind) + 1) in obs["spare"].tolist(), kind
    assert sorted(obs["spare"].tolist()) == sorted(env.instruments.index(x) + 1 for x in ("needle", "retractor"))
    assert obs["tray"][env.instruments.index("retractor")] == 1  # still resting on a tray
    obs, _, _, _, info = env.step(park(env.instruments.index("scissors"), k))
    assert "no spare spot free" in info["ignored"]
    assert contacts == 0


def _tray_rim_top(env) -> float:
    rim = env.model.geom("tray_rim_px").id
    return float(env.data.geom_xpos[rim][2] + env.model.geom_size[rim][2])


def test_a_fetch_switched_while_the_arm_moves_to_a_slot_passes_above_the_tray_rim_untouched(env):
    # from the far end of the tray (the needle holder) to each other kind, switched while the
    # arm comes down fast: the direct re-plan sagged onto the tray (contacts at 11 of these 20)
    k = env.instruments
    for other in ("scalpel", "forceps", "retractor", "scissors", "hemostat"):
        for switch in (8, 12, 16):
            env.reset(seed=0, options={"subject": "S01", "trial": 1})
            contacts, lowest = 0, np.inf
            for step in range(45):
                action = FETCH0 + k.index("needle") if step == 0 else \
                    FETCH0 + k.index(other) if step == switch else 0
                _, _, _, _, info = env.step(action)
                contacts += info["robot_contacts"]
                if step > switch and info["phase_name"] == "to_slot":
                    lowest = min(lowest, env.data.site_xpos[env.controller.arm.tcp_site][2])
            assert contacts == 0, (other, switch)
            assert lowest > _tray_rim_top(env) + 0.005, (other, switch)


def test_random_commands_every_frame_never_bring_the_arm_into_contact(env):
    # a new command every frame re-plans from fast states, towards slots and home (cancel)
    rng = np.random.default_rng(0)
    contacts = 0
    for seed in (0, 1, 2):
        env.reset(seed=seed)
        for _ in range(400):
            _, _, term, trunc, info = env.step(int(rng.integers(env.action_space.n)))
            contacts += info["robot_contacts"]
            if term or trunc:
                break
    assert contacts == 0


def test_a_wrong_instrument_is_refused_penalised_and_the_surgeon_waits_for_the_right_one(env):
    obs, info = env.reset(seed=0, options={"subject": "S01", "trial": 1})
    kinds = env.instruments
    first = info["oracle"]["requested"]
    wrong = next(k for k in kinds if k != first)
    obs, r, term, trunc, info = env.step(FETCH0 + kinds.index(wrong))
    rewards, reward_terms, penalised = [], [], False
    while info["requests_done"] == 0:
        if info["wrong_deliveries"] and obs["target"] != 1 + kinds.index(first):
            penalised = True
            obs, r, term, trunc, info = env.step(FETCH0 + kinds.index(first))  # take it back, fetch
        else:
            obs, r, term, trunc, info = env.step(0)
        rewards.append(r)
        reward_terms.append(info["reward_terms"])
        assert r == sum(info["reward_terms"].values())
        assert not (term or trunc)
    req = info["request"]
    assert penalised and req["instrument"] == first and req["wrong_deliveries"] == 1
    assert req["surgeon_idle_s"] > 0
    assert min(rewards) <= -EnvConfig().wrong_delivery_penalty
    assert sum(terms["wrong_delivery"] for terms in reward_terms) == -EnvConfig().wrong_delivery_penalty
    assert sum(rewards) == pytest.approx(-req["surgeon_idle_s"] - EnvConfig().wrong_delivery_penalty)
    # waiting delayed the trial: the recording advanced by (steps - waiting frames)
    tl = env._timeline
    assert tl.t == tl.step_index - req["idle_frames"]
    assert obs["in_hand"] == 1 + kinds.index(first) and obs["delivered"].sum() == 1


def test_corpus_trials_replay_their_recorded_frames_as_observations(tmp_path):
    corpus = SyntheticSurgeon(SurgeonConfig(n_subjects=2, n_trials=1, seed=5)).corpus()
    save_corpus(corpus, tmp_path / "c")
    e = ScrubNurseEnv(corpus=tmp_path / "c")
    obs, _ = e.reset(seed=0, options={"subject": "S02", "trial": 1})
    frames = corpus.recordings[("S02", 1)].signals
    for _ in range(30):
        obs, *_ = e.step(0)
    shown = frames[11:31]  # 31 frames shown so far, the window holds the latest 20
    np.testing.assert_allclose(obs["cues"], np.nan_to_num(shown, nan=0.0), rtol=1e-6, atol=1e-4)
    np.testing.assert_array_equal(obs["dropout"], np.isnan(shown))
    with pytest.raises(ValueError, match="no trial"):
        e.reset(options={"subject": "S02", "trial": 9})
    e.close()


def _oracle_run(e, steps, options):
    from controllers.policies import OraclePolicy

    obs, info = e.reset(seed=0, options=options)
    policy = OraclePolicy()
    policy.reset(e.instruments)
    for _ in range(steps):
        obs, _, term, trunc, info = e.step(policy.act(obs, info))
        if term or trunc:
            break
    return info


def test_a_corpus_surgeon_waits_with_the_open_hand_held_out_and_is_served_as_the_synthetic_one(
        tmp_path):
    surgeon = SurgeonConfig(n_subjects=1, n_trials=1, seed=0)
    save_corpus(SyntheticSurgeon(surgeon).corpus(), tmp_path / "c")
    replay = ScrubNurseEnv(corpus=tmp_path / "c")
    synthetic = ScrubNurseEnv(config=EnvConfig(surgeon=surgeon))
    options = {"subject": "S01", "trial": 1}
    served = [_oracle_run(e, 700, options)["requests_done"] for e in (replay, synthetic)]
    state = replay.channels.index("kinect.handRight_state")
    frames = replay._held_pose(replay._corpus.recordings[("S01", 1)].signals, 2)
    replay.close(), synthetic.close()
    assert served[0] == served[1] >= 3  # the recorded hand state at a request's end is closed
    assert frames[:, state].tolist() == [1.0, 1.0] and np.isfinite(frames).all()


def test_a_rejected_corpus_in_reset_options_leaves_the_env_as_it_was(tmp_path):
    from ttsnet.corpus import Corpus

    corpus = SyntheticSurgeon(SurgeonConfig(n_subjects=1, n_trials=1)).corpus()
    order = corpus.channels[1:] + corpus.channels[:1]
    swapped = Corpus(corpus.rate_hz, order, corpus.instruments, corpus.events,
                     {k: type(r)(r.subject, r.trial, np.roll(r.signals, -1, axis=1))
                      for k, r in corpus.recordings.items()})
    save_corpus(swapped, tmp_path / "swapped")
    save_corpus(corpus, tmp_path / "same")
    e = ScrubNurseEnv()
    with pytest.raises(ValueError, match="channel 0 'myo.emg_2'.*channel 0 'myo.emg_1'"):
        e.reset(options={"corpus": tmp_path / "swapped"})
    assert e._corpus is None and e.channels == ScrubNurseEnv().channels
    e.reset(seed=0)
    assert e.step(0)[0]["cues"].shape == e.observation_space["cues"].shape
    e.reset(seed=0, options={"corpus": tmp_path / "same"})
    assert e._corpus is not None
    e.reset(seed=0, options={"corpus": None})  # back to the synthetic surgeon
    assert e._corpus is None and e.subject in e._surgeon.subject_ids
    e.close()


def test_a_reset_that_fails_on_its_options_changes_neither_the_corpus_nor_the_random_stream(
        tmp_path):
    save_corpus(SyntheticSurgeon(SurgeonConfig(n_subjects=1, n_trials=1)).corpus(),
                tmp_path / "one")
    tried, untouched = ScrubNurseEnv(), ScrubNurseEnv()
    for e in (tried, untouched):
        e.reset(seed=3)
    for options in ({"corpus": tmp_path / "one", "subject": "S05"},
                    {"corpus": tmp_path / "one", "trial": 2}):
        with pytest.raises(ValueError, match="unknown subject|has no trial"):
            tried.reset(seed=11, options=options)
        assert tried._corpus is None  # the corpus of the failed reset is not replayed
    # an unseeded reset goes on with the stream of the last reset that succeeded
    for _ in range(3):
        a, b = tried.reset()[1], untouched.reset()[1]
        assert (a["subject"], a["trial"]) == (b["subject"], b["trial"])
        assert a["subject"] in tried._surgeon.subject_ids
    tried.close(), untouched.close()


def test_a_deep_copied_or_pickled_env_goes_on_exactly_as_the_original():
    import copy
    import pickle

    from controllers.policies import OraclePolicy

    e = ScrubNurseEnv()
    obs, info = e.reset(seed=4, options={"subject": "S02", "trial": 1})
    policy = OraclePolicy()
    policy.reset(e.instruments)
    for _ in range(120):
        obs, _, _, _, info = e.step(policy.act(obs, info))
    twins = [copy.deepcopy(e), pickle.loads(pickle.dumps(e))]
    runs = []
    for env in [e] + twins:
        p, o, i, run = copy.deepcopy(policy), obs, info, []
        for _ in range(300):
            o, r, term, trunc, i = env.step(p.act(o, i))
            run.append((o, r, term, trunc))
        runs.append(run)
    assert all(_same(runs[0], run) for run in runs[1:])
    assert runs[0][-1][0]["delivered"].sum() > obs["delivered"].sum()  # served after the copy
    for env in [e] + twins:
        env.close()


def test_frames_larger_than_the_scene_framebuffer_render():
    e = ScrubNurseEnv(render_mode="rgb_array", width=1600, height=90)
    e.reset(seed=0)
    frame = e.render()
    e.close()
    assert frame.shape == (90, 1600, 3) and frame.std() > 5


def test_a_numpy_integer_frame_size_renders_and_a_bool_one_is_rejected():
    e = gym.make("ornurse/ScrubNurse-v0", render_mode="rgb_array", width=np.int64(32),
                 height=np.int32(24))
    e.reset(seed=0)
    frame = e.render()
    e.close()
    assert frame.shape == (24, 32, 3) and type(e.unwrapped.width) is int
    for bad, message in [(dict(width=True), "width must be a positive integer \\(pixels\\), got True"),
                         (dict(height=np.int64(0)), "height must be a positive integer"),
                         (dict(width=32.0), "width must be a positive integer")]:
        with pytest.raises(ValueError, match=message):
            ScrubNurseEnv(render_mode="rgb_array", **bad)


def test_render_without_a_render_mode_warns_as_gymnasiums_mujoco_envs_do(env):
    env.reset(seed=0)
    with pytest.warns(UserWarning, match=r'without specifying any render mode.*'
                                         r'gym.make\("ornurse/ScrubNurse-v0", render_mode="rgb_array"\)'):
        assert env.render() is None


def test_rgb_array_rendering_and_the_video_helper(tmp_path):
    e = ScrubNurseEnv(render_mode="rgb_array", width=160, height=120, camera="nurse")
    e.reset(seed=1)
    frames = [e.render()]
    for _ in range(3):
        e.step(2)
        frames.append(e.render())
    e.close()
    assert frames[0].shape == (120, 160, 3) and frames[0].dtype == np.uint8
    assert frames[0].std() > 5  # a picture, not a blank
    for name in ("clip.gif", "clip.mp4"):
        assert write_video(tmp_path / name, frames).stat().st_size > 1000
    with pytest.raises(ValueError, match="mp4 or .gif"):
        write_video(tmp_path / "clip.avi", frames)
    with pytest.raises(ValueError, match="frame 1 must be an H x W x 3 uint8 image"):
        write_video(tmp_path / "odd.mp4", [frames[0], frames[1][:60]])
    with pytest.raises(ValueError, match="no frames"):
        write_video(tmp_path / "empty.mp4", [])


def test_video_writer_appends_frames_one_at_a_time(tmp_path):
    frame = np.zeros((48, 64, 3), np.uint8)
    with VideoWriter(tmp_path / "ramp.mp4", fps=10) as writer:
        for k in range(30):
            frame[:, : 2 * k + 2] = 200
            writer.append(frame)
    assert writer.count == 30
    import imageio.v2 as imageio
    with imageio.get_reader(tmp_path / "ramp.mp4") as reader:
        assert reader.count_frames() == 30


def test_a_video_that_ffmpeg_could_not_write_is_an_error_not_a_returned_path(tmp_path, monkeypatch):
    import or_env.video as video

    frame = np.zeros((16, 16, 3), np.uint8)
    (tmp_path / "taken.mp4").mkdir()
    # before: ffmpeg printed "Is a directory" and write_video returned the path
    with pytest.raises(ValueError, match="taken.mp4' is a directory, not a video file"):
        write_video(tmp_path / "taken.mp4", [frame])
    for fps in (1e-6, float("inf"), "5"):  # 1e-6: a 261-byte file ffmpeg could not finish
        with pytest.raises(ValueError, match=r"fps must be a number in \[0.1, 1000\]"):
            write_video(tmp_path / "slow.mp4", [frame], fps=fps)

    class SilentFailure:  # an encoder that exits with an error and leaves junk (a full disk)
        def __init__(self, path, **_):
            self.path = path

        def append_data(self, _):
            Path(self.path).write_bytes(b"\x00" * 261)

        def close(self):
            pass

    monkeypatch.setattr(video.imageio, "get_writer", SilentFailure)
    with pytest.raises(ValueError, match="ffmpeg did not write a readable video to .*broken.mp4"):
        write_video(tmp_path / "broken.mp4", [frame, frame])


def test_an_mp4_of_odd_sized_frames_is_padded_to_the_even_size_h264_needs(tmp_path):
    import imageio.v2 as imageio

    frame = np.zeros((121, 161, 3), np.uint8)
    frame[:, -1] = 255  # the last column: copied into the padding
    for count in (3, 40):  # libx264 refused these: an empty file, or ffmpeg's broken pipe
        path = write_video(tmp_path / f"odd{count}.mp4", [frame] * count)
        with imageio.get_reader(path) as reader:
            first = reader.get_data(0)
            assert reader.count_frames() == count
        assert first.shape == (122, 162, 3)
        assert first[:, -1].mean() > 200 and first[:, :100].mean() < 30


def test_bad_reset_options_and_config_values_are_rejected(env):
    with pytest.raises(ValueError, match="unknown keys"):
        env.reset(options={"subjet": "S01"})
    with pytest.raises(ValueError, match="unknown subject"):
        env.reset(options={"subject": "nobody"})
    with pytest.raises(ValueError, match="options must be a dict"):
        env.reset(options="S01")
    for trial in (99, 1.0, True):
        with pytest.raises(ValueError, match="has no trial"):
            env.reset(options={"subject": "S01", "trial": trial})
    with pytest.raises(ValueError, match="window"):
        EnvConfig(window=0)
    for bad, message in [(dict(max_wait_s=float("nan")), "max_wait_s must be a finite number"),
                         (dict(handover_low=(0, 0)), "handover_low must be 3 finite"),
                         (dict(waiting_chunk=0), "waiting_chunk must be a positive integer"),
                         (dict(window=True), "window must be a positive integer"),
                         # 10**7 frames: a 2 GB observation space, built before the first reset
                         (dict(window=10**7), r"window must be a positive integer <= 72000 frames"),
                         (dict(waiting_chunk=10**9), r"waiting_chunk must be a positive integer <= 72000"),
                         (dict(capture_radius=0.0), "capture_radius must be a finite number > 0")]:
        with pytest.raises(ValueError, match=message):
            EnvConfig(**bad)
    with pytest.raises(ValueError, match="render_mode"):
        ScrubNurseEnv(render_mode="video")


def test_a_handover_point_out_of_the_arms_reach_is_a_config_error_at_construction():
    from controllers.ik import UnreachableTargetError
    from or_env.surgeon_figure import FigureConfig

    # 2.6 m up: before, accepted here and an UnreachableTargetError at the first fetch's transit
    with pytest.raises(ConfigError, match=r"FigureConfig.nominal_hand \(0.45, -0.01, 2.6\) m is out "
                                          r"of the arm's reach.*the staging pose of the scalpel") as err:
        ScrubNurseEnv(config=EnvConfig(figure=FigureConfig(nominal_hand=(0.45, -0.01, 2.6))))
    assert not isinstance(err.value, UnreachableTargetError)
    with pytest.raises(ConfigError, match="nominal_hand must be 3 finite coordinates"):
        FigureConfig(nominal_hand=(0.45, float("nan"), 1.26))


def _fake_timeline(waiting_value=7.0):
    signals = np.arange(10, dtype=float)[:, None] * np.ones((1, 2))
    events = [Event("A", 1, 2, 4, "give", "scalpel"), Event("A", 1, 5, 7, "keep", None),
              Event("A", 1, 7, 9, "give", "hemostat")]
    return SurgeonTimeline(signals, events, lambda n: np.full((n, 2), waiting_value), 20.0, 3)


def test_timeline_inserts_waiting_frames_until_the_right_instrument_arrives():
    tl = _fake_timeline()
    shown = []
    for _ in range(6):  # frames 0..3 play, then the surgeon waits (request 1 ended at frame 4)
        tl.mark_started()
        shown.append(tl.frame()[0])
        tl.advance(robot_idle=True)
    assert shown == [0, 1, 2, 3, 7, 7] and tl.waiting and tl.t == 4
    assert not tl.deliver("hemostat")  # the wrong kind is not taken
    assert tl.refuse() and not tl.refuse()  # presented again (or another wrong one): no new error
    assert tl.deliver("scalpel") and not tl.waiting
    req = tl.requests[0]
    assert (req.idle_frames, req.wrong_deliveries, req.robot_idle_frames) == (2, 1, 6)
    log = req.as_dict(20.0)
    # taken at step 6 of a request shown from step 2 that ended after step 3
    assert log["handover_s"] == log["idle_from_start_s"] == pytest.approx((6 - 2 + 1) / 20.0)
    assert log["surgeon_idle_s"] == log["idle_from_end_s"] == pytest.approx(2 / 20.0)
    tl.advance(robot_idle=False)
    assert tl.frame()[0] == 5  # the recording resumes where it stopped


def test_timeline_rejects_events_outside_the_recording():
    with pytest.raises(ValueError, match="outside"):
        SurgeonTimeline(np.zeros((5, 2)), [Event("A", 1, 3, 9, "give", "scalpel")],
                        lambda n: np.zeros((n, 2)), 20.0)


def test_human_rendering_without_a_display_is_a_clear_error(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    e = ScrubNurseEnv(render_mode="human")
    with pytest.raises(RuntimeError, match="needs a display"):
        e.reset(seed=0)
    e.close()
    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.setenv("MUJOCO_GL", "egl")
    e = ScrubNurseEnv(render_mode="human")
    with pytest.raises(RuntimeError, match="MUJOCO_GL=egl cannot"):
        e.reset(seed=0)
    e.close()


@pytest.mark.skipif(Path("/tmp/.X11-unix/X99").exists(), reason="an X server runs on :99 here")
def test_human_rendering_with_a_display_that_names_no_x_server_raises_instead_of_exiting():
    import os
    import subprocess
    import sys

    # GLFW's failure inside MuJoCo's viewer ends the interpreter: it must be a RuntimeError first
    code = ("from or_env.env import ScrubNurseEnv\n"
            "e = ScrubNurseEnv(render_mode='human')\n"
            "try:\n    e.reset(seed=0)\n"
            "except RuntimeError as err:\n    print('RuntimeError:', err)\n"
            "print('still running')\n")
    env = {**os.environ, "DISPLAY": ":99", "MUJOCO_GL": "glfw"}
    env.pop("WAYLAND_DISPLAY", None)
    run = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 0, run.stderr
    assert "RuntimeError: render_mode='human' could not open a window: GLFW did not start" in run.stdout
    assert run.stdout.rstrip().endswith("still running")


def test_frame_skip_and_dt_follow_from_the_model_timestep_and_the_cue_clock(env):
    from or_env.channels import RATE_HZ

    assert env.frame_skip * env.model.opt.timestep == pytest.approx(env.dt)
    assert env.dt == pytest.approx(1.0 / RATE_HZ) and env.frame_skip == 25
    assert env.metadata["render_fps"] == round(1.0 / env.dt) == 20


def test_a_corpus_sampled_at_another_rate_is_rejected_naming_both_rates(tmp_path):
    from ttsnet.corpus import Corpus

    corpus = SyntheticSurgeon(SurgeonConfig(n_subjects=1, n_trials=1)).corpus()
    slow = Corpus(10.0, corpus.channels, corpus.instruments, corpus.events, corpus.recordings)
    save_corpus(slow, tmp_path / "slow")
    with pytest.raises(ValueError, match="sampled at 10 Hz.*20 Hz"):
        ScrubNurseEnv(corpus=tmp_path / "slow")
    e = ScrubNurseEnv()
    with pytest.raises(ValueError, match="sampled at 10 Hz.*20 Hz"):
        e.reset(options={"corpus": tmp_path / "slow"})
    e.close()


def test_a_corpus_may_list_instruments_it_never_requests_but_not_request_one_the_tray_lacks(
        tmp_path):

    from ttsnet.corpus import Corpus

    corpus = SyntheticSurgeon(SurgeonConfig(n_subjects=1, n_trials=1)).corpus()
    listed = Corpus(corpus.rate_hz, corpus.channels, corpus.instruments + ["bone saw"],
                    corpus.events, corpus.recordings)
    save_corpus(listed, tmp_path / "listed")
    ScrubNurseEnv(corpus=tmp_path / "listed").close()
    first = next(i for i, e in enumerate(corpus.events) if e.label == "give")
    sawing = list(corpus.events)
    sawing[first] = replace(sawing[first], instrument="bone saw")
    save_corpus(Corpus(corpus.rate_hz, corpus.channels, listed.instruments, sawing,
                       corpus.recordings), tmp_path / "sawing")
    with pytest.raises(ValueError, match=r"requests instruments the tray lacks: \['bone saw'\]"):
        ScrubNurseEnv(corpus=tmp_path / "sawing")
    unnamed = list(corpus.events)
    unnamed[first] = replace(unnamed[first], instrument=None)  # the corpus format allows it
    save_corpus(Corpus(corpus.rate_hz, corpus.channels, corpus.instruments, unnamed,
                       corpus.recordings), tmp_path / "unnamed")
    # before: accepted here, then "requests None, which the tray lacks" at some resets only
    with pytest.raises(ValueError, match=r"unnamed': 1 give event\(s\) name no instrument \(the "
                                         r"first: S01/1 frames"):
        ScrubNurseEnv(corpus=tmp_path / "unnamed")


def test_depth_array_rendering_gives_metres_from_the_camera():
    e = ScrubNurseEnv(render_mode="depth_array", width=80, height=60, camera="nurse")
    e.reset(seed=0)
    depth = e.render()
    e.close()
    assert depth.shape == (60, 80) and depth.dtype == np.float32
    assert 0.1 < float(np.median(depth)) < 10.0  # the room, metres away, not a blank buffer


def test_sensor_settings_that_are_lists_or_mean_sd_pairs_are_not_read_as_ranges():
    # other_speaker_angles lists where the team stands, wear_roll is (mean, sd): neither is (lo, hi)
    kinect = KinectConfig(other_speaker_angles=(0.5, -0.6, 0.1))
    myo = MyoConfig(wear_roll=(-0.4, 0.1))
    surgeon = SyntheticSurgeon(SurgeonConfig(n_subjects=1, n_trials=1,
                                             sensors=Sensors(kinect=kinect, myo=myo)))
    signals = surgeon.trial("S01", 1)[0].signals
    assert signals.shape[1] == 50 and 0.0 < float(np.isnan(signals).mean()) < 0.05


@pytest.mark.parametrize("make, message", [
    (lambda: StyleConfig(yaw_amp=float("nan")), "StyleConfig.yaw_amp must hold finite numbers"),
    (lambda: StyleConfig(speech_conf=(0.95, 0.55)), r"speech_conf must be an ordered \(lo, hi\)"),
    (lambda: StyleConfig(eeg_offset_sd=-1.0), "StyleConfig.eeg_offset_sd must be >= 0"),
    (lambda: RequestCues(speech_edge=float("nan")), "RequestCues.speech_edge must hold finite"),
    (lambda: Distractors(p_talk_self=5.0), r"Distractors.p_talk_self must lie in \[0, 1\]"),
    (lambda: WaitingConfig(repeat_every=(0.0, 0.5)), "must be > 0 frames"),
    (lambda: ProcedureGrammar(preference_concentration=float("inf")),
     "preference_concentration must hold finite"),
    (lambda: ProcedureGrammar(hemostat_counts=(2.5, 3, 4, 5)), "hemostat_counts must be integers"),
    (lambda: SpeechConfig(answer_delay_s=float("inf")), "answer_delay_s must hold finite"),
    (lambda: SpeechConfig(latency_s=True), "latency_s must hold finite numbers"),
    (lambda: EnvConfig(speech=None), "EnvConfig.speech must be a SpeechConfig, got None"),
    (lambda: EnvConfig(surgeon={"n_subjects": 2}), "EnvConfig.surgeon must be a SurgeonConfig"),
    (lambda: SurgeonConfig(style=None), "SurgeonConfig.style must be a StyleConfig, got None"),
    (lambda: SurgeonConfig(p_second_keep="0.5"), r"p_second_keep must lie in \[0, 1\], got '0.5'"),
    # the sensors: a zero quantisation step divided every sample by zero (all NaN "dropouts"),
    # |rho| >= 1 made the AR(1) noise NaN, an unknown electrode was silently no site
    (lambda: Resolution(emg=0.0), "Resolution.emg must be > 0"),
    (lambda: KinectConfig(head_noise_rho=1.0), r"head_noise_rho must lie in \(-1, 1\)"),
    (lambda: WorkRhythm(wander_rho=-1.5), r"WorkRhythm.wander_rho must lie in \(-1, 1\)"),
    (lambda: KinectConfig(flicker_prob=2.0), r"KinectConfig.flicker_prob must lie in \[0, 1\]"),
    (lambda: KinectConfig(hand_noise=-0.1), "KinectConfig.hand_noise must be >= 0"),
    (lambda: KinectConfig(right_hand_home=(0.1,)), r"right_hand_home must be an \(x, y, z\) triple"),
    (lambda: KinectConfig(other_speaker_angles=()), "other_speaker_angles must name at least one"),
    (lambda: KinectConfig(other_speech_conf=(0.8, 0.4)), r"other_speech_conf must be a \(lo, hi\)"),
    (lambda: MyoConfig(gravity=0.0), "MyoConfig.gravity must be > 0"),
    (lambda: MyoConfig(wear_roll=(-0.4, -0.1)), r"wear_roll must be a \(mean, sd\) pair with sd >= 0"),
    (lambda: EpocConfig(frontal_sites=("AF3", "Fz")), r"frontal_sites names no Epoc electrode: \['Fz'\]"),
    (lambda: Dropouts(myo_frames=(1.5, 3)), "Dropouts.myo_frames must be a .* whole frames >= 1"),
    (lambda: Dropouts(eeg_per_min=-1.0), "Dropouts.eeg_per_min must be >= 0"),
    (lambda: Sensors(kinect=None), "Sensors.kinect must be a KinectConfig, got None"),
    (lambda: Sensors(drift_step=float("nan")), "Sensors.drift_step must hold finite numbers"),
    (lambda: replace(DIFFICULTIES["default"], noise_scale=-1.0), "Difficulty.noise_scale must be >= 0"),
    (lambda: replace(DIFFICULTIES["default"], speech_prob=(0.5, 1.5)), r"speech_prob must lie in \[0, 1\]"),
])
def test_a_surgeon_or_speech_setting_that_is_not_a_finite_number_in_range_is_a_config_error(
        make, message):
    # before: NaN turned half the signals into dropouts, inf or a reversed range failed deep
    # inside numpy, a bool read as 1
    with pytest.raises(ConfigError, match=message):
        make()


def test_reset_info_has_the_keys_every_step_info_has(env):
    _, at_reset = env.reset(seed=2)
    _, _, _, _, at_step = env.step(0)
    # before: no reward_terms at reset, so a logger reading the step's keys failed on record one
    assert set(at_step) - {"request", "episode_requests"} <= set(at_reset)
    assert at_reset["reward_terms"] == {"surgeon_idle": 0.0, "wrong_delivery": 0.0}


def test_rendering_in_a_process_forked_after_an_egl_render_is_an_error_not_a_hang(monkeypatch):
    import os

    import or_env.env as env_module

    # as in a worker forked by an async vector env after the parent rendered: before, render()
    # never returned (EGL's state does not survive fork)
    monkeypatch.setenv("MUJOCO_GL", "egl")
    monkeypatch.setattr(env_module, "_RENDERED_IN", os.getpid() + 1)
    e = ScrubNurseEnv(render_mode="rgb_array", width=32, height=24)
    e.reset(seed=0)
    with pytest.raises(RuntimeError, match=r"forked from one that had already rendered with EGL.*"
                                           r"forkserver"):
        e.render()
    monkeypatch.setattr(env_module, "_RENDERED_IN", None)  # a process that never rendered: fine
    assert e.render().shape == (24, 32, 3)
    e.close()
