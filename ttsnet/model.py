"""TTSNet as a scikit-learn classifier (paper section V, Fig. 4; issue 11 "early means early").

``fit(X, y, groups=None)`` takes a list of preprocessed events, each an
(``lead_in`` + L_k frames x M channels) float array (the first ``lead_in`` frames are the stream
just before the event, used only to warm the causal filters up), turn labels (1 = give,
0 = keep) and optionally each event's subject (inner folds hold out whole subjects). Inside:

1. the filter bank and chi-square ranking choose the ``n_features`` best (channel, filter)
   pairs (:mod:`ttsnet.filters`), ranked on the training prefixes (``selection_taus``), at most
   one filter per channel (``one_per_channel``);
2. each selected feature is quantised onto V levels (:mod:`ttsnet.quantize`) and mapped onto
   the excitatory neurons of its own network (:mod:`ttsnet.encoding`, ``mapping``);
3. each network of the SNN group learns with STDP from the training events of both classes
   presented in random repeated order (:mod:`ttsnet.snn`); with ``use_network=False`` (the
   ``no-snn`` ablation) there is no network and the descriptor counts the input's own stimulus
   spikes, i.e. a histogram of the levels visited;
4. the responses are reduced to NHNF descriptors (:mod:`ttsnet.nhnf`, ``nhnf_norm``) and a head
   (:mod:`ttsnet.heads`) is trained on the descriptors of every training event's first ``tau``
   for each of ``train_taus``; head parameters, the number of networks used (``feature_counts``)
   and one decision threshold per training tau are chosen on inner folds (``GroupKFold`` by
   subject) for the mean give-F1 over ``objective_taus``; a head kind of ``tau_heads``, alone
   or blended with the chosen head, then answers a single training tau instead where its inner
   give-F1 at that tau is higher. ``head="paper"`` is this project's earlier reading instead: a
   grid-searched ``classifier`` (stratified folds over events), Platt scaling and argmax.

Early prediction from the first fraction ``tau`` of an event has two modes:

- ``"prefix"`` (default): the whole event is simulated once and the descriptor is taken over
  the prefix window [0, 5 ceil(tau L)) ms. The network and (with ``filter_mode="causal"``) the
  filters are causal, so nothing in that window depends on frames after the prefix, and one
  simulation serves every tau.
- ``"continue"``: only the first ``ceil(tau L)`` frames are fed in and the network keeps running,
  input-free, for the rest of the T ms window; the descriptor spans [0, T).

:data:`PAPER_PARAMS` reproduces the earlier reading (centred filters, random level groups,
eq. (8) divided by the spike count, RS+FS, full-event training, Platt + argmax).
"""

from __future__ import annotations

import json
from numbers import Integral, Real
from pathlib import Path
from typing import Sequence

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin, _fit_context
from sklearn.preprocessing import StandardScaler
from sklearn.utils._param_validation import Interval, StrOptions
from sklearn.utils.metaestimators import available_if
from sklearn.utils.validation import check_is_fitted

from ttsnet import filters
from ttsnet.checks import is_int, is_real
from ttsnet.classifiers import CLASSIFIERS, best_params, fit_classifier
from ttsnet.encoding import MAPPINGS, encode, frames_that_fit, level_neurons, prefix_length
from ttsnet.errors import InputError
from ttsnet.heads import FUSIONS, GRIDS, HEADS, LAYOUTS, HeadChoice, check_fractions, \
    head_builder, refit_ensemble, select_head, tau_heads_problem, threshold_for
from ttsnet.nhnf import AXES, NORMS, nhnf
from ttsnet.quantize import PercentileQuantizer
from ttsnet.report import jsonable
from ttsnet.saved import class_labels, every_field, field, invalid, read_json, read_npz, real_array
from ttsnet.sklearn_api import encode_labels, event_list_tags, give_column, give_labels, positive_score
from ttsnet.snn import STDP_RULES, SNNConfig, SpikeBatch, SpikingNetwork, STDPConfig

PARTIAL_MODES = ("continue", "prefix")
FILTER_MODES = ("causal", "centred")
# fractions the head trains on and the features are ranked on: early ones densely, since the
# early decision is the point, and the full event
DEFAULT_TRAIN_TAUS = (0.1, 0.2, 0.3, 0.5, 0.7, 1.0)
OBJECTIVE_TAUS = (0.1, 0.2, 0.3)  # issue 11: inner folds maximise mean give-F1 over these
_FORMAT_VERSION = 4  # 4: model.json says whether the head was fitted with groups

# This project's earlier reading of the paper (``ttsnet eval --config paper``).
PAPER_PARAMS = dict(kernels=("RS", "FS"), mapping="random", nhnf_norm="total", head="paper",
                    partial_mode="continue", train_taus=None, selection_taus=None,
                    one_per_channel=False, filter_mode="centred", feature_counts=None, cv=5)


