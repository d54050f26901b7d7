"""The policies' view of the streaming TTSNet: fed every frame, classified only when asked.

A policy that decides from p(give) only at some moments (the redesigned proactive policy needs it
while a staged guess waits to be presented) need not classify every frame; but the causal
preprocessing (EWMA, running statistics) must still see every frame. :class:`LazyTurn` splits
``StreamingPredictor.step`` into ``observe(frame)`` (preprocess, slide the window: microseconds)
and ``probability()`` (classify the window ending now, milliseconds), so ``observe`` then
``probability`` gives exactly ``step``.

A random-forest head is evaluated by :func:`forest_proba` (the fitted trees as flat arrays, one
numba loop) on a shallow copy of the model, instead of scikit-learn's per-tree dispatch, which
costs ~35 ms for one window against well under 1 ms here; the probabilities are the forest's own
(the same splits on the float32 input, the same leaf fractions averaged over the trees).
"""

from __future__ import annotations

import copy

import numba
import numpy as np

from ttsnet.errors import InputError


@numba.njit(cache=True)
def forest_proba(x: np.ndarray, left: np.ndarray, right: np.ndarray, feature: np.ndarray,
                 threshold: np.ndarray, value: np.ndarray, roots: np.ndarray) -> np.ndarray:
    """Mean leaf class fractions over the trees for one sample ``x`` (n_features,).

    ``left``/``right``/``feature``/``threshold``/``value`` are the trees' node arrays
    concatenated, child indices global (-1 at a leaf); ``roots`` the first node of each tree.
    """
    out = np.zeros(value.shape[1])
    for r in roots:
        node = r
        while left[node] >= 0:
            node = left[node] if x[feature[node]] <= threshold[node] else right[node]
        out += value[node]
    return out / roots.size


class CompiledForest:
    """A fitted scikit-learn forest classifier's trees as flat arrays (``predict_proba`` only;
    every other attribute is the forest's)."""

    def __init__(self, forest):
        lefts, rights, features, thresholds, values, roots = [], [], [], [], [], []
        offset = 0
        for est in forest.estimators_:
            t = est.tree_
            left, right = t.children_left.astype(np.int64), t.children_right.astype(np.int64)
            lefts.append(np.where(left >= 0, left + offset, -1))
            rights.append(np.where(right >= 0, right + offset, -1))
            features.append(t.feature.astype(np.int64))
            thresholds.append(t.threshold.astype(np.float64))
            v = t.value[:, 0, :].astype(np.float64)
            values.append(v / np.maximum(v.sum(axis=1, keepdims=True), 1e-300))
            roots.append(offset)
            offset += t.node_count
        self._forest = forest
        self._arrays = (np.concatenate(lefts), np.concatenate(rights), np.concatenate(features),
                        np.concatenate(thresholds), np.concatenate(values), np.array(roots, np.int64))

    def __getattr__(self, name):
        return getattr(self._forest, name)

    def predict_proba(self, z) -> np.ndarray:
        """(n, n_classes), as the forest's: the trees split the input cast to float32."""
        z = np.asarray(z, dtype=np.float32).astype(np.float64)
        return np.array([forest_proba(row, *self._arrays) for row in z])


def _fast(model):
    """``model``, or a shallow copy whose random-forest head is compiled (same probabilities)."""
    head = getattr(model, "classifier_", None)
    if type(head).__name__ not in ("RandomForestClassifier", "ExtraTreesClassifier"):
        return model
    fast = copy.copy(model)
    fast.classifier_ = CompiledForest(head)
    return fast


class LazyTurn:
    """``observe`` every frame, ``probability`` when needed (see the module docstring).

    ``predictor`` is a :class:`ttsnet.streaming.StreamingPredictor` (its ``preprocessor``,
    ``model`` and ``config.window`` are read; the model is asked through ``predict_proba``).
    The model's compiled copy is made once here: make one LazyTurn per policy and fold.
    """

    def __init__(self, predictor):
        self.predictor = predictor
        self.n_channels = predictor.n_channels
        self.channels = getattr(predictor, "channels", None)  # names, when the predictor knows them
        self.window = int(predictor.config.window)
        classes = predictor.model.classes_.tolist()
        give = [k for k, c in enumerate(classes) if c in (1, "give")]
        if len(give) != 1:
            raise InputError(f"model classes {classes} have no give class (1 or 'give')")
        self._give = give[0]
        self._model = _fast(predictor.model)
        self._buffer = np.zeros((self.window, self.n_channels))
        self.reset()

    def reset(self) -> None:
        """Start a new stream."""
        self.predictor.preprocessor.reset()
        self._filled = 0
        self._cached: float | None = None

    def observe(self, frame: np.ndarray) -> None:
        """Consume one raw (M,) frame (NaN = dropout) without classifying."""
        x = self.predictor.preprocessor.step(frame)
        if self._filled < self.window:
            self._buffer[self._filled] = x
            self._filled += 1
        else:
            self._buffer[:-1] = self._buffer[1:]
            self._buffer[-1] = x
        self._cached = None

    def probability(self) -> float:
        """p(give) for the window ending at the last observed frame (0 before any frame)."""
        if self._filled == 0:
            return 0.0
        if self._cached is None:
            window = self._buffer[: self._filled]
            self._cached = float(self._model.predict_proba([window])[0, self._give])
        return self._cached

    def step(self, frame: np.ndarray) -> float:
        """``observe`` then ``probability``: the streaming predictor's own ``step``."""
        self.observe(frame)
        return self.probability()
