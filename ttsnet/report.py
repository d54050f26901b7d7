"""Tables and plots of F1(tau) curves, shared by ``ttsnet eval`` and the benchmark scripts.

A *curve* is a mapping with ``"f1"`` (tau key, as :func:`ttsnet.evaluate.tau_key` writes it,
-> F1 of the give class) and ``"auc"`` (eq. (11)), as :func:`ttsnet.evaluate.summarise` returns
it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

# The paper's TTSNet (Zhou & Wachs, abstract and Fig. 14): F1 at 10 %, 50 % and 100 % of an action.
PAPER_TTSNET = {"0.1": 0.683, "0.5": 0.852, "1.0": 0.894}


def jsonable(value):
    """``value`` with numpy scalars and arrays turned into plain Python types, for JSON."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


def f1_table(curves: Mapping[str, Mapping], labels: Mapping[str, str] | None = None,
             paper: Mapping[str, float] | None = PAPER_TTSNET) -> str:
    """A markdown table, one row per curve (mean F1 per tau and AUC), the paper's row last."""
    labels = labels or {}
    keys = list(next(iter(curves.values()))["f1"])
    lines = ["| method | " + " | ".join(f"F1@{k}" for k in keys) + " | AUC |",
             "|---|" + "---|" * (len(keys) + 1)]
    for name, c in curves.items():
        lines.append(f"| {labels.get(name, name)} | " + " | ".join(f"{c['f1'][k]:.3f}" for k in keys)
                     + f" | {c['auc']:.3f} |")
    if paper:
        lines.append("| paper TTSNet (real data) | "
                     + " | ".join(f"{paper[k]:.3f}" if k in paper else "" for k in keys) + " | |")
    return "\n".join(lines)


def ranking_table(methods: Mapping[str, Mapping], labels: Mapping[str, str] | None = None,
                  taus: Sequence[str] | None = None) -> str:
    """Mean ROC AUC of the give score and the fraction predicted give per tau (all taus of the
    curves unless ``taus`` names some), one row per method, so a constant label shows (ROC 0.5,
    give rate 0 or 1); "-" where a method has no score."""
    labels = labels or {}
    keys = list(taus) if taus is not None else list(next(iter(methods.values()))["f1"])
    lines = ["| method | " + " | ".join(f"ROC@{k} | give@{k}" for k in keys) + " |",
             "|---|" + "---|" * (2 * len(keys))]
    for name, m in methods.items():
        cells = []
        for k in keys:
            roc = m.get("roc_auc", {}).get(k)
            cells.append("-" if roc is None else f"{roc:.3f}")
            cells.append(f"{m['give_rate'][k]:.2f}" if "give_rate" in m else "-")
        lines.append(f"| {labels.get(name, name)} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot_f1_curves(curves: Mapping[str, Mapping], title: str, path: str | Path,
                   labels: Mapping[str, str] | None = None,
                   paper: Mapping[str, float] | None = PAPER_TTSNET) -> None:
    """F1(tau) of each curve with its AUC in the legend, the paper's TTSNet as stars; a PNG."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = labels or {}
    fig, ax = plt.subplots(figsize=(6, 4))
    for name, c in curves.items():
        keys = list(c["f1"])
        ax.plot([float(k) for k in keys], [c["f1"][k] for k in keys], marker="o",
                label=f"{labels.get(name, name)} (AUC {c['auc']:.3f})")
    if paper:
        ax.plot([float(k) for k in paper], list(paper.values()), "k*", label="paper TTSNet (real data)")
    ax.set_xlabel("observed fraction of the event, tau")
    ax.set_ylabel("F1 (give)")
    ax.set_title(title)
    ax.set_ylim(0, 1)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
