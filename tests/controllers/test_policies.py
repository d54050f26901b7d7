"""Decision policies on scripted observations, and on the environment."""

import numpy as np
import pytest

from controllers.actions import ASK, CANCEL, NOOP, PREPARE, PRESENT, fetch, park, stage
from controllers.handover import PHASE_NAMES
from controllers.policies import (AskConfig, OraclePolicy, ProactiveConfig, ProactivePolicy,
                                  ProactiveV0Config, ProactiveV0Policy, ReactivePolicy)
from ttsnet.errors import InputError

KINDS = ["scalpel", "forceps", "retractor", "scissors", "hemostat", "needle"]
K = len(KINDS)
PH = {n: i for i, n in enumerate(PHASE_NAMES)}


def obs(heard=(0, 0), delivered=0, last=(0, 0, 0), tray=(1,) * 6, silent=False, m=4, target=0,
        held=0, phase="ready", hand_out=0, spare=None):
    d = np.zeros(6, np.int64)
    d[0] = delivered
    o = {"heard": np.array(heard), "delivered": d, "last_delivered": np.array(last),
         "target": target, "held": held, "phase": PH[phase], "hand_out": hand_out,
         "tray": np.array(tray), "cues": np.zeros((20, m), np.float32),
         "dropout": np.full((20, m), int(silent), np.int8)}
    if spare is not None:  # a room with a spare tray
        o["spare"] = np.array(spare)
    return o


class ScriptedTurn:
    """A stand-in for controllers.turn.LazyTurn: the scripted p(give) values, one per frame."""

    n_channels = 4

    def __init__(self, ps):
        self.ps, self.k, self.frames, self.asked = list(ps), -1, [], 0

    def reset(self):
        self.k = -1

    def observe(self, frame):
        self.frames.append(frame)
        self.k += 1

    def probability(self):
        self.asked += 1
        return self.ps[min(self.k, len(self.ps) - 1)]


class FixedWhat:
    instruments = KINDS

    def __init__(self, probabilities: dict):
        self.p = probabilities

    def probability_vector(self, history):
        p = np.full(len(KINDS), 1e-6)
        for kind, value in self.p.items():
            p[KINDS.index(kind)] = value
        return p / p.sum()


def run(policy, observations, infos=None):
    policy.reset(KINDS, 4)
    infos = infos or [{}] * len(observations)
    return [policy.act(o, i) for o, i in zip(observations, infos)]


def test_reactive_fetches_the_recognised_name_and_waits_above_the_tray():
    actions = run(ReactivePolicy(), [obs(phase="idle")] + [obs()] * 2 + [obs(heard=(5, 1))]
                  + [obs(heard=(5, 1), target=5, phase="to_slot")] * 2)
    assert actions == [PREPARE, NOOP, NOOP, fetch(4), NOOP, NOOP]


def test_reactive_home_waits_at_home():
    policy = ReactivePolicy(wait_above_tray=False)
    assert policy.name == "reactive-home"
    assert run(policy, [obs(phase="idle")] * 3) == [NOOP] * 3


def test_a_fetch_the_tray_cannot_serve_yet_is_asked_again_until_it_can():
    empty = [1, 1, 1, 1, 0, 1]  # the last hemostat is still in the surgeon's hand
    actions = run(ReactivePolicy(), [obs(heard=(5, 1), tray=empty)] * 3 + [obs(heard=(5, 1))] * 2)
    assert actions == [NOOP, NOOP, NOOP, fetch(4), fetch(4)]


def test_a_silent_request_is_resolved_by_asking_when_the_hand_is_held_out():
    ask = AskConfig(hand_out_s=0.2, again_s=1.0)  # 4 frames, 20 frames
    actions = run(ReactivePolicy(ask=ask), [obs(hand_out=1)] * 30)
    assert actions.index(ASK) == 3  # the 4th frame of the hand held out
    assert actions.count(ASK) == 2 and actions[23] == ASK  # asked again after 1 s unanswered
    actions = run(ReactivePolicy(ask=ask), [obs(hand_out=1)] * 3 + [obs(hand_out=1, heard=(2, 1))] * 10)
    assert ASK not in actions  # the name came first


