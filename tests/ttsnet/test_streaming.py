"""The streaming turn-taking predictor and its detection metrics."""

import tracemalloc

import numpy as np
import pytest

from or_env.surgeon import SurgeonConfig, SyntheticSurgeon
from ttsnet.corpus import Event
from ttsnet.streaming import StreamingConfig, StreamingPredictor, detection_metrics, window_dataset

SMALL = dict(n_presentations=30, n_features=3, n_bins=10, cv=3)


@pytest.fixture(scope="module")
def corpus():
    return SyntheticSurgeon(SurgeonConfig(n_subjects=3, n_trials=1, seed=2)).corpus()


@pytest.fixture(scope="module")
def predictor(corpus):
    return StreamingPredictor.fit(corpus, corpus.subjects[1:], StreamingConfig(max_windows=150), **SMALL)


def test_training_windows_end_inside_their_event_and_carry_its_label():
    signals = np.arange(100, dtype=float)[:, None]
    events = [Event("a", 1, 30, 36, "give", "scalpel"), Event("a", 1, 36, 40, "keep")]
    windows, labels = window_dataset({("a", 1): signals}, events, StreamingConfig(window=10, stride=2))
    assert [w[-1, 0] for w in windows] == [30, 32, 34, 36, 38]
    assert labels.tolist() == [1, 1, 1, 0, 0]
    assert all(len(w) == 10 for w in windows)


def test_every_frame_gets_a_probability_and_a_rerun_repeats_it(predictor, corpus):
    signals = corpus.recordings[(corpus.subjects[0], 1)].signals[:120]
    p = predictor.run(signals)
    assert p.shape == (120,) and np.all((p >= 0) & (p <= 1))
    assert np.array_equal(p, predictor.run(signals))


def test_each_frame_scores_the_window_ending_there_as_the_model_does(predictor, corpus):
    signals = corpus.recordings[(corpus.subjects[0], 1)].signals[:60]
    stream = predictor.run(signals)
    z = predictor.preprocessor
    z.reset()
    frames = np.array([z.step(frame) for frame in signals])
    window = predictor.config.window
    give = predictor.model.classes_.tolist().index(1)
    expected = [predictor.model.predict_proba([frames[max(0, t + 1 - window):t + 1]])[0, give]
                for t in range(len(signals))]
    assert stream.tolist() == expected


def test_nan_frames_and_a_stopped_sensor_give_finite_probabilities(predictor, corpus):
    signals = corpus.recordings[(corpus.subjects[0], 1)].signals[:80].copy()
    signals[10:15, :5] = np.nan  # dropouts
    signals[40:] = np.nan  # every sensor stops
    assert np.all(np.isfinite(predictor.run(signals)))


def test_a_streaming_predictor_of_an_unfitted_model_is_not_fitted_error(predictor):
    from sklearn.exceptions import NotFittedError

    from ttsnet.model import TTSNetClassifier

    with pytest.raises(NotFittedError):  # it read n_features_in_ first: AttributeError
        type(predictor)(TTSNetClassifier(), predictor.preprocessor)


def test_a_frame_from_another_channel_layout_is_a_clear_error(predictor):
    predictor.reset()
    with pytest.raises(ValueError, match=r"expected a \(50,\) frame"):
        predictor.step(np.zeros(49))


def test_memory_does_not_grow_with_the_length_of_the_stream(predictor, corpus):
    signals = corpus.recordings[(corpus.subjects[0], 1)].signals
    predictor.reset()
    for frame in signals[:200]:
        predictor.step(frame)
    tracemalloc.start()
    first = None
    for k, frame in enumerate(np.tile(signals[:300], (4, 1))):
        predictor.step(frame)
        if k == 299:
            first = tracemalloc.get_traced_memory()[0]
    grown = tracemalloc.get_traced_memory()[0] - first
    tracemalloc.stop()
    assert grown < 64 * 1024  # bytes over 900 more frames: no per-frame accumulation


def test_detection_metrics_count_lead_times_misses_and_false_alarms():
    p = np.zeros(100)
    p[12:18] = 0.9  # give event [10, 20): first detection at 12 -> 8 frames = 0.4 s before its end
    p[45] = 0.9  # one onset inside the keep event [40, 60)
    events = [Event("a", 1, 10, 20, "give", "x"), Event("a", 1, 40, 60, "keep"),
              Event("a", 1, 70, 80, "give", "x")]
    row = detection_metrics({("a", 1): p}, events, [0.5], rate_hz=20.0)[0]
    assert row["lead_s_mean"] == pytest.approx(0.4)
    assert row["missed"] == 1 and row["requests"] == 2
    assert row["false_alarms_per_min"] == pytest.approx(1 / (20 / 20 / 60))
    assert row["keep_time_above"] == pytest.approx(1 / 20)


def test_bad_streaming_configuration_is_rejected():
    with pytest.raises(ValueError, match="window must be a positive integer"):
        StreamingConfig(window=0)


def test_training_subjects_must_be_a_list_of_subjects_the_corpus_records(corpus):
    with pytest.raises(ValueError, match=r"subjects \['S99'\] have no recordings in the corpus"):
        StreamingPredictor.fit(corpus, ["S02", "S99"], StreamingConfig(max_windows=10), **SMALL)
    with pytest.raises(ValueError, match=r"a list of subject ids, got the string 'S02' "
                                         r"\(for one subject: \['S02'\]\)"):
        StreamingPredictor.fit(corpus, "S02", StreamingConfig(max_windows=10), **SMALL)
    with pytest.raises(ValueError, match="StreamingConfig.seed must be an integer >= 0"):
        StreamingConfig(seed=-1)