class TTSNetClassifier(ClassifierMixin, BaseEstimator):
    """Early turn-taking classifier built on an SNN group.

    Parameters (paper defaults, section V, unless issue 11 says otherwise):
        n_features: networks in the SNN group, one per selected feature (m = 10, section VI.B).
        n_levels: quantisation levels V (40, section V.A).
        neurons_per_level: excitatory neurons stimulated per level (5, section V.A).
        n_bins: NHNF histogram bins B (eq. (8); swept in the experiments).
        bin_counts: candidate B for the inner folds to choose from (None: ``n_bins`` only).
        time_bin_counts: candidate numbers of time spans the NHNF window is cut into, each binned
            over the neurons (:func:`ttsnet.nhnf.nhnf`), for the inner folds to choose from
            (None: one span, eq. (8)).
        nhnf_axis: the firing-map axis the NHNF bins, "neuron" or "time" (:mod:`ttsnet.nhnf`).
        nhnf_norm: "window" (eq. (8): spikes per ms of the window) or "total".
        mapping: level-to-neuron mapping, "contiguous" or "random" (:mod:`ttsnet.encoding`).
        head: decision head, one of :data:`ttsnet.heads.HEADS` or "paper".
        tau_heads: head kinds (of :data:`ttsnet.heads.HEADS`) that may answer single training
            fractions instead of ``head``, alone or blended with it, where their inner-fold
            give-F1 at that fraction is higher (:func:`ttsnet.heads.select_head`); None:
            ``head`` answers every fraction.
        fusion: how the networks are combined (paper section V.A): "feature" (one head on the
            concatenated descriptors) or "decision" (one head per network, their scores
            averaged; not with ``head="paper"``).
        classifier: base classifier of ``head="paper"``, one of :data:`ttsnet.classifiers.CLASSIFIERS`.
        kernels: (excitatory, inhibitory) Izhikevich kernels (Table 1); RS-LTS, the pair the paper
            uses for Figs. 14 and 15.
        n_presentations: STDP training presentations per network (3600 x 250 ms, section V.B.1).
        i_stim: current a stimulated neuron receives for its 1 ms step (20, section IV.B).
        stdp_rule: "pair" (the paper, section V.B.1) or "reference" (Izhikevich's reference
            code: nearest-spike traces, a derivative applied once a second with a drift;
            :class:`ttsnet.snn.STDPConfig`).
        t_ms: simulation window per input in ms (250).
        partial_mode: "prefix" or "continue" (see the module docstring).
        train_taus: fractions of every training event the head is trained on (None: full events
            only, the paper).
        objective_taus: fractions whose mean inner-fold give-F1 selects the head.
        selection_taus: fractions the chi-square ranking sees (None: full events, the paper).
        one_per_channel: at most one (the best) filter per channel in the selection.
        feature_counts: candidate numbers of networks (the best-ranked ones) for the inner folds
            to choose from (None: all ``n_features``).
        filter_mode: "causal" (one-sided filters) or "centred" (:mod:`ttsnet.filters`).
        lead_in: frames of stream history in front of each event of ``X`` (filter warm-up).
        use_network: False for the no-network ablation (descriptor of the input stimulus).
        feature_specs: fixed features to use instead of the chi-square selection.
        cv: inner folds (GroupKFold by subject when ``groups`` are given).
        random_state: seed for every random choice (networks, mapping, presentation order).
        n_jobs: joblib workers of the ``head="paper"`` grid search.
    """

    _parameter_constraints: dict = {
        "n_features": [Interval(Integral, 1, None, closed="left")],
        "n_levels": [Interval(Integral, 2, None, closed="left")],
        "neurons_per_level": [Interval(Integral, 1, None, closed="left")],
        "n_bins": [Interval(Integral, 1, None, closed="left")],
        "bin_counts": ["array-like", None],
        "time_bin_counts": ["array-like", None],
        "nhnf_axis": [StrOptions(set(AXES))],
        "nhnf_norm": [StrOptions(set(NORMS))],
        "mapping": [StrOptions(set(MAPPINGS))],
        "head": [StrOptions(set(HEADS) | {"paper"})],
        "tau_heads": ["array-like", None],
        "fusion": [StrOptions(set(FUSIONS))],
        "classifier": [StrOptions(set(CLASSIFIERS))],
        "kernels": [tuple, list],
        "n_presentations": [Interval(Integral, 1, None, closed="left")],
        "i_stim": [Interval(Real, 0, None, closed="neither")],
        "stdp_rule": [StrOptions(set(STDP_RULES))],
        "t_ms": [Interval(Integral, 1, None, closed="left")],
        "partial_mode": [StrOptions(set(PARTIAL_MODES))],
        "train_taus": ["array-like", None],
        "objective_taus": ["array-like"],
        "selection_taus": ["array-like", None],
        "one_per_channel": ["boolean"],
        "feature_counts": ["array-like", None],
        "filter_mode": [StrOptions(set(FILTER_MODES))],
        "lead_in": [Interval(Integral, 0, None, closed="left")],
        "use_network": ["boolean"],
        "feature_specs": [list, tuple, None],
        "cv": [Interval(Integral, 2, None, closed="left")],
        "random_state": [Interval(Integral, 0, None, closed="left")],
        "n_jobs": [Integral, None],
    }

    def __init__(self, n_features: int = 10, n_levels: int = 40, neurons_per_level: int = 5,
                 n_bins: int = 10, bin_counts: Sequence[int] | None = None,
                 time_bin_counts: Sequence[int] | None = None,
                 nhnf_axis: str = "neuron", nhnf_norm: str = "window",
                 mapping: str = "contiguous", head: str = "nystroem",
                 tau_heads: Sequence[str] | None = None, fusion: str = "feature",
                 classifier: str = "svm",
                 kernels: tuple[str, str] = ("RS", "LTS"), n_presentations: int = 3600,
                 i_stim: float = 20.0, stdp_rule: str = "pair",
                 t_ms: int = 250, partial_mode: str = "prefix",
                 train_taus: Sequence[float] | None = DEFAULT_TRAIN_TAUS,
                 objective_taus: Sequence[float] = OBJECTIVE_TAUS,
                 selection_taus: Sequence[float] | None = DEFAULT_TRAIN_TAUS,
                 one_per_channel: bool = True, feature_counts: Sequence[int] | None = None,
                 filter_mode: str = "causal", lead_in: int = 0, use_network: bool = True,
                 feature_specs: Sequence[filters.FeatureSpec] | None = None, cv: int = 3,
                 random_state: int = 0, n_jobs: int = 1):
        self.n_features = n_features
        self.n_levels = n_levels
        self.neurons_per_level = neurons_per_level
        self.n_bins = n_bins
        self.bin_counts = bin_counts
        self.time_bin_counts = time_bin_counts
        self.nhnf_axis = nhnf_axis
        self.nhnf_norm = nhnf_norm
        self.mapping = mapping
        self.head = head
        self.tau_heads = tau_heads
        self.fusion = fusion
        self.classifier = classifier
        self.kernels = kernels
        self.n_presentations = n_presentations
        self.i_stim = i_stim
        self.stdp_rule = stdp_rule
        self.t_ms = t_ms
        self.partial_mode = partial_mode
        self.train_taus = train_taus
        self.objective_taus = objective_taus
        self.selection_taus = selection_taus
        self.one_per_channel = one_per_channel
        self.feature_counts = feature_counts
        self.filter_mode = filter_mode
        self.lead_in = lead_in
        self.use_network = use_network
        self.feature_specs = feature_specs
        self.cv = cv
        self.random_state = random_state
        self.n_jobs = n_jobs

    def __sklearn_tags__(self):
        return event_list_tags(super().__sklearn_tags__())

    # ------------------------------------------------------------------ fitting
    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X: Sequence[np.ndarray], y, groups=None) -> "TTSNetClassifier":
        """Select features, train the SNN group with STDP, choose and fit the head.
        ``groups``: subject id of each event (inner folds hold out whole subjects)."""
        challengers, taus = self._check_params()
        X = check_events(X, None, self.lead_in)
        self.classes_, y = encode_labels(y, len(X))
        if groups is not None and np.shape(groups) != (len(X),):
            raise InputError(f"groups must hold one subject id per event ({len(X)}), got shape "
                             f"{np.shape(groups)}")
        self.n_features_in_ = X[0].shape[1]
        self._fit_features(X, y)
        levels = self.quantizer_.transform(self._features(X))
        self._fit_networks(levels)
        responses = self._responses(X, taus, self.partial_mode)
        self.train_labels_ = np.tile(y, len(taus))
        if self.head == "paper":
            descriptors = self._descriptors_of(responses, self.n_bins)
            self.train_descriptors_ = np.concatenate([descriptors[t] for t in taus])
            self._fit_paper_head(self.train_descriptors_, self.train_labels_)
            return self
        self.train_groups_ = None if groups is None else np.asarray(groups)
        views = self._views(responses)
        self.head_choice_, self.classifier_ = select_head(
            head_builder(self.head, self.random_state), GRIDS[self.head], views, y,
            self.train_groups_, [float(t) for t in self.objective_taus], self.cv, self.random_state,
            challengers=challengers)
        # the chosen view's descriptors are among the candidates already (its view adds a layout)
        chosen = next(d for v, d in views if all(self.head_choice_.view[k] == x for k, x in v.items()))
        self.train_descriptors_ = np.concatenate([chosen[t] for t in taus])
        return self

    def _check_params(self) -> tuple[list[tuple], list[float]]:
        """The checks of the parameters that need no data, before any training (and on load);
        returns the per-tau challengers and the training fractions."""
        if self.head == "paper" and self.fusion != "feature":
            raise InputError(f"fusion={self.fusion!r} needs one of the heads {HEADS}; "
                             "head='paper' fuses features only")
        challengers = self._challengers()
        taus = self._train_taus()
        if self.selection_taus:
            check_fractions("selection_taus", self.selection_taus)
        if self.head != "paper":
            check_fractions("objective_taus", self.objective_taus)
        for name in ("bin_counts", "time_bin_counts", "feature_counts"):
            candidate_counts(name, getattr(self, name), 1)
        frames_that_fit(self.t_ms, self.neurons_per_level)
        return challengers, taus

    def _challengers(self) -> list[tuple]:
        """The per-tau challengers of ``tau_heads``: (kind, builder, grid)."""
        names = [] if self.tau_heads is None else list(self.tau_heads)
        problem = tau_heads_problem(names)
        if problem:
            raise InputError(problem)
        if names and self.head == "paper":
            raise InputError("tau_heads needs one of the thresholded heads "
                             f"{HEADS}; head='paper' decides by Platt probabilities")
        return [(n, head_builder(n, self.random_state), GRIDS[n]) for n in names]

    def _train_taus(self) -> list[float]:
        if self.train_taus is not None and not len(self.train_taus):
            raise InputError("train_taus: at least one training fraction (or None: full events)")
        return sorted({1.0} if self.train_taus is None else set(check_fractions("train_taus",
                                                                               self.train_taus)))

    def _fit_features(self, X: list[np.ndarray], y: np.ndarray) -> None:
        if self.feature_specs is None:
            channels = [f"channel {i}" for i in range(self.n_features_in_)]  # names only label specs
            self.feature_specs_ = filters.select_features(
                X, y, channels, m=int(self.n_features), one_per_channel=bool(self.one_per_channel),
                causal=self.filter_mode == "causal", lead_in=int(self.lead_in),
                prefix_taus=self.selection_taus)
        else:
            self.feature_specs_ = list(self.feature_specs)
            for spec in self.feature_specs_:
                if not 0 <= spec.channel < self.n_features_in_:
                    raise InputError(f"feature spec {spec} names channel {spec.channel}, "
                                     f"events have {self.n_features_in_} channels")
        self.quantizer_ = PercentileQuantizer(self.n_levels).fit(self._features(X))

    def _fit_networks(self, levels: list[np.ndarray]) -> None:
        config = self.snn_config()
        self.networks_, self.groups_, self.training_logs_ = [], [], []
        for j in range(len(self.feature_specs_)):
            seed = _feature_seed(self.random_state, j)
            groups = level_neurons(self.n_levels, self.neurons_per_level, config.n_exc, seed,
                                   self.mapping)
            self.groups_.append(groups)
            if self.use_network:
                net = SpikingNetwork.build(config, seed=seed)
                stimuli = [encode(lv[:, j], groups, self.t_ms) for lv in levels]
                self.training_logs_.append(net.train(stimuli, seed=seed))
                self.networks_.append(net)

    def snn_config(self) -> SNNConfig:
        """The :class:`SNNConfig` every network of this model is built with (kernels, T window,
        stimulus current, STDP rule, presentations), from the parameters."""
        return SNNConfig(kernels=tuple(self.kernels), t_ms=self.t_ms, i_stim=float(self.i_stim),
                         stdp=STDPConfig(rule=self.stdp_rule),
                         n_presentations=self.n_presentations)

    def _views(self, responses: dict) -> list[tuple[dict, dict]]:
        """Candidate descriptor views for the inner folds: every number of bins in
        ``bin_counts`` x of time spans in ``time_bin_counts`` x of (best-ranked) networks in
        ``feature_counts``."""
        n = len(self.feature_specs_)
        counts = sorted({min(c, n) for c in candidate_counts("feature_counts", self.feature_counts, n)})
        spans = candidate_counts("time_bin_counts", self.time_bin_counts, 1)
        views = []
        for n_bins in candidate_counts("bin_counts", self.bin_counts, self.n_bins):
            for time_bins in spans:
                descriptors = self._descriptors_of(responses, n_bins, time_bins)
                width = n_bins * time_bins
                for c in counts:
                    views.append(({"n_bins": n_bins, "time_bins": time_bins, "n_networks": c,
                                   "fusion": self.fusion},
                                  {t: d[:, : c * width] for t, d in descriptors.items()}))
        return views

    def _chosen(self, responses: dict) -> dict:
        """The descriptors of the chosen view: its bins, time spans and networks."""
        view = self.head_choice_.view
        time_bins = int(view.get("time_bins", 1))
        descriptors = self._descriptors_of(responses, view["n_bins"], time_bins)
        width = view["n_networks"] * view["n_bins"] * time_bins
        return {t: d[:, :width] for t, d in descriptors.items()}

    def _fit_paper_head(self, descriptors: np.ndarray, labels: np.ndarray) -> None:
        self.scaler_ = StandardScaler().fit(descriptors)
        z = self.scaler_.transform(descriptors)
        self.classifier_params_ = best_params(self.classifier, z, labels, self.random_state,
                                              cv=self.cv, n_jobs=self.n_jobs)
        self.classifier_ = fit_classifier(self.classifier, self.classifier_params_, z, labels,
                                          self.random_state)

    # --------------------------------------------------------------- responses
    def _features(self, X: list[np.ndarray]) -> list[np.ndarray]:
        """The selected filtered features of the events, lead-in dropped after filtering."""
        causal = self.filter_mode == "causal"
        return [filters.extract(x, self.feature_specs_, causal)[self.lead_in:] for x in X]

    def responses(self, X: Sequence[np.ndarray], tau: float = 1.0,
                  mode: str | None = None) -> tuple[list, np.ndarray]:
        """Spikes of every network for the first ``tau`` of each event, and each event's
        descriptor window in ms: ``(one SpikeBatch per network, t_end (n_events,))``.
        Without a network (``use_network=False``) the "spikes" are the input stimulus."""
        check_is_fitted(self, "groups_")
        X = check_events(X, self.n_features_in_, self.lead_in)
        mode = self._mode(mode)
        prefix_length(1, tau)  # validates tau
        return self._responses(X, [float(tau)], mode)[float(tau)]

    def _mode(self, mode: str | None) -> str:
        mode = self.partial_mode if mode is None else mode
        if mode not in PARTIAL_MODES:
            raise InputError(f"mode must be one of {PARTIAL_MODES}, got {mode!r}")
        return mode

    def _responses(self, X: list[np.ndarray], taus: Sequence[float], mode: str) -> dict:
        if mode == "continue":
            out = {}
            for tau in taus:
                # the input is the first tau of the event: nothing after it reaches the filters
                cut = [x[: self.lead_in + prefix_length(x.shape[0] - self.lead_in, tau)] for x in X]
                out[tau] = self._simulate(self.quantizer_.transform(self._features(cut)))
            return out
        levels = self.quantizer_.transform(self._features(X))
        spikes, _ = self._simulate(levels)
        return {tau: (spikes, np.array([self.descriptor_window_ms(lv.shape[0], tau, "prefix")
                                        for lv in levels]))
                for tau in taus}

    def _descriptors_of(self, responses: dict, n_bins: int, time_bins: int = 1) -> dict:
        return {tau: descriptors_of(spikes, t_end, n_bins, self.nhnf_axis, self.nhnf_norm, time_bins)
                for tau, (spikes, t_end) in responses.items()}

    def _head_descriptors(self, X: list[np.ndarray], taus: Sequence[float], mode: str) -> dict:
        """What the fitted head reads: descriptors at the chosen bins and networks."""
        responses = self._responses(X, taus, mode)
        if self.head == "paper":
            return self._descriptors_of(responses, self.n_bins)
        return self._chosen(responses)

    def descriptors(self, X: Sequence[np.ndarray], tau: float = 1.0, mode: str | None = None,
                    n_bins: int | None = None, time_bins: int = 1) -> np.ndarray:
        """NHNF descriptors (n_events x n_features * time_bins * n_bins) of the first ``tau`` of
        each event (the head reads the first networks' columns at its chosen view)."""
        spikes, t_end = self.responses(X, tau, mode)
        return descriptors_of(spikes, t_end, self.n_bins if n_bins is None else n_bins,
                              self.nhnf_axis, self.nhnf_norm, time_bins)

    # --------------------------------------------------------------- prediction
    def decision_at(self, X: Sequence[np.ndarray], taus: Sequence[float],
                    mode: str | None = None) -> dict[float, np.ndarray]:
        """``{tau: (n_events,) give score}`` for several fractions (one simulation in "prefix"
        mode). The score ranks keep (low) to give (high): the head's decision value minus the
        tau's threshold (give iff > = 0), or, for ``head="paper"``, the Platt p(give) - 0.5."""
        check_is_fitted(self, "classifier_")
        X = check_events(X, self.n_features_in_, self.lead_in)
        for tau in taus:
            prefix_length(1, tau)
        taus = [float(t) for t in taus]
        descriptors = self._head_descriptors(X, taus, self._mode(mode))
        if self.head == "paper":
            return {t: self.classifier_.predict_proba(self.scaler_.transform(d))[:, 1] - 0.5
                    for t, d in descriptors.items()}
        thresholds = self.head_choice_.thresholds
        return {t: self.classifier_.score(d, t) - threshold_for(thresholds, t)
                for t, d in descriptors.items()}

    def decision_function(self, X: Sequence[np.ndarray], tau: float = 1.0,
                          mode: str | None = None) -> np.ndarray:
        """(n_events,) score of ``classes_[1]`` from the first ``tau`` of each event, as in
        scikit-learn: the give score of :meth:`decision_at`, negated when ``classes_[1]`` is
        keep (labels ``"give"`` / ``"keep"``)."""
        score = self.decision_at(X, [tau], mode)[float(tau)]  # checks the fit first
        return positive_score(self.classes_, score)

    def _has_probabilities(self) -> bool:
        if self.head != "paper":
            raise AttributeError(f"head {self.head!r} gives no probabilities (it ranks by a "
                                 "thresholded score): use decision_function or predict")
        return True

    # absent unless head="paper", so scikit-learn's hasattr checks (soft voting, scorers) see it
    @available_if(_has_probabilities)
    def predict_proba(self, X: Sequence[np.ndarray], tau: float = 1.0,
                      mode: str | None = None) -> np.ndarray:
        """(n_events x 2) Platt-scaled probabilities of ``classes_`` from the first ``tau`` of
        each event; only ``head="paper"`` has them (the other heads decide by a threshold
        chosen on inner folds, see :meth:`decision_function`)."""
        check_is_fitted(self, "classifier_")
        X = check_events(X, self.n_features_in_, self.lead_in)
        d = self._head_descriptors(X, [float(tau)], self._mode(mode))[float(tau)]
        keep_give = self.classifier_.predict_proba(self.scaler_.transform(d))
        return keep_give if give_column(self.classes_) == 1 else keep_give[:, ::-1]

    def predict_at_taus(self, X: Sequence[np.ndarray], taus: Sequence[float],
                        mode: str | None = None) -> dict[float, np.ndarray]:
        """``{tau: predicted labels}`` (in the encoding of ``y`` given to ``fit``)."""
        return {t: self._label(s) for t, s in self.decision_at(X, taus, mode).items()}

    def predict(self, X: Sequence[np.ndarray], tau: float = 1.0, mode: str | None = None) -> np.ndarray:
        """Predicted labels (in the encoding of ``y`` given to ``fit``)."""
        return self._label(self.decision_at(X, [tau], mode)[float(tau)])

    def _label(self, score: np.ndarray) -> np.ndarray:
        # paper head: argmax of Platt probabilities, a tie (p = 0.5) to keep (argmax with 0/1 labels)
        return give_labels(self.classes_, score > 0 if self.head == "paper" else score >= 0)

    @property
    def max_frames(self) -> int:
        """Frames of an event (after the lead-in) that fit the T window: later ones are not
        encoded."""
        return frames_that_fit(self.t_ms, self.neurons_per_level)

    def descriptor_window_ms(self, n_frames: int, tau: float = 1.0, mode: str | None = None
                             ) -> int:
        """The span (ms) the NHNF counts over for an event of ``n_frames`` (after the lead-in)
        seen to fraction ``tau``: in ``"prefix"`` mode the stimulated span of the frames seen,
        ceil(tau * min(n_frames, max_frames)) x neurons_per_level; in ``"continue"`` mode
        (the input stops at tau, the network runs on) the whole T window. ``mode`` defaults to
        ``partial_mode``."""
        if (mode or self.partial_mode) == "continue":
            return int(self.t_ms)
        return prefix_length(min(n_frames, self.max_frames), tau) * self.neurons_per_level

    def _simulate(self, levels: list[np.ndarray]) -> tuple[list, np.ndarray]:
        """Each network's response to its feature's level sequences, over the full T window."""
        spikes = []
        for j, groups in enumerate(self.groups_):
            stimuli = [encode(lv[:, j], groups, self.t_ms) for lv in levels]
            if self.use_network:
                spikes.append(self.networks_[j].simulate(stimuli))
            else:
                spikes.append(stimulus_batch(stimuli, self.snn_config()))
        return spikes, np.full(len(levels), self.t_ms)

    # ------------------------------------------------------------------ helpers
    def fit_report(self) -> dict:
        """What the inner folds chose (JSON-able), for the evaluation's results."""
        check_is_fitted(self, "classifier_")
        report = {"features": [[s.channel, s.filter] for s in self.feature_specs_]}
        if self.head == "paper":
            report["classifier_params"] = jsonable(self.classifier_params_)
        else:
            c = self.head_choice_
            report.update(head_params=jsonable(c.params), view=jsonable(c.view),
                          inner_f1=c.inner_f1,
                          tau_heads={f"{t:.2f}": jsonable(h) for t, h in sorted(c.per_tau.items())},
                          thresholds={f"{t:.2f}": float(v) for t, v in c.thresholds.items()})
        return report

    # -------------------------------------------------------------- persistence
    def save(self, directory: str | Path) -> None:
        """Write the fitted model as JSON + .npz files (no pickle) into ``directory``."""
        check_is_fitted(self, "classifier_")
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        params = jsonable(self.get_params())  # numpy numbers (i_stim=np.float32(20)) as plain ones
        for name in ("kernels", "objective_taus"):
            params[name] = [v if isinstance(v, str) else float(v) for v in params[name]]
        for name in ("train_taus", "selection_taus"):
            params[name] = None if params[name] is None else [float(t) for t in params[name]]
        params["tau_heads"] = None if self.tau_heads is None else [str(h) for h in self.tau_heads]
        for name in ("feature_counts", "bin_counts", "time_bin_counts"):
            params[name] = None if params[name] is None else [int(c) for c in params[name]]
        params["feature_specs"] = None if self.feature_specs is None else [
            [s.channel, s.filter] for s in self.feature_specs]
        meta = {
            "format_version": _FORMAT_VERSION,
            "params": params,
            "n_features_in": int(self.n_features_in_),
            "classes": self.classes_.tolist(),
            "feature_specs": [[s.channel, s.filter] for s in self.feature_specs_],
            "grouped": getattr(self, "train_groups_", None) is not None,
        }
        if self.head == "paper":
            meta["classifier_params"] = jsonable(self.classifier_params_)
        else:
            c = self.head_choice_
            meta["head_choice"] = {"params": jsonable(c.params), "view": jsonable(c.view),
                                   "inner_f1": c.inner_f1,
                                   "thresholds": [[t, v] for t, v in c.thresholds.items()],
                                   "per_tau": [[t, jsonable(h)] for t, h in c.per_tau.items()]}
        (directory / "model.json").write_text(json.dumps(meta, indent=2))
        arrays = dict(low=self.quantizer_.low_, high=self.quantizer_.high_,
                      groups=np.stack(self.groups_), descriptors=self.train_descriptors_,
                      labels=self.train_labels_)
        if getattr(self, "train_groups_", None) is not None:
            groups = np.asarray(self.train_groups_)
            # in their own dtype: GroupKFold orders subjects by value, and "10" < "2" as strings
            arrays["groups_of_events"] = groups if groups.dtype.kind in "biufU" else groups.astype(str)
        np.savez(directory / "head.npz", **arrays)
        for j, net in enumerate(self.networks_):
            net.save(directory / f"network_{j:02d}.npz")

    @classmethod
    def load(cls, directory: str | Path) -> "TTSNetClassifier":
        """Read a model written by :meth:`save`; its predictions equal the saved model's.

        The head is refitted on the stored training descriptors with the stored parameters and
        seed, which reproduces it exactly without serialising estimator objects.
        """
        directory = Path(directory)
        meta_path, head_path = directory / "model.json", directory / "head.npz"
        if not meta_path.is_file():
            raise InputError(f"{meta_path}: missing; not a saved TTSNet model directory")
        meta = read_json(meta_path)
        if meta.get("format_version") != _FORMAT_VERSION:
            raise InputError(f"{meta_path}: format_version {meta.get('format_version')!r}, "
                             f"expected {_FORMAT_VERSION}")
        params = dict(field(meta, "params", meta_path, lambda v: isinstance(v, dict),
                            "an object of TTSNetClassifier parameters"))
        every_field(params, cls._get_param_names(), meta_path, "params")
        for name in ("kernels", "objective_taus", "train_taus", "selection_taus", "tau_heads",
                     "feature_counts", "bin_counts", "time_bin_counts"):
            if isinstance(params.get(name), list):  # anything else: the parameter check says so
                params[name] = tuple(params[name])
        if params.get("feature_specs") is not None:
            params["feature_specs"] = _saved_specs(params["feature_specs"], meta_path,
                                                   "params.feature_specs")
        try:
            model = cls(**params)
            model._validate_params()
            challengers, taus = model._check_params()
            model.snn_config()  # kernels, currents and STDP rule
        except (TypeError, ValueError) as exc:  # unknown names; values of the wrong type or range
            raise InputError(f"{meta_path}: params: {exc}") from None
        model.n_features_in_ = int(field(meta, "n_features_in", meta_path,
                                         lambda v: is_int(v, low=1), "an integer >= 1"))
        classes = field(meta, "classes", meta_path,
                        lambda v: class_labels(v) and len(v) == len(set(v)) == 2,
                        "two distinct labels of one kind (keep and give)")
        model.classes_ = np.unique(classes)  # files before 2026-12-17 list give last
        model.feature_specs_ = _saved_specs(field(meta, "feature_specs", meta_path), meta_path,
                                            "field 'feature_specs'", model.n_features_in_)
        n_specs = len(model.feature_specs_)
        if model.head == "paper":
            model.classifier_params_ = field(meta, "classifier_params", meta_path,
                                             lambda v: isinstance(v, dict), "an object")
            width = n_specs * model.n_bins
        else:
            choice = _saved_choice(field(meta, "head_choice", meta_path,
                                         lambda v: isinstance(v, dict), "an object"),
                                   model.head, taus, n_specs, model.fusion,
                                   f"{meta_path}: head_choice")
            model.head_choice_, view = choice, choice.view
            width = view["n_networks"] * view["n_bins"] * view["time_bins"]
        head = read_npz(head_path, ("low", "high", "groups", "descriptors", "labels"))
        model.quantizer_ = PercentileQuantizer(model.n_levels)
        model.quantizer_.low_ = real_array(head["low"], (n_specs,), head_path, "low")
        model.quantizer_.high_ = real_array(head["high"], (n_specs,), head_path, "high")
        if np.any(model.quantizer_.low_ > model.quantizer_.high_):  # fit never writes this
            j = int(np.argmax(model.quantizer_.low_ > model.quantizer_.high_))
            raise InputError(f"{head_path}: low must not exceed high (feature {j}: "
                             f"{model.quantizer_.low_[j]} > {model.quantizer_.high_[j]})")
        model.quantizer_.n_features_in_ = n_specs
        groups, n_exc = head["groups"], model.snn_config().n_exc
        shape = (n_specs, model.n_levels, model.neurons_per_level)
        if groups.shape != shape or groups.dtype.kind not in "iu" or groups.min() < 0 \
                or groups.max() >= n_exc:
            got = f"{groups.dtype} shape {groups.shape}" + (
                f", values in [{groups.min()}, {groups.max()}]"
                if groups.size and groups.dtype.kind in "iu" else "")
            raise InputError(f"{head_path}: groups must be ({n_specs} features x {model.n_levels} "
                             f"levels x {model.neurons_per_level} neurons) excitatory indices in "
                             f"[0, {n_exc}), got {got}")
        model.groups_ = list(groups)
        labels = head["labels"]
        if labels.ndim != 1 or labels.size % len(taus) or labels.dtype.kind not in "iu" \
                or not np.isin(labels, (0, 1)).all():
            raise InputError(f"{head_path}: labels must be 0 (keep) / 1 (give), one per event "
                             f"and training fraction ({len(taus)}), got {labels.dtype} shape "
                             f"{labels.shape}")
        descriptors = real_array(head["descriptors"], (labels.size, width), head_path,
                                 "descriptors")
        grouped = field(meta, "grouped", meta_path, lambda v: isinstance(v, bool),
                        "true or false (whether the head was fitted with groups)")
        event_groups = head.get("groups_of_events")
        n = labels.size // len(taus)
        if grouped != (event_groups is not None):
            raise InputError(f"{head_path}: groups_of_events {'missing' if grouped else 'present'}, "
                             f"but {meta_path} says grouped={str(grouped).lower()}")
        if event_groups is not None and (
                event_groups.shape != (n,) or event_groups.dtype.kind not in "biufU"
                or (event_groups.dtype.kind == "f" and not np.isfinite(event_groups).all())):
            raise InputError(f"{head_path}: groups_of_events must hold one subject id (finite "
                             f"numbers or text) per event ({n}), got {event_groups.dtype} shape "
                             f"{event_groups.shape}")
        model.networks_ = [SpikingNetwork.load(directory / f"network_{j:02d}.npz")
                           for j in range(n_specs)] if model.use_network else []
        for j, net in enumerate(model.networks_):  # built from the params: must agree with them
            set_by_params = [(c.kernels, c.t_ms, c.i_stim, c.stdp.rule, c.n_presentations)
                             for c in (net.config, model.snn_config())]
            if set_by_params[0] != set_by_params[1]:
                raise InputError(f"{directory / f'network_{j:02d}.npz'}: (kernels, t_ms, i_stim, "
                                 f"stdp rule, n_presentations) {set_by_params[0]} differ from "
                                 f"the params in model.json {set_by_params[1]}")
        model.training_logs_ = []
        model.train_descriptors_, model.train_labels_ = descriptors, labels
        try:  # the head is refitted: anything it cannot learn from is a bad file
            if model.head == "paper":
                model.scaler_ = StandardScaler().fit(descriptors)
                model.classifier_ = fit_classifier(model.classifier, model.classifier_params_,
                                                   model.scaler_.transform(descriptors), labels,
                                                   model.random_state)
            else:
                per_tau = {t: descriptors[k * n:(k + 1) * n] for k, t in enumerate(taus)}
                model.train_groups_ = event_groups
                model.classifier_ = refit_ensemble(head_builder(model.head, model.random_state),
                                                   model.head_choice_, per_tau, labels[:n],
                                                   model.train_groups_, model.cv,
                                                   model.random_state,
                                                   {name: b for name, b, _ in challengers})
        except ValueError as exc:  # InputError and scikit-learn's errors about the parameters
            raise InputError(f"{directory}: the saved head cannot be refitted: {exc}") from None
        return model