def test_proactive_stages_its_guess_and_presents_at_once_when_sure():
    what = FixedWhat({"hemostat": 0.95, "needle": 0.05})
    policy = ProactivePolicy(None, what, ProactiveConfig(present_now=0.9, present_when=0.6))
    actions = run(policy, [obs(), obs(target=5, held=5, phase="staged")])
    assert actions == [fetch(KINDS.index("hemostat")), PRESENT]
    assert policy.predicted == "hemostat"


def test_proactive_stages_an_uncertain_guess_and_presents_it_when_ttsnet_signals():
    what = FixedWhat({"retractor": 0.7, "needle": 0.3})
    turn = ScriptedTurn([0.1, 0.1, 0.8, 0.8, 0.8])
    policy = ProactivePolicy(turn, what, ProactiveConfig(present_now=0.9, present_when=0.6,
                                                         threshold=0.6, confirm_frames=2))
    staged = obs(target=3, held=3, phase="staged")
    actions = run(policy, [obs(), staged, staged, staged, staged])
    assert actions == [stage(2, K), NOOP, NOOP, PRESENT, PRESENT]


def test_proactive_does_not_present_a_guess_below_present_when_but_asks_at_the_signal():
    what = FixedWhat({"retractor": 0.5, "needle": 0.5})
    turn = ScriptedTurn([0.9])
    policy = ProactivePolicy(turn, what, ProactiveConfig(present_now=0.9, present_when=0.6, confirm_frames=1))
    staged = obs(target=3, held=3, phase="staged")
    actions = run(policy, [obs(), staged, staged])
    assert PRESENT not in actions and ASK in actions


def test_a_recognised_name_other_than_the_staged_guess_swaps_to_it():
    what = FixedWhat({"retractor": 0.7, "needle": 0.3})
    policy = ProactivePolicy(None, what, ProactiveConfig(present_now=0.9))
    staged = obs(target=3, held=3, phase="staged")
    actions = run(policy, [obs(), staged, obs(heard=(6, 1), target=3, held=3, phase="staged")])
    assert actions == [stage(2, K), NOOP, fetch(KINDS.index("needle"))]


def test_the_named_staged_guess_is_presented():
    what = FixedWhat({"retractor": 0.7, "needle": 0.3})
    policy = ProactivePolicy(None, what, ProactiveConfig(present_now=0.9))
    actions = run(policy, [obs(), obs(heard=(3, 1), target=3, held=3, phase="staged")])
    assert actions == [stage(2, K), PRESENT]


def test_proactive_parks_a_likely_runner_up_beside_the_hand_before_staging_its_guess():
    what = FixedWhat({"retractor": 0.7, "needle": 0.3})
    policy = ProactivePolicy(None, what, ProactiveConfig(present_now=0.9, park_min=0.2))
    actions = run(policy, [obs(spare=(0, 0)), obs(spare=(0, 0), target=6, phase="to_slot"),
                           obs(spare=(0, 0), target=6, held=6, phase="return"),
                           obs(spare=(0, 6), phase="home")])
    assert actions == [park(5, K), NOOP, NOOP, stage(2, K)]


def test_an_unlikely_runner_up_one_already_parked_or_a_full_spare_tray_is_not_parked():
    for p_needle, spare in ((0.1, (0, 0)), (0.3, (6, 0)), (0.3, (1, 4))):
        what = FixedWhat({"retractor": 1.0 - p_needle, "needle": p_needle})
        policy = ProactivePolicy(None, what, ProactiveConfig(present_now=0.95, park_min=0.2))
        assert run(policy, [obs(spare=spare)]) == [stage(2, K)], (p_needle, spare)


def test_a_name_heard_while_parking_is_fetched_at_once():
    what = FixedWhat({"retractor": 0.7, "needle": 0.3})
    policy = ProactivePolicy(None, what, ProactiveConfig(present_now=0.9, park_min=0.2))
    actions = run(policy, [obs(spare=(0, 0)), obs(spare=(0, 0), heard=(3, 1), target=6, held=6,
                                                  phase="lift")])
    assert actions == [park(5, K), fetch(KINDS.index("retractor"))]


