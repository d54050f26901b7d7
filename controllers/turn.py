"""The policies' view of the streaming TTSNet: fed every frame, classified only when asked.

A policy that decides from p(give) only at some moments (the redesigned proactive policy needs it
while a staged guess waits to be presented) need not classify every frame; but the causal
preprocessing (EWMA, running statistics) must still see every frame. :class:`LazyTurn` feeds every
frame to the predictor's ``observe`` (preprocess, slide the window: microseconds) and asks its
``probability`` (score the window ending now: about a millisecond) only when the policy does,
once per frame at most, so ``observe`` then ``probability`` gives exactly ``step``.
"""

from __future__ import annotations

import numpy as np


class LazyTurn:
    """``observe`` every frame, ``probability`` when needed (see the module docstring).

    ``predictor`` is a :class:`ttsnet.streaming.StreamingPredictor`; its state (preprocessing,
    window) is the LazyTurn's, so one LazyTurn streams at a time.
    """

    def __init__(self, predictor):
        self.predictor = predictor
        self.n_channels = predictor.n_channels
        self.channels = getattr(predictor, "channels", None)  # names, when the predictor knows them
        self.reset()

    def reset(self) -> None:
        """Start a new stream."""
        self.predictor.reset()
        self._cached: float | None = None

    def observe(self, frame: np.ndarray) -> None:
        """Consume one raw (M,) frame (NaN = dropout) without classifying."""
        self.predictor.observe(frame)
        self._cached = None

    def probability(self) -> float:
        """p(give) for the window ending at the last observed frame (0 before any frame)."""
        if self._cached is None:
            self._cached = self.predictor.probability()
        return self._cached

    def step(self, frame: np.ndarray) -> float:
        """``observe`` then ``probability``: the streaming predictor's own ``step``."""
        self.observe(frame)
        return self.probability()
