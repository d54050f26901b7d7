"""The env's speech recogniser: names only when said, after the env's latency, confusions, "which one?"."""

from __future__ import annotations

import numpy as np
import pytest

from or_env.env import ASK, EnvConfig, ScrubNurseEnv
from or_env.speech import SpeechConfig, SpeechRecogniser
from or_env.surgeon import SyntheticSurgeon
from or_env.timeline import SurgeonTimeline
from ttsnet.corpus import Event

KINDS = ("scalpel", "forceps", "retractor")


def _timeline():
    signals = np.zeros((40, 2))
    events = [Event("A", 1, 5, 15, "give", "forceps"), Event("A", 1, 25, 35, "give", "retractor")]
    return SurgeonTimeline(signals, events, lambda n: np.zeros((n, 2)), 20.0, 4)


def _play(tl, speech, steps, ask_at=(), deliver_at=()):
    """Run the timeline with the recogniser as the env does; the heard vector after every step."""
    heard = []
    for _ in range(steps):
        tl.mark_started()
        speech.update(tl.request, tl.step_index)
        heard.append(speech.heard.copy())
        if tl.step_index in ask_at:
            speech.ask(tl.request, tl.ready, tl.step_index)
        if tl.step_index in deliver_at:
            tl.deliver(tl.request.instrument)
        tl.advance(robot_idle=False)
    return np.array(heard)


def test_a_said_name_is_heard_the_latency_after_the_surgeon_finished_saying_it():
    tl, speech = _timeline(), SpeechRecogniser(SpeechConfig(latency_s=0.5), KINDS, 20.0)
    speech.reset({5: 8}, np.random.default_rng(0))  # said 8 frames after the start at frame 5
    heard = _play(tl, speech, 30)
    first = int(np.argmax(heard[:, 1] > 0))
    assert first == 5 + 8 + 10  # 0.5 s = 10 frames
    assert heard[first].tolist() == [2, 1]  # forceps, the first recognised name
    assert tl.requests[0].heard_step == first


def test_a_request_whose_name_is_not_said_is_never_heard_until_asked():
    tl, speech = _timeline(), SpeechRecogniser(SpeechConfig(latency_s=0.5, answer_delay_s=1.5), KINDS, 20.0)
    speech.reset({}, np.random.default_rng(0))
    assert _play(tl, speech, 40)[:, 1].max() == 0
    tl, speech = _timeline(), SpeechRecogniser(SpeechConfig(latency_s=0.5, answer_delay_s=1.5), KINDS, 20.0)
    speech.reset({}, np.random.default_rng(0))
    heard = _play(tl, speech, 80, ask_at=(7,))
    first = int(np.argmax(heard[:, 1] > 0))
    assert first == 7 + 30 + 10 and heard[first].tolist() == [2, 1]  # asked at 7, answer 1.5 s, latency
    assert tl.requests[0].questions == 1


def test_a_question_while_the_surgeon_asks_for_nothing_goes_unanswered():
    tl, speech = _timeline(), SpeechRecogniser(SpeechConfig(), KINDS, 20.0)
    speech.reset({}, np.random.default_rng(0))
    assert _play(tl, speech, 40, ask_at=(1,))[:, 1].max() == 0  # frame 1 is before the request
    assert speech.stray_questions == 1 and tl.requests[0].questions == 0


def test_names_of_a_request_served_before_they_are_recognised_are_dropped():
    tl, speech = _timeline(), SpeechRecogniser(SpeechConfig(latency_s=0.5), KINDS, 20.0)
    speech.reset({5: 8, 25: 30}, np.random.default_rng(0))
    heard = _play(tl, speech, 40, deliver_at=(10,))  # served before its name (due at 23)
    assert heard[:, 1].max() == 0  # the second request's name is due only at 25 + 30 + 10


