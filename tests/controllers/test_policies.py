"""Decision policies on scripted observations, and on the environment."""

import numpy as np
import pytest

from controllers.actions import CANCEL, NOOP, PREPARE, fetch
from controllers.policies import OraclePolicy, ProactiveConfig, ProactivePolicy, ReactivePolicy

KINDS = ["scalpel", "forceps", "retractor", "scissors", "hemostat", "needle"]


def obs(heard=(0, 0), delivered=0, last=(0, 0, 0), tray=(1,) * 6, silent=False, m=4, target=0):
    d = np.zeros(6, np.int64)
    d[0] = delivered
    return {"heard": np.array(heard), "delivered": d, "last_delivered": np.array(last),
            "target": target, "held": 0,
            "tray": np.array(tray), "cues": np.zeros((20, m), np.float32),
            "dropout": np.full((20, m), int(silent), np.int8)}


class ScriptedTurn:
    """A stand-in streaming predictor: returns the scripted p(give) values in turn."""

    n_channels = 4

    def __init__(self, ps):
        self.ps, self.k, self.frames = list(ps), 0, []

    def reset(self):
        self.k = 0

    def step(self, frame):
        self.frames.append(frame)
        p = self.ps[min(self.k, len(self.ps) - 1)]
        self.k += 1
        return p


class FixedWhat:
    instruments = KINDS

    def __init__(self, ranking):
        self.ranking = ranking

    def probability_vector(self, history):
        p = np.zeros(len(KINDS))
        for rank, kind in enumerate(self.ranking):
            p[KINDS.index(kind)] = len(self.ranking) - rank
        return p / p.sum()


def run(policy, observations):
    policy.reset(KINDS, 4)
    return [policy.act(o, {}) for o in observations]


def test_reactive_fetches_the_named_instrument_after_the_recognition_latency():
    actions = run(ReactivePolicy(recognition_latency_s=0.5), [obs()] * 3 + [obs(heard=(5, 1))] * 11
                  + [obs(heard=(5, 1), target=5)] * 3)
    assert actions.index(fetch(4)) == 3 + 10  # 0.5 s = 10 frames after the name was heard
    assert actions[-3:] == [NOOP] * 3  # the arm is on it: nothing more to say


def test_a_fetch_the_tray_cannot_serve_yet_is_asked_again_until_it_can():
    empty = [1, 1, 1, 1, 0, 1]  # the last hemostat is still in the surgeon's hand
    actions = run(ReactivePolicy(recognition_latency_s=0.0),
                  [obs(heard=(5, 1), tray=empty)] * 3 + [obs(heard=(5, 1))] * 2)
    assert actions == [NOOP, NOOP, NOOP, fetch(4), fetch(4)]


def test_a_name_heard_for_an_already_served_request_is_ignored():
    # the instrument was handed over before the surgeon finished speaking
    actions = run(ReactivePolicy(), [obs(heard=(5, 1), delivered=1)] * 15)
    assert set(actions) == {NOOP}


def test_proactive_fetches_the_hmm_choice_after_confirm_frames_above_threshold():
    policy = ProactivePolicy(ScriptedTurn([0.1, 0.7, 0.7, 0.7]), FixedWhat(["hemostat", "needle"]),
                             ProactiveConfig(threshold=0.6, prepare_threshold=0.5, confirm_frames=2))
    actions = run(policy, [obs()] * 3 + [obs(target=5)])
    assert actions == [NOOP, NOOP, fetch(KINDS.index("hemostat")), NOOP]
    assert policy.predicted == "hemostat"


def test_proactive_prepares_at_the_lower_threshold_then_fetches_at_the_higher():
    policy = ProactivePolicy(ScriptedTurn([0.45, 0.45, 0.45, 0.8, 0.8]), FixedWhat(["scalpel"]),
                             ProactiveConfig(threshold=0.6, prepare_threshold=0.4, confirm_frames=2))
    assert run(policy, [obs()] * 5) == [NOOP, PREPARE, NOOP, NOOP, fetch(0)]


def test_the_proactive_policy_stays_on_its_choice_until_the_arm_takes_it():
    policy = ProactivePolicy(ScriptedTurn([0.9]), FixedWhat(["scalpel"]), ProactiveConfig(confirm_frames=1))
    assert run(policy, [obs(), obs(), obs(target=1)]) == [fetch(0), fetch(0), NOOP]


def test_proactive_retargets_when_the_recognised_name_disagrees():
    cfg = ProactiveConfig(threshold=0.6, prepare_threshold=0.5, confirm_frames=1, recognition_latency_s=0.1)
    policy = ProactivePolicy(ScriptedTurn([0.9]), FixedWhat(["hemostat"]), cfg)
    actions = run(policy, [obs(), obs(heard=(6, 1), target=5), obs(heard=(6, 1), target=5),
                           obs(heard=(6, 1), target=5)])
    assert actions[0] == fetch(KINDS.index("hemostat"))
    assert fetch(KINDS.index("needle")) in actions