def test_a_refusal_swaps_to_the_next_guess():
    what = FixedWhat({"retractor": 0.96, "needle": 0.04})
    policy = ProactivePolicy(None, what, ProactiveConfig(present_now=0.9, present_when=0.6))
    presenting = obs(target=3, held=3, phase="present")
    actions = run(policy, [obs(), presenting, presenting],
                  [{"refusals": 0}, {"refusals": 0}, {"refusals": 1}])
    assert actions[0] == fetch(2)
    assert actions[2] == fetch(KINDS.index("needle"))  # the only other likely kind: sure now


def test_a_second_wrong_guess_in_one_request_swaps_again():
    what = FixedWhat({"retractor": 0.5, "needle": 0.3, "forceps": 0.2})
    policy = ProactivePolicy(None, what, ProactiveConfig(present_now=0.1))
    retractor, needle = (obs(target=k, held=k, phase="present") for k in (3, 6))
    actions = run(policy, [obs(), retractor, retractor, needle, needle],
                  [{"refusals": r} for r in (0, 0, 1, 1, 2)])
    assert actions[2] == fetch(KINDS.index("needle"))
    assert actions[3] == NOOP  # on its way: the needle is being presented
    assert actions[4] == fetch(KINDS.index("forceps"))  # the env counts a wrong delivery once


@pytest.mark.parametrize("make", [ReactivePolicy,
                                  lambda: ProactivePolicy(None, FixedWhat({"needle": 0.9})),
                                  lambda: ProactiveV0Policy(ScriptedTurn([0.0]),
                                                            FixedWhat({"needle": 0.9}))])
def test_a_refused_named_kind_was_misheard_so_the_nurse_asks_again_and_trusts_no_repeat(make):
    policy = make()
    scissors, hemostat = KINDS.index("scissors") + 1, KINDS.index("hemostat") + 1
    presenting = obs(heard=(hemostat, 1), target=hemostat, held=hemostat, phase="present",
                     hand_out=1)
    frames = [(obs(heard=(hemostat, 1), hand_out=1), {"refusals": 0}),
              (presenting, {"refusals": 1}),  # the surgeon shook her head: not the hemostat
              (obs(heard=(hemostat, 2), target=hemostat, held=hemostat, phase="present",
                   hand_out=1), {"refusals": 1}),  # the answer misheard the same way
              (obs(heard=(scissors, 3), target=hemostat, held=hemostat, phase="present",
                   hand_out=1), {"refusals": 1})]
    policy.reset(KINDS, 4)
    actions = [policy.act(o, i) for o, i in frames]
    assert actions[0] == fetch(hemostat - 1)
    assert actions[1] == ASK  # at once, not after AskConfig.again_s
    assert actions[2] == ASK  # the repeated wrong name is not trusted: asked again
    assert actions[3] == fetch(scissors - 1)


def test_ttsnet_is_only_asked_while_its_answer_can_change_what_the_arm_does():
    what = FixedWhat({"hemostat": 0.95})
    turn = ScriptedTurn([0.1])
    policy = ProactivePolicy(turn, what, ProactiveConfig(present_now=0.9))
    run(policy, [obs()] * 10)
    assert turn.asked == 0 and len(turn.frames) == 10  # fed every frame, never classified


def test_a_one_hot_model_never_makes_a_kind_the_tray_has_run_out_of_the_guess():
    class OneHot(FixedWhat):
        def probability_vector(self, history):
            return np.eye(len(KINDS))[0]  # the scalpel, certainly

    policy = ProactivePolicy(None, OneHot({}), ProactiveConfig(present_now=0.9))
    action = run(policy, [obs(tray=[0, 1, 0, 1, 1, 1])])[0]
    assert action == stage(1, K) and policy.predicted == "forceps"  # the first kind left


def test_a_kind_the_tray_has_run_out_of_is_never_guessed():
    what = FixedWhat({"hemostat": 0.6, "needle": 0.4})
    policy = ProactivePolicy(None, what, ProactiveConfig(present_now=0.9))
    # the needle is the only likely kind left: sure enough to go straight to the hand
    assert run(policy, [obs(tray=[1, 1, 1, 1, 0, 1])])[0] == fetch(KINDS.index("needle"))


