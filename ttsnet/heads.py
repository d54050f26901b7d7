"""The decision head on TTSNet's descriptors: model, grid, inner-fold selection (issue 11).

A head maps a descriptor matrix to a give score (``decision_function``); the decision is
"give iff score >= threshold", the threshold chosen for give-F1 on inner folds
(:mod:`ttsnet.thresholds`). Heads, by ``name``:

- ``"nystroem"`` (default): standardise, a Nystroem approximation of the RBF kernel
  (:data:`N_COMPONENTS` landmarks), a ridge (least-squares) classifier on it: cost linear in
  the number of rows, and one fit is a small linear solve;
- ``"linear"``: standardise, a ridge classifier on the descriptors themselves;
- ``"rbf-svm"``: standardise, libsvm's exact RBF SVM (cost between quadratic and cubic in rows;
  kept as an option);
- ``"trees"``: extremely randomised trees (:data:`N_TREES`), its give score p(give): no
  scaling and no kernel width, each split reads one descriptor bin.

Selection (:func:`select_head`) is nested inside the outer leave-one-subject-out fold: the
training events are split by ``GroupKFold`` over their subjects; every candidate (parameter
cell x layout x descriptor view, e.g. a number of bins and of networks) is fitted on the inner
training rows and scored on the inner held-out events at each fraction. Layouts: "pooled", one
head on every event at every training fraction, or "per-tau", one head per training fraction
on that fraction's prefixes (issue 11, defect 5). The candidate with the best mean give-F1 over
the objective fractions wins, each fraction's F1 taken at that fraction's best threshold on the
pooled out-of-fold scores. Prediction uses the winner's K inner heads as an ensemble
(:class:`InnerEnsemble`) with those thresholds: the same rule as in selection.

Per-tau challengers (``challengers`` of :func:`select_head`): once the candidate is chosen,
each training fraction's answer may go to another head kind fitted on the winner's view, one
head per fraction on the same inner folds, alone or blended with the winner (:class:`Blend`:
the sum of both scores, each divided by its out-of-fold spread). Either replaces the winner at
a fraction only where its inner give-F1 at that fraction is higher, as a fraction's threshold
is chosen on that fraction alone; the early objective still picks the view and layout.

Fusion of the networks (paper section V.A), by the view's ``"fusion"``: ``"feature"`` (default)
is one head on the concatenated descriptors of all networks; ``"decision"`` is one head per
network on its own block of columns, the score their mean (:class:`DecisionFusion`).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from functools import partial
from typing import Any, Callable, Sequence

import numpy as np
from sklearn.ensemble import ExtraTreesClassifier
from sklearn.kernel_approximation import Nystroem
from threadpoolctl import threadpool_limits
from sklearn.linear_model import RidgeClassifier
from sklearn.model_selection import GroupKFold, StratifiedKFold
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC

from ttsnet.encoding import prefix_length
from ttsnet.errors import InputError
from ttsnet.thresholds import best_threshold, f1_at

HEADS = ("nystroem", "linear", "rbf-svm", "trees")
FUSIONS = ("feature", "decision")
# Nystroem landmarks: more than the descriptor's width (20 networks x 10 bins = 200 columns) so the
# kernel is approximated well, still cheap (the fit is a 300 x 300 solve). With 150, the inner folds
# of six default-corpus folds scored 0.599-0.602 mean give-F1; with 300, 0.600-0.612.
N_COMPONENTS = 300
# trees of the "trees" head. Extremely randomised rather than a random forest or gradient
# boosting for cost: on 2000 x 400 descriptors (one training fraction of a default-corpus fold)
# 100 of them fit in 0.2-0.4 s on one core, histogram gradient boosting with 60 rounds in 1-2 s.
N_TREES = 100
# grids: C is a scale (log-spaced); gamma is relative to the descriptor width d (gamma = g / d,
# scikit-learn's "scale" for standardised features is g = 1). The Nystroem head fixes g = 0.3, a
# kernel wider than "scale": with g in {0.3, 1} the inner folds chose 0.3 on every fold tried
# (two folds of the default corpus), and the grid's cost is linear in its size.
GRIDS: dict[str, list[dict[str, Any]]] = {
    "nystroem": [{"C": c, "g": 0.3} for c in (0.1, 1.0, 10.0)],
    "linear": [{"C": c} for c in (0.01, 0.1, 1.0)],
    "rbf-svm": [{"C": c, "g": g} for c in (1.0, 10.0) for g in (0.3, 1.0)],
    # leaves of 5 events: the deep end of rf-stats' grid (ttsnet.baselines.rf_stats.LEAF_GRID)
    "trees": [{"min_samples_leaf": 5}],
}


def tau_heads_problem(names: Sequence[str]) -> str | None:
    """What is wrong with ``names`` as per-tau challenger heads (``tau_heads``), or None."""
    unknown = [n for n in names if n not in HEADS]
    if unknown:
        return f"tau_heads: unknown heads {unknown}; known: {list(HEADS)}"
    if len(set(names)) != len(names):
        return f"tau_heads: each head once, got {tuple(names)}"
    return None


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
    if name == "trees":
        return ExtraTreesClassifier(n_estimators=N_TREES, max_features="sqrt",
                                    min_samples_leaf=params["min_samples_leaf"],
                                    class_weight="balanced", random_state=random_state, n_jobs=1)
    gamma = params["g"] / max(n_columns, 1)
    if name == "rbf-svm":
        return make_pipeline(StandardScaler(), SVC(kernel="rbf", C=params["C"], gamma=gamma,
                                                   class_weight="balanced"))
    return make_pipeline(StandardScaler(),
                         # n_jobs=1: else it inherits an active joblib backend (a Dask worker's)
                         # and sums the kernel in chunks: thresholds moved in the last bits
                         Nystroem(gamma=gamma, n_components=min(N_COMPONENTS, n_rows),
                                  random_state=random_state, n_jobs=1),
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


class Blend:
    """Soft voting of fitted heads: the weighted sum of their give scores (the weights put each
    score on the unit of its spread, so neither head's scale dominates)."""

    def __init__(self, models: Sequence[Any], weights: Sequence[float]):
        self.models, self.weights = list(models), [float(w) for w in weights]

    def decision_function(self, X: np.ndarray) -> np.ndarray:
        return sum(w * score(m, X) for m, w in zip(self.models, self.weights))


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
    thresholds: dict[float, float]  # tau -> threshold on the score of the head answering tau
    inner_f1: float  # mean give-F1 over the objective taus on the inner folds, as answered (per_tau)
    table: list[dict]  # every candidate's inner score, for the fit report
    # tau -> {"head": kind, **params} of a per-tau challenger that answers that tau instead;
    # with "blend": [weight of the chosen head's score, of the challenger's] when they vote together
    per_tau: dict[float, dict[str, Any]] = field(default_factory=dict)


def inner_splits(labels: np.ndarray, groups: np.ndarray | None, n_splits: int,
                 random_state: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """Inner folds: ``GroupKFold`` by subject when ``groups`` has at least two subjects, else
    stratified folds over events (a corpus without subject ids)."""
    n = labels.shape[0]
    if groups is not None and np.unique(groups).size >= 2:
        k = int(min(n_splits, np.unique(groups).size))
        folds = list(GroupKFold(k).split(np.zeros(n), labels, groups))
        for train, test in folds:
            missing = sorted({0, 1} - set(np.unique(labels[train]).tolist()))
            if missing:
                raise InputError(
                    f"inner folds: holding out subjects {sorted(set(groups[test].tolist()))} "
                    f"leaves training subjects {sorted(set(groups[train].tolist()))} without "
                    f"any {'give' if missing == [1] else 'keep'} event; every inner fold needs "
                    f"both classes (more subjects, or subjects with both kinds of event)")
        return folds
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
    k's head for ``tau`` (when the layout is pooled, the same object for every tau that no
    per-tau challenger answers)."""

    def __init__(self, models: list[dict[float, Any]]):
        self.models = models

    def score(self, X: np.ndarray, tau: float) -> np.ndarray:
        with threadpool_limits(1):
            return np.mean([score(m[nearest(m, tau)], X) for m in self.models], axis=0)


# a per-tau challenger of :func:`select_head`: (head kind, builder, parameter grid)
Challenger = tuple[str, Builder, Sequence[dict]]


def select_head(build: Builder, grid: Sequence[dict], views: Sequence[View], labels: np.ndarray,
                groups: np.ndarray | None, objective_taus: Sequence[float], n_splits: int,
                random_state: int, layouts: Sequence[str] = LAYOUTS,
                challengers: Sequence[Challenger] = ()) -> tuple[HeadChoice, InnerEnsemble]:
    """Choose head parameters (from ``grid``), layout, descriptor view and thresholds on inner
    folds (module docstring); returns the choice and the chosen candidate's inner heads.

    ``views``: candidate ``(description, {tau: descriptors of every training event's first
    tau})``, the same taus in each; ``objective_taus``: the fractions whose mean give-F1 is
    maximised (those among the training taus; the first training tau if none is);
    ``challengers``: head kinds that may answer single fractions instead (module docstring)."""
    splits = inner_splits(labels, groups, n_splits, random_state)
    with threadpool_limits(1):  # BLAS threads cost more than they give on these small solves
        choice, models, oof, descriptors = _select(build, grid, views, labels, splits,
                                                   objective_taus, layouts)
        if challengers:
            _challenge(choice, models, oof, descriptors, labels, splits, objective_taus,
                       challengers)
        return choice, InnerEnsemble(models)


def _fit_fold(build, params, layout, descriptors, labels, train, n_blocks: int = 1) -> dict[float, Any]:
    taus = sorted(descriptors)
    if layout == "per-tau":
        return {t: _fit(build, params, descriptors[t][train], labels[train], n_blocks) for t in taus}
    model = _fit(build, params, np.concatenate([descriptors[t][train] for t in taus]),
                 np.tile(labels[train], len(taus)), n_blocks)
    return {t: model for t in taus}


def _fit(build, params, rows: np.ndarray, labels: np.ndarray, n_blocks: int):
    """One head fitted on ``rows``."""
    fused = {} if n_blocks == 1 else {"n_blocks": n_blocks}  # a builder without fusion needs none
    return build(params, rows.shape[1], rows.shape[0], **fused).fit(rows, labels)


def check_fractions(name: str, fractions: Sequence[float]) -> list[float]:
    """The parameter ``name``'s ``fractions`` of an event as floats: at least one, each in
    (0, 1]; checked before any training."""
    try:
        values = [float(t) for t in fractions]
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a sequence of fractions of an event in (0, 1], got "
                         f"{fractions!r}") from None
    if not values:
        raise InputError(f"{name}: at least one fraction of an event, in (0, 1]")
    for t in values:
        prefix_length(1, t)
    return values


def _objective(taus, objective_taus) -> list[float]:
    """The training fractions the head is selected on: those of ``objective_taus``; with one
    training fraction (e.g. full events only) that one."""
    if not len(objective_taus):
        raise InputError("objective_taus: at least one fraction to select the head on")
    chosen = [t for t in taus if any(abs(t - o) < 1e-9 for o in objective_taus)]
    missing = [o for o in objective_taus if not any(abs(t - o) < 1e-9 for t in taus)]
    if missing and len(taus) > 1:
        warnings.warn(f"objective_taus {list(objective_taus)} are not all among the training "
                      f"fractions {taus}: the head is selected on {chosen or taus[:1]}",
                      UserWarning, stacklevel=4)
    return chosen or taus[:1]


def _select(build, grid, views, labels, splits, objective_taus, layouts):
    """The best candidate: its choice, inner heads, out-of-fold scores and view descriptors."""
    best, table = None, []
    for view, descriptors in views:
        taus = sorted(descriptors)
        objective = _objective(taus, objective_taus)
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
                                       inner_f1, table), models, oof, descriptors)
    return best


def _challenge(choice: HeadChoice, models: list[dict], oof: dict, descriptors: dict,
               labels: np.ndarray, splits, objective_taus, challengers: Sequence[Challenger]) -> None:
    """Give each training fraction to the per-tau challenger, alone or blended with the chosen
    candidate, with the best inner give-F1 there where it beats the chosen candidate alone;
    updates ``choice`` and ``models`` in place."""
    taus = sorted(descriptors)
    n_blocks = _blocks(choice.view)
    f1 = {t: f1_at(oof[t], labels, choice.thresholds[t]) for t in taus}
    answers = {}  # tau -> (blend weights or None, the challenger's inner heads)
    for name, build, grid in challengers:
        for params in grid:
            for t in taus:
                fitted, scores = [], np.zeros(labels.shape[0])
                for train, test in splits:
                    fitted.append(_fit(build, params, descriptors[t][train], labels[train], n_blocks))
                    scores[test] = score(fitted[-1], descriptors[t][test])
                # the blend: both heads' scores, each on the unit of its out-of-fold spread
                weights = [1.0 / max(float(np.std(x)), 1e-12) for x in (oof[t], scores)]
                for blend, candidate in ((None, scores),
                                         (weights, weights[0] * oof[t] + weights[1] * scores)):
                    threshold = best_threshold(candidate, labels)[0]
                    value = f1_at(candidate, labels, threshold)
                    choice.table.append({**choice.view, "layout": "per-tau", "head": name,
                                         **params, "blend": blend is not None, "tau": t,
                                         "inner_f1_at_tau": value, "best_f1_before": f1[t]})
                    if value > f1[t] + 1e-12:
                        f1[t] = value
                        choice.thresholds[t] = threshold
                        choice.per_tau[t] = {"head": name, **params,
                                             **({} if blend is None else {"blend": blend})}
                        answers[t] = (blend, fitted)
    for t, (blend, fitted) in answers.items():
        for fold, model in zip(models, fitted):
            fold[t] = model if blend is None else Blend([fold[t], model], blend)
    choice.inner_f1 = float(np.mean([f1[t] for t in _objective(taus, objective_taus)]))


def refit_ensemble(build: Builder, choice: HeadChoice, descriptors: dict[float, np.ndarray],
                   labels: np.ndarray, groups: np.ndarray | None, n_splits: int,
                   random_state: int, builders: dict[str, Builder] | None = None) -> InnerEnsemble:
    """The chosen candidate's inner heads again, from the same data and folds (a saved model's
    heads are rebuilt this way rather than pickled); ``builders``: the per-tau challengers'
    builders by head kind, for the fractions in ``choice.per_tau``."""
    splits = inner_splits(labels, groups, n_splits, random_state)
    n_blocks = _blocks(choice.view)
    with threadpool_limits(1):
        models = [_fit_fold(build, choice.params, choice.view["layout"], descriptors, labels,
                            train, n_blocks) for train, _ in splits]
        for t, chosen in choice.per_tau.items():
            params = {k: v for k, v in chosen.items() if k not in ("head", "blend")}
            if builders is None or chosen["head"] not in builders:
                raise InputError(f"the head chosen at tau {t} is {chosen['head']!r}; no builder "
                                 "for it was given")
            for fold, (train, _) in zip(models, splits):
                model = _fit(builders[chosen["head"]], params, descriptors[t][train],
                             labels[train], n_blocks)
                fold[t] = model if "blend" not in chosen else Blend([fold[t], model], chosen["blend"])
        return InnerEnsemble(models)


def nearest(by_tau: dict, tau: float) -> float:
    """The key of ``by_tau`` nearest ``tau`` (the larger one on a tie)."""
    return min(by_tau, key=lambda t: (abs(t - tau), -t))


def threshold_for(thresholds: dict[float, float], tau: float) -> float:
    """The threshold of the training fraction nearest ``tau`` (the larger one on a tie)."""
    return thresholds[nearest(thresholds, tau)]
