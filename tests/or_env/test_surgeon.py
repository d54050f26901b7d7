"""The synthetic surgeon: determinism, corpus size, event rules, grammar, speed."""

import time

import numpy as np
import pytest

from or_env.channels import CHANNEL_NAMES, CHANNELS, INSTRUMENTS
from or_env.procedure import ProcedureGrammar, sample_preferences, sample_requests
from or_env.surgeon import DIFFICULTIES, SurgeonConfig, SyntheticSurgeon


@pytest.fixture(scope="module")
def default_corpus():
    t0 = time.perf_counter()
    corpus = SyntheticSurgeon().corpus()
    return corpus, time.perf_counter() - t0


def test_default_corpus_generates_in_seconds(default_corpus):
    assert default_corpus[1] < 20.0


def test_default_corpus_has_about_846_give_and_1305_keep_events(default_corpus):
    stats = default_corpus[0].statistics()
    assert stats["n_subjects"] == 12 and stats["n_recordings"] == 60
    assert abs(stats["events_per_label"]["give"] - 846) <= 0.1 * 846
    assert abs(stats["events_per_label"]["keep"] - 1305) <= 0.1 * 1305


def test_events_are_shorter_than_40_frames_and_lie_in_the_stream(default_corpus):
    corpus = default_corpus[0]
    corpus.validate()  # inside the signal, no overlaps, valid labels/instruments
    lengths = np.array([e.length for e in corpus.events])
    assert lengths.max() < 40 and lengths.min() >= 20


def test_give_events_name_an_instrument_and_keep_events_none(default_corpus):
    for e in default_corpus[0].events:
        assert (e.instrument in INSTRUMENTS) if e.label == "give" else e.instrument is None


def test_signals_are_within_channel_ranges_with_some_dropouts(default_corpus):
    corpus = default_corpus[0]
    x = np.concatenate([r.signals for r in corpus.recordings.values()])
    assert x.shape[1] == len(CHANNEL_NAMES) == 50
    low = np.array([c.low for c in CHANNELS])
    high = np.array([c.high for c in CHANNELS])
    valid = ~np.isnan(x)
    assert np.all((x >= low) | ~valid) and np.all((x <= high) | ~valid)
    assert 0.0 < (~valid).mean() < 0.05


def test_a_trial_is_deterministic_and_independent_of_other_trials():
    a = SyntheticSurgeon(SurgeonConfig(seed=3))
    rec1, ev1 = a.trial("S02", 4)
    b = SyntheticSurgeon(SurgeonConfig(seed=3))
    b.trial("S05", 1)
    b.trial("S02", 1)
    rec2, ev2 = b.trial("S02", 4)
    assert ev1 == ev2 and np.array_equal(rec1.signals, rec2.signals, equal_nan=True)


def test_latents_are_the_behaviour_behind_a_trials_stream_with_the_same_events():
    surgeon = SyntheticSurgeon(SurgeonConfig(seed=3))
    rec, events = surgeon.trial("S02", 2)
    lat, lat_events = surgeon.latents("S02", 2)
    assert lat_events == events and lat.n == rec.signals.shape[0]
    def frames(label):
        return np.concatenate([np.arange(e.start, e.end) for e in events if e.label == label])

    # the request latent (the label itself) rises inside give events and is off in keep events
    assert lat.request[frames("give")].mean() > 0.5 and lat.request[frames("keep")].max() == 0.0
    again, _ = surgeon.trial("S02", 2)  # reading the latents leaves the trial unchanged
    assert np.array_equal(rec.signals, again.signals, equal_nan=True)


def test_different_seeds_give_different_trials():
    r0, _ = SyntheticSurgeon(SurgeonConfig(seed=0)).trial("S01", 1)
    r1, _ = SyntheticSurgeon(SurgeonConfig(seed=1)).trial("S01", 1)
    assert r0.signals.shape != r1.signals.shape or not np.array_equal(r0.signals, r1.signals,
                                                                       equal_nan=True)