def test_a_stopped_sensor_is_not_trusted():
    turn = ScriptedTurn([0.95])
    policy = ProactivePolicy(turn, FixedWhat({"scalpel": 0.7, "needle": 0.3}),
                             ProactiveConfig(present_now=0.9, present_when=0.6, confirm_frames=1,
                                             sensor_timeout_s=0.05))
    staged = obs(target=1, held=1, phase="staged", silent=True)
    actions = run(policy, [obs(silent=True)] + [staged] * 4)
    assert policy.degraded and PRESENT not in actions
    assert all(np.isnan(f).all() for f in turn.frames)  # the predictor was fed dropouts, not zeros


def test_when_only_hovers_above_the_tray_and_asks_when_ttsnet_signals():
    policy = ProactivePolicy(ScriptedTurn([0.1, 0.9, 0.9]), None,
                             ProactiveConfig(confirm_frames=2), name="when-only")
    actions = run(policy, [obs(phase="idle"), obs(), obs()])
    assert actions == [PREPARE, NOOP, ASK]


def test_proactive_v0_fetches_its_guess_on_ttsnet_and_cancels_a_false_alarm():
    cfg = ProactiveV0Config(threshold=0.6, prepare_threshold=0.5, confirm_frames=1, cancel_after_s=0.5)
    policy = ProactiveV0Policy(ScriptedTurn([0.9] + [0.1] * 30), FixedWhat({"scalpel": 0.9}), cfg)
    actions = run(policy, [obs()] + [obs(target=1)] * 29)
    assert actions[0] == fetch(0) and CANCEL in actions
    assert actions.index(CANCEL) == 11 and policy.false_starts == 1


def test_a_model_from_another_channel_layout_or_tray_is_rejected_at_reset():
    with pytest.raises(ValueError, match="reads 4 cue channels, the environment gives 50"):
        ProactivePolicy(ScriptedTurn([0.1]), None).reset(KINDS, 50)
    with pytest.raises(ValueError, match="tray holds"):
        ProactivePolicy(None, FixedWhat({"scalpel": 1.0})).reset(KINDS[:3], 4)
    with pytest.raises(ValueError, match="needs a turn predictor"):
        ProactivePolicy(None, None)


def test_every_policy_acting_before_reset_or_after_a_failed_reset_says_to_call_reset_first():
    policies = [ReactivePolicy(), OraclePolicy(),
                ProactivePolicy(ScriptedTurn([0.1]), FixedWhat({"scalpel": 1.0})),
                ProactiveV0Policy(ScriptedTurn([0.1]), FixedWhat({"scalpel": 1.0}))]
    for policy in policies:
        name = type(policy).__name__
        with pytest.raises(InputError, match=rf"{name}.act: call reset\(instruments, channels\) first"):
            policy.act(obs(), {"oracle": {"requested": None}})
    proactive = policies[2]
    with pytest.raises(ValueError, match="tray holds"):
        proactive.reset(KINDS[:3], 4)
    with pytest.raises(InputError, match="call reset"):
        proactive.act(obs(), {})
    proactive.reset(KINDS, 4)
    fresh = ProactivePolicy(ScriptedTurn([0.1]), FixedWhat({"scalpel": 1.0}))
    fresh.reset(KINDS, 4)
    assert proactive.act(obs(), {}) == fresh.act(obs(), {}) == fetch(0)


def test_a_model_trained_on_other_channel_names_is_rejected_at_reset_even_at_the_same_count():
    turn = ScriptedTurn([0.1])
    turn.channels = ("a", "b", "c", "d")
    ProactivePolicy(turn, None).reset(KINDS, ["a", "b", "c", "d"])
    ProactivePolicy(turn, None).reset(KINDS, 4)  # a count alone can only be compared by count
    with pytest.raises(ValueError, match="cue channel 1 is 'b', the environment's is 'c'"):
        ProactivePolicy(turn, None).reset(KINDS, ["a", "c", "b", "d"])


