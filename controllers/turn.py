"""The policies' view of the streaming TTSNet: fed every frame, classified only when asked.

A policy that decides from p(give) only at some moments (the redesigned proactive policy needs it
while a staged guess waits to be presented) need not classify every frame; but the causal
preprocessing (EWMA, running statistics) must still see every frame. :class:`LazyTurn` splits
``StreamingPredictor.step`` into ``observe(frame)`` (preprocess, slide the window: microseconds)
and ``probability()`` (classify the window ending now, milliseconds), so ``observe`` then
``probability`` gives exactly ``step``.
"""

from __future__ import annotations

import numpy as np

from ttsnet.errors import InputError


class LazyTurn:
    """``observe`` every frame, ``probability`` when needed (see the module docstring).

    ``predictor`` is a :class:`ttsnet.streaming.StreamingPredictor` (its ``preprocessor``,
    ``model`` and ``config.window`` are read; the model is asked through ``predict_proba``).
    """

    def __init__(self, predictor):
        self.predictor = predictor
        self.n_channels = predictor.n_channels
        self.window = int(predictor.config.window)
        classes = predictor.model.classes_.tolist()
        give = [k for k, c in enumerate(classes) if c in (1, "give")]
        if len(give) != 1:
            raise InputError(f"model classes {classes} have no give class (1 or 'give')")
        self._give = give[0]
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
            self._cached = float(self.predictor.model.predict_proba([window])[0, self._give])
        return self._cached

    def step(self, frame: np.ndarray) -> float:
        """``observe`` then ``probability``: the streaming predictor's own ``step``."""
        self.observe(frame)
        return self.probability()