def test_a_false_alarm_is_cancelled_and_counted_as_a_false_start():
    cfg = ProactiveConfig(threshold=0.6, prepare_threshold=0.5, confirm_frames=1, cancel_after_s=0.5)
    policy = ProactivePolicy(ScriptedTurn([0.9] + [0.1] * 30), FixedWhat(["scalpel"]), cfg)
    actions = run(policy, [obs()] + [obs(target=1)] * 29)
    assert actions[0] == fetch(0) and CANCEL in actions
    assert actions.index(CANCEL) == 11 and policy.false_starts == 1


def test_when_only_pre_positions_and_takes_the_instrument_from_the_spoken_name():
    cfg = ProactiveConfig(threshold=0.6, prepare_threshold=0.5, confirm_frames=1, recognition_latency_s=0.1)
    policy = ProactivePolicy(ScriptedTurn([0.9]), None, cfg)
    actions = run(policy, [obs(), obs(heard=(3, 1)), obs(heard=(3, 1)), obs(heard=(3, 1))])
    assert policy.name == "when-only"
    assert actions[0] == PREPARE and fetch(2) in actions


def test_what_only_starts_with_the_hmm_choice_when_the_surgeon_stops_speaking():
    cfg = ProactiveConfig(recognition_latency_s=0.5)
    policy = ProactivePolicy(None, FixedWhat(["retractor"]), cfg)
    actions = run(policy, [obs(), obs(heard=(3, 1))] + [obs(heard=(3, 1), target=3)] * 12)
    assert policy.name == "what-only"
    assert actions[1] == fetch(2) and actions.count(fetch(2)) == 1  # the name agreed


def test_a_kind_the_tray_has_run_out_of_is_never_guessed():
    cfg = ProactiveConfig(confirm_frames=1)
    policy = ProactivePolicy(ScriptedTurn([0.9]), FixedWhat(["hemostat", "needle"]), cfg)
    tray = [1, 1, 1, 1, 0, 1]
    assert run(policy, [obs(tray=tray)])[0] == fetch(KINDS.index("needle"))


def test_a_stopped_sensor_falls_back_to_the_spoken_name():
    cfg = ProactiveConfig(confirm_frames=1, sensor_timeout_s=0.05, recognition_latency_s=0.0)
    turn = ScriptedTurn([0.95])
    policy = ProactivePolicy(turn, FixedWhat(["hemostat"]), cfg)
    actions = run(policy, [obs(silent=True)] * 5 + [obs(silent=True, heard=(1, 1))])
    assert policy.degraded
    assert actions[:5] == [NOOP] * 5 and actions[5] == fetch(0)
    assert all(np.isnan(f).all() for f in turn.frames)  # the predictor was fed dropouts, not zeros


def test_a_model_from_another_channel_layout_is_rejected_at_reset():
    policy = ProactivePolicy(ScriptedTurn([0.1]), None)
    with pytest.raises(ValueError, match="reads 4 cue channels, the environment gives 50"):
        policy.reset(KINDS, 50)
    with pytest.raises(ValueError, match="tray holds"):
        ProactivePolicy(None, FixedWhat(["scalpel"])).reset(KINDS[:3], 4)


def test_oracle_leaves_lead_seconds_before_the_request():
    policy = OraclePolicy(lead_s=0.2)
    policy.reset(KINDS)
    infos = [{"requests_done": 0, "oracle": {"requested": "needle", "frames_to_next_request": n}}
             for n in (10, 6, 4, 3, 0)]
    arm = [0, 0, 0, 6, 6]  # the arm takes the job after the first command
    assert [policy.act(obs(target=a), i) for a, i in zip(arm, infos)] == [NOOP, NOOP, fetch(5), NOOP, NOOP]


@pytest.mark.parametrize("kwargs,message", [
    (dict(threshold=0.3, prepare_threshold=0.5), "prepare_threshold <= threshold"),
    (dict(confirm_frames=0), "confirm_frames"),
    (dict(cancel_after_s=0.0), "cancel_after_s"),
    (dict(recognition_latency_s=-1.0), "recognition_latency_s"),
])
def test_bad_proactive_configuration_is_rejected(kwargs, message):
    with pytest.raises(ValueError, match=message):
        ProactiveConfig(**kwargs)


def test_reactive_and_oracle_serve_real_requests_and_the_oracle_waits_less():
    from ornurse.experiments.efficiency import run_episode
    from or_env.env import ScrubNurseEnv

    env = ScrubNurseEnv()
    reactive = run_episode(env, ReactivePolicy(), "S01", 1, max_requests=2)
    oracle = run_episode(env, OraclePolicy(), "S01", 1, max_requests=2)
    env.close()
    assert [r["delivered_step"] is not None for r in reactive.requests] == [True, True]
    r, o = reactive.metrics(), oracle.metrics()
    assert r["surgeon_idle_s_mean"] > 0.5 + 1.0  # recognition latency plus the fetch
    assert o["surgeon_idle_s_mean"] < r["surgeon_idle_s_mean"]
    assert r["wrong_deliveries"] == 0 and o["wrong_deliveries"] == 0
