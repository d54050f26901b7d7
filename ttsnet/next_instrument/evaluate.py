"""Leave-one-subject-out evaluation of next-instrument prediction (paper Table 3, issue 12).

Every method predicts a distribution over the corpus instruments for each request of the
held-out subject: the six Table 3 methods from the trigram of the three previous requests
(``oversample=True`` is the paper's protocol, section V.D), ``counts`` a back-off trigram count
table (the reference the robot must not lose to), ``robot`` the calibrated model of
:mod:`ttsnet.next_instrument.predictor` (an n-gram, optionally mixed with a feature
regression), chosen on the training subjects alone.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ttsnet.checks import is_int
from ttsnet.corpus import Corpus
from ttsnet.errors import InputError
from ttsnet.loso import run_folds
from ttsnet.next_instrument.baselines import BASELINES, fit_baseline, predicted_ids
from ttsnet.next_instrument.hmm import InstrumentHMM
from ttsnet.next_instrument.ngram import NgramConfig, NgramModel
from ttsnet.next_instrument.predictor import fit_robot
from ttsnet.next_instrument.scores import score_predictions
from ttsnet.next_instrument.sequences import id_sequences, trigram_dataset

TABLE3_METHODS = ("hmm",) + BASELINES
# The count table the issue compares against: three previous requests, add-1/2 smoothing.
COUNTS = NgramConfig(context=3, smoothing="backoff", discount=0.5)
METHODS = TABLE3_METHODS + ("counts", "robot")


def check_requests(corpus: Corpus) -> None:
    """Raise a clear error unless every subject of ``corpus`` has an instrument request, at
    least two subjects and two distinct instruments are requested, and so are two without any
    one subject (each fold's training subjects)."""
    sequences = corpus.instrument_sequences()
    requested = {e.instrument for e in corpus.events if e.label == "give" and e.instrument}
    if not requested:
        raise InputError("no instrument requests: next-instrument prediction needs give events "
                         "that name an instrument")
    if len(requested) < 2:
        raise InputError(f"every request is for {requested.pop()!r}: next-instrument prediction "
                         f"needs at least two distinct requested instruments")
    subjects = sorted({s for s, _ in sequences})
    if len(subjects) < 2:
        raise InputError(f"leave-one-subject-out needs at least two subjects with instrument "
                         f"requests; found {subjects}")
    empty = [s for s in subjects if not any(names for (t, _), names in sequences.items()
                                           if t == s)]
    if empty:
        raise InputError(f"subject {empty[0]!r} has no instrument requests (no give event names "
                         f"an instrument); drop the subject or annotate its requests")
    for subject in subjects:
        others = {name for (s, _), names in sequences.items() if s != subject for name in names}
        if len(others) < 2:
            raise InputError(f"without subject {subject!r} every request is for {others.pop()!r}: "
                             f"the fold holding {subject!r} out cannot train a classifier")


def evaluate_next_instrument(corpus: Corpus, methods: Sequence[str] = TABLE3_METHODS,
                             seed: int = 0, n_jobs: int = 1,
                             hmm_params: Mapping[str, Any] | None = None,
                             oversample: bool = True, progress: bool = False,
                             return_proba: bool = False) -> dict[str, Any]:
    """Leave-one-subject-out scores of each method on the corpus's instrument requests.

    Returns ``{"methods": {name: {"median", "mad", "top1", "top2", "log_loss", "brier", "ece",
    "f1_pooled", "commit", "reliability", "cpu_s", "folds": [{"subject", "f1", "top1",
    "log_loss"}]}},
    "protocol", "oversample", "corpus", "hmm_convergence", "robot_selection", "cpu_s",
    "runtime_s"}``; see :func:`ttsnet.next_instrument.scores.score_predictions`. ``cpu_s``: CPU
    time of all folds summed, which does not depend on other load on the machine; ``runtime_s``:
    wall. Folds run through :func:`ttsnet.loso.run_folds` with ``n_jobs`` workers; each (method,
    fold) draws its seed from ``seed`` alone, so the result does not depend on ``n_jobs``.
    ``oversample`` applies to the six Table 3 methods (the paper's protocol); ``hmm_params``
    override :class:`InstrumentHMM` defaults. With ``return_proba`` each method also holds
    ``"proba"``: its held-out (requests, instruments) probabilities, requests in the order of
    ``corpus.instrument_sequences()`` (for analyses by kind of request; not JSON-able).
    """
    started = time.perf_counter()
    methods = list(methods)
    unknown = [m for m in methods if m not in METHODS]
    if unknown or not methods:
        raise InputError(f"{'unknown method(s) ' + str(unknown) if unknown else 'no method'}; "
                         f"expected some of {', '.join(METHODS)}")
    if len(set(methods)) != len(methods):
        raise InputError(f"methods listed twice: {methods}")
    if not (is_int(n_jobs) and (n_jobs >= 1 or n_jobs == -1)):
        raise InputError(f"n_jobs must be a positive integer or -1 (every core), got {n_jobs!r}")
    if not is_int(seed, low=0):
        raise InputError(f"seed must be a non-negative integer, got {seed!r}")
    tunable = set(InstrumentHMM().get_params()) - {"n_symbols", "random_state", "oversample"}
    if set(hmm_params or {}) - tunable:
        raise InputError(f"unknown hmm_params {sorted(set(hmm_params) - tunable)}; expected "
                         f"some of {sorted(tunable)}")
    check_requests(corpus)
    sequences = corpus.instrument_sequences()
    X, y, groups = trigram_dataset(sequences, corpus.instruments)
    subjects = sorted(set(groups))
    data = {"X": X, "y": y, "groups": groups,
            "trials": id_sequences(sequences, corpus.instruments),
            "n_instruments": len(corpus.instruments)}
    config = {"methods": methods, "seed": int(seed), "subjects": subjects,
              "hmm_params": dict(hmm_params or {}), "oversample": bool(oversample)}
    folds = run_folds(_run_fold, data, subjects, config, n_jobs=n_jobs, progress=progress,
                      desc="next-instrument folds")
    report: dict[str, Any] = {
        "protocol": ("paper: Table 3 methods trained on randomly over-sampled classes"
                     if oversample else "Table 3 methods trained without over-sampling"),
        "oversample": bool(oversample), "methods": {}}
    for method in methods:
        proba = np.zeros((y.size, len(corpus.instruments)))
        for subject, fold in zip(subjects, folds):
            proba[groups == subject] = fold[method]["proba"]
        report["methods"][method] = score_predictions(proba, y, groups, subjects)
        report["methods"][method]["cpu_s"] = float(sum(fold[method]["cpu_s"] for fold in folds))
        if return_proba:
            report["methods"][method]["proba"] = proba
    report["corpus"] = {"subjects": len(subjects),
                        "trials": sum(1 for names in sequences.values() if names),
                        "requests": int(y.size), "instruments": list(corpus.instruments)}
    if "hmm" in methods:
        converged = [ok for fold in folds for ok in fold["hmm"]["converged"]]
        report["hmm_convergence"] = {"fits": len(converged),
                                     "not_converged": converged.count(False)}
    if "robot" in methods:
        report["robot_selection"] = [{"subject": s, **fold["robot"]["chosen"]}
                                     for s, fold in zip(subjects, folds)]
    report["cpu_s"] = float(sum(f[m]["cpu_s"] for f in folds for m in methods))
    report["runtime_s"] = time.perf_counter() - started
    return report


def _run_fold(data: dict, subject: str, config: dict) -> dict[str, dict]:
    """Every method of ``config`` trained without ``subject`` and scored on its requests."""
    X, y, groups = data["X"], data["y"], data["groups"]
    train, test = groups != subject, groups == subject
    fold = config["subjects"].index(subject)
    V = data["n_instruments"]
    out = {}
    for method in config["methods"]:
        started = time.process_time()
        seed = int(np.random.SeedSequence([config["seed"], METHODS.index(method), fold])
                   .generate_state(1)[0])
        entry: dict[str, Any] = {}
        if method in ("counts", "robot"):
            trials = {k: ids for k, ids in data["trials"].items() if k[0] != subject}
            held_out = [ids for k, ids in data["trials"].items() if k[0] == subject]
            if method == "counts":
                model = NgramModel(V, COUNTS.context).fit(trials.values())
                entry["proba"] = model.proba_rows(held_out, COUNTS)
            else:
                robot, _ = fit_robot(trials, V)
                entry["chosen"] = robot.chosen()
                entry["proba"] = robot.proba_rows(held_out)
        else:
            if method == "hmm":
                model = InstrumentHMM(n_symbols=V + 1, random_state=seed,
                                      oversample=config["oversample"], **config["hmm_params"])
                model.fit(X[train], y[train], groups[train])
                entry["converged"] = model.converged_.tolist()
            else:
                model = fit_baseline(method, X[train], y[train], groups[train], V + 1, seed,
                                     oversample=config["oversample"])
            entry["proba"] = _full_proba(model, X[test], V)
        entry["cpu_s"] = time.process_time() - started
        out[method] = entry
    return out


def _full_proba(model, X: np.ndarray, n_instruments: int) -> np.ndarray:
    """``model.predict_proba`` over every instrument (columns id 1..V; 0 for unseen ones),
    with the top column where the model's decision puts it (an SVM's Platt probabilities may
    rank its decision second)."""
    proba = np.zeros((X.shape[0], n_instruments))
    classes = np.asarray(model.classes_, dtype=np.int64)
    proba[:, classes - 1] = model.predict_proba(X)
    predicted = np.asarray(predicted_ids(model, X), dtype=np.int64) - 1
    top = proba.argmax(axis=1)
    swap = np.flatnonzero(top != predicted)
    proba[swap, top[swap]], proba[swap, predicted[swap]] = \
        proba[swap, predicted[swap]], proba[swap, top[swap]]
    return proba
