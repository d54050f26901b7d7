"""Fold-by-fold comparison of two methods on the same held-out subjects."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np


@dataclass(frozen=True)
class Paired:
    """``a`` minus ``b`` over the subjects both were scored on."""

    mean: float  # mean difference
    ahead: int  # folds where ``a`` scored higher
    n: int  # folds compared
    p: float  # two-sided Wilcoxon signed-rank p (1.0 when every difference is 0)

    def cells(self) -> list[str]:
        """Markdown cells: difference, folds ahead, p."""
        return [f"{self.mean:+.3f}", f"{self.ahead} of {self.n}", f"{self.p:.3f}"]


def paired(a: Mapping[str, float], b: Mapping[str, float]) -> Paired | None:
    """Compare per-subject scores ``a`` and ``b``; None with fewer than two common subjects."""
    from scipy.stats import wilcoxon

    common = sorted(set(a) & set(b))
    if len(common) < 2:
        return None
    d = np.array([a[s] - b[s] for s in common], dtype=float)
    p = float(wilcoxon(d).pvalue) if np.any(d != 0) else 1.0
    return Paired(float(d.mean()), int(np.sum(d > 0)), d.size, p)


def paired_cells(a: Mapping[str, float], b: Mapping[str, float]) -> list[str]:
    """The markdown cells of :func:`paired` (difference, folds ahead, p), dashes when there are
    fewer than two common subjects."""
    result = paired(a, b)
    return ["-", "-", "-"] if result is None else result.cells()
