"""Boundary checks shared by the turn-taking baselines: events, labels and the observed prefix.

Events are validated exactly as TTSNet validates them (the checks of :mod:`ttsnet.model`), so
every method rejects the same bad input with the same message.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ttsnet.encoding import prefix_length
from ttsnet.model import check_events
from ttsnet.errors import InputError

__all__ = ["check_events", "encode_labels", "observed_prefixes"]


def encode_labels(y, n_events: int) -> tuple[np.ndarray, np.ndarray]:
    """``(classes, y encoded as 0/1)``; exactly two classes, one label per event.

    ``classes[1]`` is the positive class (with labels 0 = keep, 1 = give it is give)."""
    y = np.asarray(y)
    if y.shape != (n_events,):
        raise InputError(f"y must hold one label per event ({n_events}), got shape {y.shape}")
    classes, encoded = np.unique(y, return_inverse=True)
    if classes.size != 2:
        raise InputError(f"training needs exactly two classes (keep and give), got {classes.tolist()}")
    return classes, encoded.astype(np.int64)


def observed_prefixes(events: Sequence[np.ndarray], tau: float) -> list[np.ndarray]:
    """The first ``ceil(tau L)`` frames (at least one) of each event; ``tau`` in (0, 1]."""
    tau = float(tau)
    prefix_length(1, tau)  # validates tau before any work
    return [x[: prefix_length(x.shape[0], tau)] for x in events]