def _saved_specs(value: object, path: Path, name: str, n_channels: int | None = None
                 ) -> list[filters.FeatureSpec]:
    """Field ``name`` of ``path``, a list of [channel, filter] pairs, as feature specs (with
    ``n_channels``: at least one, each channel below it)."""
    if not isinstance(value, list) or not all(isinstance(p, list) and len(p) == 2 for p in value) \
            or (n_channels is not None and not value):
        raise invalid(path, name, "a non-empty list of [channel, filter] pairs", value)
    try:
        specs = [filters.FeatureSpec(c, f) for c, f in value]
    except ValueError as exc:
        raise InputError(f"{path}: {name}: {exc}") from None
    for spec in specs:
        if n_channels is not None and spec.channel >= n_channels:
            raise InputError(f"{path}: {name}: {spec} names channel {spec.channel}, the model "
                             f"reads {n_channels} channels (n_features_in)")
    return specs


def _saved_choice(value: object, head: str, taus: list[float], n_specs: int, fusion: str,
                  where: str) -> HeadChoice:
    """A saved ``head_choice``: the head's parameters (those of its grid), the view (bins, time
    spans, up to ``n_specs`` networks, layout, the params' ``fusion``), one threshold per
    training fraction."""

    def head_params(params: object, kind: str, name: str) -> dict:
        grid = set(GRIDS[kind][0])
        if not isinstance(params, dict) or set(params) != grid \
                or not all(is_real(v) and v > 0 for v in params.values()):
            raise invalid(where, name, f"the {kind} head's parameters {sorted(grid)} (numbers > 0)",
                          params)
        return params

    params = head_params(field(value, "params", where), head, "field 'params'")
    view = field(value, "view", where, lambda v: isinstance(v, dict), "an object")
    for name, high in (("n_bins", None), ("time_bins", None), ("n_networks", n_specs)):
        field(view, name, f"{where}.view", lambda v: is_int(v, 1, high),
              "an integer >= 1" + (f" and <= {high} (the features)" if high else ""))
    field(view, "layout", f"{where}.view", lambda v: v in LAYOUTS, f"one of {LAYOUTS}")
    # a missing fusion read as "feature" under a "decision" model: other decisions, no error
    field(view, "fusion", f"{where}.view", lambda v: v == fusion, f"{fusion!r}, the params' fusion")

    def pairs(name: str, ok, what: str) -> dict:
        items = field(value, name, where, lambda v: isinstance(v, list) and all(
            isinstance(p, list) and len(p) == 2 and is_real(p[0]) and ok(p[1]) for p in v),
            f"a list of [tau, {what}] pairs")
        return {float(t): v for t, v in items}

    thresholds = {t: float(v) for t, v in pairs("thresholds", is_real, "finite number").items()}
    if sorted(thresholds) != taus:
        raise invalid(where, "the taus of field 'thresholds'", f"the training fractions {taus}",
                      sorted(thresholds))
    per_tau = pairs("per_tau", lambda h: isinstance(h, dict) and h.get("head") in HEADS,
                    f"{{head: one of {HEADS}, ...}}")
    for t, h in per_tau.items():
        if t not in taus:
            raise invalid(where, "the taus of field 'per_tau'", f"among the training fractions "
                          f"{taus}", sorted(per_tau))
        head_params({k: v for k, v in h.items() if k not in ("head", "blend")}, h["head"],
                    f"per_tau {t}")
        blend = h.get("blend")
        if "blend" in h and not (isinstance(blend, list) and len(blend) == 2
                                 and all(is_real(w) for w in blend)):
            raise invalid(where, f"per_tau {t} blend", "two finite weights (chosen head, "
                          "challenger)", h["blend"])
    return HeadChoice(params, view, thresholds, field(value, "inner_f1", where), [], per_tau)


