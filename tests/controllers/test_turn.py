"""LazyTurn: observing every frame and classifying on demand is the streaming predictor's step."""

import numpy as np
import pytest

from controllers.turn import LazyTurn


@pytest.fixture(scope="module")
def predictor():
    from or_env.surgeon import SurgeonConfig, SyntheticSurgeon
    from ttsnet.streaming import StreamingConfig, StreamingPredictor

    corpus = SyntheticSurgeon(SurgeonConfig(n_subjects=2, n_trials=1)).corpus()
    return corpus, StreamingPredictor.fit(corpus, ["S01"], StreamingConfig(max_windows=30),
                                          n_presentations=20, n_features=3, head="paper",
                                          classifier="random_forest", random_state=0)


@pytest.mark.slow
def test_observe_then_probability_is_step_and_skipped_frames_still_shape_the_stream(predictor):
    corpus, turn = predictor
    frames = corpus.recordings[("S02", 1)].signals[:70].copy()
    frames[5:8, :3] = np.nan  # dropouts pass through the same preprocessing
    expected = turn.run(frames)
    lazy = LazyTurn(turn)
    lazy.reset()
    got = []
    for i, f in enumerate(frames):
        lazy.observe(f)
        if i % 7 == 0 or i >= 60:  # classify only some frames
            got.append((i, lazy.probability()))
    assert [p for _, p in got] == [expected[i] for i, _ in got]
    lazy.reset()
    assert [lazy.step(f) for f in frames[:5]] == expected[:5].tolist()