def test_oracle_stages_the_next_request_and_presents_lead_seconds_before_it():
    policy = OraclePolicy(lead_s=0.2)
    policy.reset(KINDS)
    infos = [{"oracle": {"requested": "needle", "frames_to_next_request": n}} for n in (10, 6, 4, 3)]
    arm = [obs(), obs(target=6, held=6, phase="staged"), obs(target=6, held=6, phase="staged"),
           obs(target=6, held=6, phase="staged")]
    assert [policy.act(o, i) for o, i in zip(arm, infos)] == [stage(5, K), NOOP, PRESENT, PRESENT]


@pytest.mark.parametrize("make,message", [
    (lambda: ProactiveV0Policy(None, FixedWhat({})), "needs a turn predictor and a next-"),
    (lambda: ProactiveV0Policy(ScriptedTurn([0.0]), None), "needs a turn predictor and a next-"),
    (lambda: ProactiveConfig(present_now=1.5), "present_now"),
    (lambda: ProactiveConfig(confirm_frames=0), "confirm_frames"),
    (lambda: ProactiveV0Config(threshold=0.3, prepare_threshold=0.5), "prepare_threshold <= threshold"),
    (lambda: ProactiveV0Config(cancel_after_s=0.0), "cancel_after_s"),
    (lambda: AskConfig(again_s=0.0), "again_s"),
])
def test_bad_policy_configuration_is_rejected(make, message):
    with pytest.raises(ValueError, match=message):
        make()


def test_reactive_and_oracle_serve_real_requests_and_the_oracle_waits_less():
    from ornurse.experiments.efficiency import run_episode
    from or_env.env import ScrubNurseEnv

    env = ScrubNurseEnv()
    reactive = run_episode(env, ReactivePolicy(), "S01", 1, max_requests=3)
    oracle = run_episode(env, OraclePolicy(), "S01", 1, max_requests=3)
    env.close()
    assert [r["delivered_step"] is not None for r in reactive.requests] == [True] * 3
    r, o = reactive.metrics(), oracle.metrics()
    assert r["surgeon_idle_s_mean"] > 0.5 + 1.0  # recognition latency plus the fetch
    assert o["surgeon_idle_s_mean"] < r["surgeon_idle_s_mean"]
    assert r["wrong_deliveries"] == 0 and o["wrong_deliveries"] == 0
    for m in (r, o):
        assert m["robot_contacts"] == 0
        assert 0.0 < m["max_tool_speed_near_hand_m_s"] <= 0.25


def test_the_policy_history_holds_the_whole_trial_also_for_repeated_instruments():
    from controllers.policies import _History

    kinds = ["scalpel", "hemostat", "needle"]
    history = _History()
    observed = [(0, [0, 0, 0]), (1, [0, 0, 1]), (1, [0, 0, 1]), (2, [0, 1, 2]), (3, [1, 2, 2]),
                (4, [2, 2, 2]), (5, [2, 2, 3])]
    for count, last in observed:
        names = history.update({"delivered": np.array([count, 0, 0]), "last_delivered": np.array(last)},
                               kinds)
    assert names == ["scalpel", "hemostat", "hemostat", "hemostat", "needle"]
    with pytest.raises(ValueError, match="skipped a delivery"):
        history.update({"delivered": np.array([7, 0, 0]), "last_delivered": np.array([3, 3, 3])}, kinds)


def test_a_nurse_whose_recogniser_mishears_half_the_names_still_serves_every_request():
    from or_env.env import EnvConfig, ScrubNurseEnv
    from or_env.speech import SpeechConfig

    env = ScrubNurseEnv(config=EnvConfig(speech=SpeechConfig(confusion_rate=0.5)))
    policy = ReactivePolicy()
    obs, info = env.reset(seed=3, options={"subject": "S01", "trial": 1})
    policy.reset(env.instruments, env.channels)
    terminated = truncated = False
    while not (terminated or truncated):  # a misheard name used to hold the arm until the 60 s
        obs, _, terminated, truncated, info = env.step(policy.act(obs, info))
    env.close()
    assert terminated and not truncated
    assert info["requests_done"] == info["requests_total"] == 15
    # the env counts a wrong delivery once per request, a refusal per presentation
    assert info["refusals"] > info["wrong_deliveries"] > 0