def stimulus_batch(stimuli: Sequence[np.ndarray], config: SNNConfig) -> SpikeBatch:
    """The stimulus itself as a :class:`SpikeBatch` (one "spike" per stimulated (ms, neuron)),
    binned by the NHNF exactly like a network's response: the no-network ablation."""
    counts = np.array([s.shape[0] for s in stimuli], np.int64)
    offsets = np.zeros(len(stimuli) + 1, np.int64)
    offsets[1:] = np.cumsum(counts)
    rows = np.concatenate(stimuli) if stimuli else np.zeros((0, 2), np.int32)
    return SpikeBatch(offsets, rows[:, 0].astype(np.int32), rows[:, 1].astype(np.int32),
                      config.n_exc + config.n_inh, config.t_ms)


def _feature_seed(random_state: int, j: int) -> int:
    return int(np.random.SeedSequence([int(random_state), j]).generate_state(1)[0])


def descriptors_of(spikes: list, t_end: np.ndarray, n_bins: int, axis: str = "neuron",
                   norm: str = "total", time_bins: int = 1) -> np.ndarray:
    """Concatenated NHNF descriptors of the networks' responses (see :meth:`responses`), one
    network's ``time_bins * n_bins`` columns after another."""
    return np.concatenate([nhnf(batch, t_end, n_bins, axis, norm, time_bins) for batch in spikes],
                          axis=1)


