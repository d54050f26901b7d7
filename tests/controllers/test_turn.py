"""LazyTurn: observing every frame and classifying on demand is the streaming predictor's step
(with its random-forest head compiled)."""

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
    for i, p in got:
        assert p == pytest.approx(expected[i], abs=1e-12)
    lazy.reset()
    assert [lazy.step(f) for f in frames[:5]] == pytest.approx(expected[:5], abs=1e-12)


def test_the_compiled_forest_gives_the_forests_own_probabilities():
    from sklearn.ensemble import RandomForestClassifier

    from controllers.turn import CompiledForest

    rng = np.random.default_rng(0)
    X = rng.normal(size=(300, 7))
    y = (X[:, 0] + 0.5 * X[:, 3] + rng.normal(scale=0.5, size=300) > 0).astype(int)
    forest = RandomForestClassifier(n_estimators=25, max_depth=6, random_state=0).fit(X, y)
    Z = rng.normal(size=(50, 7))
    np.testing.assert_allclose(CompiledForest(forest).predict_proba(Z), forest.predict_proba(Z), atol=1e-12)
    assert CompiledForest(forest).classes_.tolist() == [0, 1]