def test_give_and_keep_periods_alternate_with_keeps_in_each_operating_period():
    _, events = SyntheticSurgeon().trial("S01", 1)
    labels = [e.label for e in events]
    assert labels[0] == "keep" and labels[-1] == "keep"
    runs = "".join("g" if lab == "give" else "k" for lab in labels)
    assert "gg" not in runs and "kkk" not in runs


def test_head_turns_towards_nurse_during_requests_more_than_during_keeps(default_corpus):
    corpus = default_corpus[0]
    yaw = CHANNEL_NAMES.index("kinect.head_yaw")
    segs = corpus.event_segments()
    labels = corpus.labels()
    mean_yaw = np.array([np.nanmean(s[:, yaw]) if np.isfinite(s[:, yaw]).any() else 0.0
                         for s in segs])
    assert mean_yaw[labels == 1].mean() > mean_yaw[labels == 0].mean() + 0.1


def test_speech_comes_later_than_the_head_turn_on_average(default_corpus):
    corpus = default_corpus[0]
    yaw = CHANNEL_NAMES.index("kinect.head_yaw")
    conf = CHANNEL_NAMES.index("kinect.audioConfidence")
    first = {yaw: [], conf: []}
    for e, s in zip(corpus.events, corpus.event_segments()):
        if e.label != "give":
            continue
        for c, thr in ((yaw, 0.2), (conf, 0.4)):
            hit = np.flatnonzero(s[:, c] > thr)
            if hit.size:
                first[c].append(hit[0])
    assert np.mean(first[conf]) > np.mean(first[yaw]) + 3


def test_instrument_order_follows_the_grammar(default_corpus):
    for seq in default_corpus[0].instrument_sequences().values():
        assert seq[0] == "scalpel"
        k = seq.index("needle")
        run = 0
        while seq[k - 1 - run] == "hemostat":
            run += 1
        assert 2 <= run <= 5  # two to five hemostats right before the first needle
        assert "hemostat" not in seq[k:]
        assert 10 <= len(seq) <= 20


def test_grammar_averages_about_14_requests_per_trial():
    rng = np.random.default_rng(0)
    g = ProcedureGrammar()
    n = [len(sample_requests(rng, sample_preferences(rng, g), g)) for _ in range(2000)]
    assert 13.5 < np.mean(n) < 15.0


def test_subjects_differ_in_preferences():
    rng = np.random.default_rng(0)
    firsts = [sample_preferences(rng).p_forceps_first for _ in range(50)]
    assert np.std(firsts) > 0.1


def test_waiting_frames_show_hand_out_head_turned_and_hand_open():
    s = SyntheticSurgeon()
    w = s.waiting_frames("S03", 60, np.random.default_rng(0))
    assert w.shape == (60, 50)
    style = s.style("S03")
    yaw = np.nanmean(w[:, CHANNEL_NAMES.index("kinect.head_yaw")])
    state = np.nanmean(w[:, CHANNEL_NAMES.index("kinect.handRight_state")])
    assert yaw == pytest.approx(style.yaw_amp, abs=0.1)
    assert state > 0.7


def test_harder_difficulty_has_more_noise_in_the_eeg():
    e = CHANNEL_NAMES.index("Epoc.O1")
    sd = {}
    for name in ("easy", "hard"):
        rec, _ = SyntheticSurgeon(SurgeonConfig(difficulty=name, n_subjects=1)).trial("S01", 1)
        sd[name] = np.nanstd(np.diff(rec.signals[:, e]))
    assert sd["hard"] > sd["easy"]
    assert set(DIFFICULTIES) == {"easy", "default", "hard"}


