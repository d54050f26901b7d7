"""The decision head on TTSNet's descriptors: model, grid, inner-fold selection (issue 11).

A head maps a descriptor matrix to a give score (``decision_function``); the decision is
"give iff score >= threshold", the threshold chosen for give-F1 on inner folds
(:mod:`ttsnet.thresholds`). Heads, by ``name``:

- ``"nystroem"`` (default): standardise, a Nystroem approximation of the RBF kernel
  (:data:`N_COMPONENTS` landmarks), a ridge (least-squares) classifier on it: cost linear in
  the number of rows, and one fit is a small linear solve;
- ``"linear"``: standardise, a ridge classifier on the descriptors themselves;
- ``"rbf-svm"``: standardise, libsvm's exact RBF SVM (cost between quadratic and cubic in rows;
  kept as an option).

Selection (:func:`select_head`) is nested inside the outer leave-one-subject-out fold: the
training events are split by ``GroupKFold`` over their subjects; every candidate (parameter
cell x layout x descriptor view, e.g. a number of bins and of networks) is fitted on the inner
training rows and scored on the inner held-out events at each fraction. Layouts: "pooled", one
head on every event at every training fraction, or "per-tau", one head per training fraction
on that fraction's prefixes (issue 11, defect 5). The candidate with the best mean give-F1 over
the objective fractions wins, each fraction's F1 taken at that fraction's best threshold on the
pooled out-of-fold scores. Prediction uses the winner's K inner heads as an ensemble
(:class:`InnerEnsemble`) with those thresholds: the same rule as in selection.

Fusion of the networks (paper section V.A), by the view's ``"fusion"``: ``"feature"`` (default)
is one head on the concatenated descriptors of all networks; ``"decision"`` is one head per
network on its own block of columns, the score their mean (:class:`DecisionFusion`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from typing import Any, Callable, Sequence

import numpy as np
from sklearn.kernel_approximation import Nystroem
from threadpoolctl import threadpool_limits
from sklearn.linear_model import RidgeClassifier
from sklearn.model_selection import GroupKFold, StratifiedKFold
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC

from ttsnet.errors import InputError
from ttsnet.thresholds import best_threshold, f1_at

HEADS = ("nystroem", "linear", "rbf-svm")
FUSIONS = ("feature", "decision")
# Nystroem landmarks: more than the descriptor's width (20 networks x 10 bins = 200 columns) so the
# kernel is approximated well, still cheap (the fit is a 300 x 300 solve). With 150, the inner folds
# of six default-corpus folds scored 0.599-0.602 mean give-F1; with 300, 0.600-0.612.
N_COMPONENTS = 300
# grids: C is a scale (log-spaced); gamma is relative to the descriptor width d (gamma = g / d,
# scikit-learn's "scale" for standardised features is g = 1). The Nystroem head fixes g = 0.3, a
# kernel wider than "scale": with g in {0.3, 1} the inner folds chose 0.3 on every fold tried
# (two folds of the default corpus), and the grid's cost is linear in its size.
GRIDS: dict[str, list[dict[str, Any]]] = {
    "nystroem": [{"C": c, "g": 0.3} for c in (0.1, 1.0, 10.0)],
    "linear": [{"C": c} for c in (0.01, 0.1, 1.0)],
    "rbf-svm": [{"C": c, "g": g} for c in (1.0, 10.0) for g in (0.3, 1.0)],
}


def build_head(name: str, params: dict[str, Any], n_columns: int, n_rows: int,
               random_state: int, n_blocks: int = 1):
    """An unfitted head for ``n_rows`` x ``n_columns`` descriptors; class weights balanced
    (keep and give count alike in the fit; the threshold then sets the operating point).
    ``n_blocks`` > 1: decision-level fusion over that many equal blocks of columns (one per
    network), each with its own head of this kind."""
    if name not in HEADS:
        raise InputError(f"head must be one of {HEADS}, got {name!r}")
    if n_blocks > 1:
        return DecisionFusion(partial(build_head, name, random_state=random_state), params,
                              n_columns, n_rows, n_blocks)
    if name == "linear":
        return make_pipeline(StandardScaler(), RidgeClassifier(alpha=1.0 / params["C"],
                                                               class_weight="balanced"))
    gamma = params["g"] / max(n_columns, 1)
    if name == "rbf-svm":
        return make_pipeline(StandardScaler(), SVC(kernel="rbf", C=params["C"], gamma=gamma,
                                                   class_weight="balanced"))
    return make_pipeline(StandardScaler(),
                         Nystroem(gamma=gamma, n_components=min(N_COMPONENTS, n_rows),
                                  random_state=random_state),
                         RidgeClassifier(alpha=1.0 / params["C"], class_weight="balanced"))


class DecisionFusion:
    """Decision-level fusion: one head per block of ``n_columns // n_blocks`` columns (a
    network's descriptor), the give score the mean of the blocks' scores (soft voting; the
    inner folds' threshold then sets the operating point on that scale)."""

    def __init__(self, build: Callable, params: dict[str, Any], n_columns: int, n_rows: int,
                 n_blocks: int):
        if n_blocks < 1 or n_columns % n_blocks:
            raise InputError(f"decision fusion: {n_columns} columns do not split into "
                             f"{n_blocks} equal blocks")
        width = n_columns // n_blocks
        self.blocks = [slice(b * width, (b + 1) * width) for b in range(n_blocks)]
        self.heads = [build(params, width, n_rows) for _ in self.blocks]

    def fit(self, X: np.ndarray, y: np.ndarray) -> "DecisionFusion":
        for head, block in zip(self.heads, self.blocks):
            head.fit(X[:, block], y)
        return self

    def decision_function(self, X: np.ndarray) -> np.ndarray:
        return np.mean([score(h, X[:, b]) for h, b in zip(self.heads, self.blocks)], axis=0)


def _blocks(view: dict) -> int:
    """Heads per candidate: one per network under decision-level fusion, else one."""
    fusion = view.get("fusion", "feature")
    if fusion not in FUSIONS:
        raise InputError(f"fusion must be one of {FUSIONS}, got {fusion!r}")
    return int(view["n_networks"]) if fusion == "decision" else 1


@dataclass
class HeadChoice:
    """What inner-fold selection chose: head parameters, descriptor view, per-tau thresholds."""

    params: dict[str, Any]
    view: dict[str, Any]  # which descriptors, e.g. {"n_bins": 10, "n_networks": 5}
    thresholds: dict[float, float]  # tau -> threshold on the head's score
    inner_f1: float  # mean give-F1 over the objective taus on the inner folds
    table: list[dict]  # every candidate's inner score, for the fit report


def inner_splits(labels: np.ndarray, groups: np.ndarray | None, n_splits: int,
                 random_state: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """Inner folds: ``GroupKFold`` by subject when ``groups`` has at least two subjects, else
    stratified folds over events (a corpus without subject ids)."""
    n = labels.shape[0]
    if groups is not None and np.unique(groups).size >= 2:
        k = int(min(n_splits, np.unique(groups).size))
        return list(GroupKFold(k).split(np.zeros(n), labels, groups))
    k = int(min(n_splits, np.bincount(labels).min()))
    if k < 2:
        raise InputError("inner folds: each class needs at least two events")
    return list(StratifiedKFold(k, shuffle=True, random_state=random_state).split(np.zeros(n), labels))


# (params, n_columns, n_rows) -> unfitted estimator; under decision fusion also n_blocks=
Builder = Callable[..., Any]


def head_builder(name: str, random_state: int) -> Builder:
    """:func:`build_head` of ``name`` as a :data:`Builder`."""
    if name not in HEADS:
        raise InputError(f"head must be one of {HEADS}, got {name!r}")
    return partial(build_head, name, random_state=random_state)


def score(model, X: np.ndarray) -> np.ndarray:
    """A fitted model's give score: its decision function, else its p(give)."""
    if hasattr(model, "decision_function"):
        return model.decision_function(X)
    return model.predict_proba(X)[:, 1]


View = tuple[dict, dict]  # (description, {tau: (n_events x d) descriptors})


LAYOUTS = ("pooled", "per-tau")  # one head on every training tau, or one head per tau


class InnerEnsemble:
    """The inner folds' fitted heads, used as they are for prediction: the score of an event is
    the mean of the K inner heads' scores, so it lives on the scale the thresholds were chosen
    on (no refit whose scale could drift from the inner models'). ``models[k][tau]`` is fold
    k's head for ``tau`` (the same object for every tau when the layout is pooled)."""

    def __init__(self, models: list[dict[float, Any]]):
        self.models = models

    def score(self, X: np.ndarray, tau: float) -> np.ndarray:
        with threadpool_limits(1):
            return np.mean([score(m[nearest(m, tau)], X) for m in self.models], axis=0)


def select_head(build: Builder, grid: Sequence[dict], views: Sequence[View], labels: np.ndarray,
                groups: np.ndarray | None, objective_taus: Sequence[float], n_splits: int,
                random_state: int, layouts: Sequence[str] = LAYOUTS) -> tuple[HeadChoice, InnerEnsemble]:
    """Choose head parameters (from ``grid``), layout, descriptor view and thresholds on inner
    folds (module docstring); returns the choice and the chosen candidate's inner heads.

    ``views``: candidate ``(description, {tau: descriptors of every training event's first
    tau})``, the same taus in each; ``objective_taus``: the fractions whose mean give-F1 is
    maximised (those among the training taus; the first training tau if none is)."""
    splits = inner_splits(labels, groups, n_splits, random_state)
    with threadpool_limits(1):  # BLAS threads cost more than they give on these small solves
        return _select(build, grid, views, labels, splits, objective_taus, layouts)


def _fit_fold(build, params, layout, descriptors, labels, train, n_blocks: int = 1) -> dict[float, Any]:
    taus = sorted(descriptors)
    fused = {} if n_blocks == 1 else {"n_blocks": n_blocks}  # a builder without fusion needs none
    if layout == "per-tau":
        return {t: build(params, descriptors[t].shape[1], train.size, **fused).fit(
            descriptors[t][train], labels[train]) for t in taus}
    rows = np.concatenate([descriptors[t][train] for t in taus])
    model = build(params, rows.shape[1], rows.shape[0], **fused).fit(
        rows, np.tile(labels[train], len(taus)))
    return {t: model for t in taus}


def _select(build, grid, views, labels, splits, objective_taus, layouts):
    best, table = None, []
    for view, descriptors in views:
        taus = sorted(descriptors)
        objective = [t for t in taus if any(abs(t - o) < 1e-9 for o in objective_taus)] or taus[:1]
        for layout in layouts:
            if layout not in LAYOUTS:
                raise InputError(f"layout must be one of {LAYOUTS}, got {layout!r}")
            for params in grid:
                oof = {t: np.zeros(labels.shape[0]) for t in taus}
                models = []
                for train, test in splits:
                    models.append(_fit_fold(build, params, layout, descriptors, labels, train,
                                            _blocks(view)))
                    for t in taus:
                        oof[t][test] = score(models[-1][t], descriptors[t][test])
                thresholds = {t: best_threshold(oof[t], labels)[0] for t in taus}
                inner_f1 = float(np.mean([f1_at(oof[t], labels, thresholds[t]) for t in objective]))
                table.append({**view, "layout": layout, **params, "inner_f1": inner_f1})
                if best is None or inner_f1 > best[0].inner_f1 + 1e-12:
                    best = (HeadChoice(dict(params), {**view, "layout": layout}, thresholds,
                                       inner_f1, table), InnerEnsemble(models))
    return best


def refit_ensemble(build: Builder, choice: HeadChoice, descriptors: dict[float, np.ndarray],
                   labels: np.ndarray, groups: np.ndarray | None, n_splits: int,
                   random_state: int) -> InnerEnsemble:
    """The chosen candidate's inner heads again, from the same data and folds (a saved model's
    heads are rebuilt this way rather than pickled)."""
    splits = inner_splits(labels, groups, n_splits, random_state)
    with threadpool_limits(1):
        return InnerEnsemble([_fit_fold(build, choice.params, choice.view["layout"], descriptors,
                                        labels, train, _blocks(choice.view)) for train, _ in splits])


def nearest(by_tau: dict, tau: float) -> float:
    """The key of ``by_tau`` nearest ``tau`` (the larger one on a tie)."""
    return min(by_tau, key=lambda t: (abs(t - tau), -t))


def threshold_for(thresholds: dict[float, float], tau: float) -> float:
    """The threshold of the training fraction nearest ``tau`` (the larger one on a tie)."""
    return thresholds[nearest(thresholds, tau)]
