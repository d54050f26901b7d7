"""Boundary checks shared by the turn-taking baselines: events and the observed prefix (labels:
:func:`ttsnet.sklearn_api.encode_labels`, shared with TTSNet).

Events are validated exactly as TTSNet validates them (the checks of :mod:`ttsnet.model`), so
every method rejects the same bad input with the same message.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ttsnet.encoding import prefix_length
from ttsnet.model import check_events

__all__ = ["check_events", "observed_prefixes"]


def observed_prefixes(events: Sequence[np.ndarray], tau: float) -> list[np.ndarray]:
    """The first ``ceil(tau L)`` frames (at least one) of each event; ``tau`` in (0, 1]."""
    prefix_length(1, tau)  # validates tau before any work (float() took "0.5" and None)
    tau = float(tau)
    return [x[: prefix_length(x.shape[0], tau)] for x in events]