@pytest.mark.parametrize("bad", [dict(n_subjects=0), dict(difficulty="medium"),
                                 dict(event_frames=(30, 20)), dict(operating_frames=(50, 60)),
                                 dict(seed=-1), dict(keep_margin=-1),
                                 # these failed deep in numpy (OverflowError, MemoryError,
                                 # unpacking) or were taken as frames
                                 dict(handover_frames=(18, float("inf"))),
                                 dict(operating_frames=(105, 10**9)),
                                 dict(event_frames=(20, 30, 39)), dict(event_frames=(4.5, 10.5))])
def test_bad_config_is_a_value_error(bad):
    with pytest.raises(ValueError, match="SurgeonConfig"):
        SurgeonConfig(**bad)


def test_unknown_subject_and_bad_trial_are_value_errors():
    s = SyntheticSurgeon(SurgeonConfig(n_subjects=2))
    assert s.subject_ids == ["S01", "S02"]
    with pytest.raises(ValueError, match="unknown subject 'S03'"):
        s.trial("S03", 1)
    with pytest.raises(ValueError, match="trial must be an integer >= 1"):
        s.trial("S01", 0)


def test_a_subjects_trials_do_not_depend_on_how_many_subjects_the_corpus_has():
    small, _ = SyntheticSurgeon(SurgeonConfig(n_subjects=2, n_trials=1)).trial("S02", 3)
    full, _ = SyntheticSurgeon().trial("S02", 3)
    assert np.array_equal(small.signals, full.signals, equal_nan=True)


PINNED = "399f7d7e0a0c519fa679ad354a63cc72da874909642b85ba1815cbbe9312e8ad"


def _fingerprint(surgeon: SyntheticSurgeon) -> str:
    """sha256 of every trial's events, spoken names and signals in sensor resolution units."""
    import hashlib

    steps = surgeon.config.sensors.resolution.steps()
    h = hashlib.sha256()
    for subject in surgeon.subject_ids:
        for trial in range(1, surgeon.config.n_trials + 1):
            rec, events, said = surgeon.trial_with_speech(subject, trial)
            units = np.where(np.isnan(rec.signals), -2.0**40, np.round(rec.signals / steps))
            h.update(units.astype(np.int64).tobytes())
            h.update(repr([(e.start, e.end, e.label, e.instrument) for e in events]).encode())
            h.update(repr(sorted(said.items())).encode())
    return h.hexdigest()


def test_the_generator_reproduces_its_pinned_fingerprint():
    # Pinned before the surgeon was split into modules (issue 10): any change to the stream,
    # even one draw moved, changes this hash. Regenerate it only for an intended model change.
    assert _fingerprint(SyntheticSurgeon(SurgeonConfig(n_subjects=2, n_trials=1))) == PINNED


def test_requests_named_aloud_follow_the_subjects_speech_habit():
    s = SyntheticSurgeon(SurgeonConfig(n_subjects=3, n_trials=2))
    for subject in s.subject_ids:
        st = s.style(subject)
        named = total = 0
        for trial in (1, 2):
            _, events, said = s.trial_with_speech(subject, trial)
            gives = [e for e in events if e.label == "give"]
            assert set(said) <= {e.start for e in gives}
            named, total = named + len(said), total + len(gives)
            assert all(12 <= said[e.start] <= 46 for e in gives if e.start in said)
        # P(named) = p_speech + (1 - p_speech) * p_verbal_only; 20-40 requests: a loose band
        p = st.p_speech + (1 - st.p_speech) * st.p_verbal_only
        assert abs(named / total - p) < 0.3


def test_distractor_kinds_must_be_the_five_the_model_draws_with_a_probability_vector():
    from or_env.surgeon.behaviour import Distractors

    with pytest.raises(ValueError, match="keep_kinds"):
        Distractors(keep_kinds=("glance", "talk", "reach", "pause", "wave"))
    with pytest.raises(ValueError, match="keep_kind_probs"):
        Distractors(keep_kind_probs=(0.5, 0.5, 0.5, 0.0, 0.0))