@pytest.mark.parametrize("rate", [0.0, 0.3, 1.0])
def test_the_confusion_rate_is_the_fraction_of_names_heard_wrong(rate):
    wrong, n = 0, 400
    rng = np.random.default_rng(1)
    for _ in range(n):
        tl, speech = _timeline(), SpeechRecogniser(SpeechConfig(latency_s=0.0, confusion_rate=rate),
                                                   KINDS, 20.0)
        speech.reset({5: 1}, rng)
        heard = _play(tl, speech, 8)
        wrong += heard[-1][0] != 2
    assert wrong / n == pytest.approx(rate, abs=0.06)


def test_bad_speech_settings_are_config_errors():
    for bad in (dict(latency_s=-0.1), dict(answer_delay_s=0.0), dict(confusion_rate=1.5)):
        with pytest.raises(ValueError, match="SpeechConfig"):
            SpeechConfig(**bad)


# ---------------------------------------------------------------------------- in the environment
@pytest.fixture(scope="module")
def env():
    e = ScrubNurseEnv()
    yield e
    e.close()


def _first_request(env, named: bool):
    """(subject, trial, first give event, frames to its name) of a trial whose first request is
    (or is not) named aloud by the synthetic surgeon."""
    surgeon = SyntheticSurgeon(env.config.surgeon)
    for subject in surgeon.subject_ids:
        for trial in range(1, env.config.surgeon.n_trials + 1):
            _, events, said = surgeon.trial_with_speech(subject, trial)
            first = next(e for e in events if e.label == "give")
            if (first.start in said) == named:
                return subject, trial, first, said.get(first.start)
    raise AssertionError("no such trial")


def test_the_env_hears_a_spoken_name_when_the_surgeon_said_it_plus_its_latency(env):
    subject, trial, first, said = _first_request(env, named=True)
    obs, _ = env.reset(seed=0, options={"subject": subject, "trial": trial})
    latency = round(env.config.speech.latency_s * env.rate_hz)
    steps = 0
    while obs["heard"][1] == 0:
        obs, *_ = env.step(0)
        steps += 1
    assert steps == first.start + said + latency
    assert obs["heard"][0] == 1 + env.instruments.index(first.instrument)
    assert env.request_log()[0]["named"] is True


def test_the_env_hears_no_unspoken_name_and_answers_which_one_after_the_documented_delay(env):
    subject, trial, first, _ = _first_request(env, named=False)
    obs, _ = env.reset(seed=0, options={"subject": subject, "trial": trial})
    for _ in range(first.end + 20):  # the request ends, the surgeon waits: still nothing heard
        obs, _, _, _, info = env.step(0)
    assert obs["heard"].tolist() == [0, 0] and info["oracle"]["waiting"]
    obs, _, _, _, info = env.step(ASK)
    delay = round((env.config.speech.answer_delay_s + env.config.speech.latency_s) * env.rate_hz)
    for _ in range(delay - 1):
        assert obs["heard"][1] == 0
        obs, _, _, _, info = env.step(0)
    assert obs["heard"].tolist() == [1 + env.instruments.index(first.instrument), 1]
    log = env.request_log()[0]
    assert log["named"] is False and log["questions"] == 1 and info["questions"] == 1


def test_a_question_before_any_request_is_unanswered_and_says_nothing_else(env):
    obs, info = env.reset(seed=0, options={"subject": "S01", "trial": 1})
    obs, _, _, _, info = env.step(ASK)
    assert info["ignored"] == "" and info["questions"] == 1  # no instant "nothing asked" signal
    for _ in range(60):
        obs, *_ = env.step(0)
    assert obs["heard"][1] == 0


def test_confusions_come_from_the_reset_seed(env):
    env2 = ScrubNurseEnv(config=EnvConfig(speech=SpeechConfig(confusion_rate=1.0)))
    subject, trial, first, said = _first_request(env, named=True)
    kinds = []
    for _ in range(2):
        obs, _ = env2.reset(seed=4, options={"subject": subject, "trial": trial})
        while obs["heard"][1] == 0:
            obs, *_ = env2.step(0)
        kinds.append(int(obs["heard"][0]))
    env2.close()
    assert kinds[0] == kinds[1] != 1 + env.instruments.index(first.instrument)