def candidate_counts(name: str, values: Sequence[int] | None, default: int) -> list[int]:
    """The candidates of the parameter ``name`` (``None``: ``[default]``) as sorted distinct
    positive integers, else a clear error (2.5 is not read as 2)."""
    if values is None:
        return [default]
    if isinstance(values, (str, bytes)) or not hasattr(values, "__iter__"):
        raise InputError(f"{name} must be a sequence of positive integers (or None), got "
                         f"{values!r}")
    values = list(values)
    if not values or not all(is_int(v, low=1) for v in values):
        raise InputError(f"{name} must be positive integers (or None), got {values!r}")
    return sorted({int(v) for v in values})


def check_events(X, n_channels: int | None, lead_in: int = 0) -> list[np.ndarray]:
    """Validate a list of (frames x channels) events: non-empty (more than ``lead_in`` frames),
    finite, one channel count (``n_channels`` when given); returns them as float64 arrays."""
    if isinstance(X, np.ndarray) and X.ndim == 2:
        raise InputError("X must be a list of (frames x channels) events, got one 2-D array")
    try:
        n = len(X)
    except TypeError:
        raise InputError(f"X must be a list of (frames x channels) arrays, got {type(X).__name__}") from None
    if n == 0:
        raise InputError("X holds no events")
    events = []
    for k, x in enumerate(X):
        try:
            x = np.asarray(x)
            real = not np.iscomplexobj(x)
            x = x.astype(np.float64) if real else x
        except (TypeError, ValueError) as error:  # ragged rows, text
            raise InputError(f"event {k}: expected a (frames x channels) array of numbers, "
                             f"{error}") from None
        if not real:
            raise InputError(f"event {k}: complex values are not supported (expected real numbers)")
        if x.ndim != 2 or x.shape[0] <= lead_in or x.shape[1] == 0:
            raise InputError(f"event {k}: expected a non-empty (frames x channels) array with at "
                             f"least one channel{f' after {lead_in} lead-in frames' if lead_in else ''}"
                             f", got shape {x.shape}")
        if not np.all(np.isfinite(x)):
            raise InputError(f"event {k}: contains NaN or infinite values; preprocess (fill dropouts) first")
        expected = n_channels if n_channels is not None else events[0].shape[1] if events else x.shape[1]
        if x.shape[1] != expected:
            raise InputError(f"event {k}: has {x.shape[1]} channels, expected {expected}")
        events.append(x)
    return events
