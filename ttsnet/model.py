"""TTSNet as a scikit-learn classifier (paper section V, Fig. 4).

``fit(X, y)`` takes a list of preprocessed events, each an (L_k frames x M channels) float
array, and turn labels (1 = give, 0 = keep). Inside:

1. the filter bank and chi-square ranking choose the ``n_features`` best (channel, filter)
   pairs (:mod:`ttsnet.filters`);
2. each selected feature is quantised onto V levels (:mod:`ttsnet.quantize`) and mapped onto
   the excitatory neurons of its own network (:mod:`ttsnet.encoding`);
3. each network of the SNN group learns with STDP from the training events of both classes
   presented in random repeated order (:mod:`ttsnet.snn`);
4. the frozen networks' responses are reduced to NHNF descriptors (:mod:`ttsnet.nhnf`),
   concatenated, standardised and fed to a grid-searched base classifier
   (:mod:`ttsnet.classifiers`).

Early prediction from the first fraction ``tau`` of an event has two modes:

- ``"continue"`` (default): only the first ``ceil(tau L)`` frames are fed in and the network
  keeps running, input-free, for the rest of the T ms window; the descriptor spans [0, T).
- ``"prefix"``: the full event is simulated and the descriptor is taken over the prefix
  window [0, 5 ceil(tau L)) ms only, each bin normalised by the window's spike count.
  The network is causal, so no spike in that window depends on frames after the prefix.
"""

from __future__ import annotations

import json
from numbers import Integral
from pathlib import Path
from typing import Sequence

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin, _fit_context
from sklearn.preprocessing import StandardScaler
from sklearn.utils._param_validation import Interval, StrOptions
from sklearn.utils.validation import check_is_fitted

from ttsnet import filters
from ttsnet.classifiers import CLASSIFIERS, best_params, fit_classifier
from ttsnet.encoding import encode, frames_that_fit, level_neurons, prefix_length
from ttsnet.estimator_tags import event_list_tags
from ttsnet.nhnf import AXES, nhnf
from ttsnet.quantize import PercentileQuantizer
from ttsnet.report import jsonable
from ttsnet.snn import SNNConfig, SpikingNetwork
from ttsnet.errors import InputError

PARTIAL_MODES = ("continue", "prefix")
_FORMAT_VERSION = 1


class TTSNetClassifier(ClassifierMixin, BaseEstimator):
    """Early turn-taking classifier built on an SNN group.

    Parameters (paper defaults, section V):
        n_features: networks in the SNN group, one per selected feature (m = 10, section VI.B).
        n_levels: quantisation levels V (40, section V.A).
        neurons_per_level: excitatory neurons stimulated per level (5, section V.A).
        n_bins: NHNF histogram bins B (eq. (8); swept in the experiments).
        nhnf_axis: the firing-map axis the NHNF bins, "neuron" or "time" (:mod:`ttsnet.nhnf`).
        classifier: base classifier name, one of :data:`ttsnet.classifiers.CLASSIFIERS`.
        kernels: (excitatory, inhibitory) Izhikevich kernels (Table 1), default ("RS", "FS").
        n_presentations: STDP training presentations per network (3600 x 250 ms, section V.B.1).
        t_ms: simulation window per input in ms (250).
        partial_mode: "continue" or "prefix" (see the module docstring).
        train_taus: if given, partial events at these fractions are added to the training set
            (the paper trains on full events only, the default ``None``).
        feature_specs: fixed features to use instead of the chi-square selection.
        cv: folds of the base classifier's grid search, on the training data only.
        random_state: seed for every random choice (networks, mapping, presentation order).
        n_jobs: joblib workers of the grid search.
    """

    _parameter_constraints: dict = {
        "n_features": [Interval(Integral, 1, None, closed="left")],
        "n_levels": [Interval(Integral, 2, None, closed="left")],
        "neurons_per_level": [Interval(Integral, 1, None, closed="left")],
        "n_bins": [Interval(Integral, 1, None, closed="left")],
        "nhnf_axis": [StrOptions(set(AXES))],
        "classifier": [StrOptions(set(CLASSIFIERS))],
        "kernels": [tuple, list],
        "n_presentations": [Interval(Integral, 1, None, closed="left")],
        "t_ms": [Interval(Integral, 1, None, closed="left")],
        "partial_mode": [StrOptions(set(PARTIAL_MODES))],
        "train_taus": ["array-like", None],
        "feature_specs": [list, tuple, None],
        "cv": [Interval(Integral, 2, None, closed="left")],
        "random_state": [Interval(Integral, 0, None, closed="left")],
        "n_jobs": [Integral, None],
    }

    def __init__(self, n_features: int = 10, n_levels: int = 40, neurons_per_level: int = 5,
                 n_bins: int = 10, nhnf_axis: str = "neuron", classifier: str = "svm", kernels: tuple[str, str] = ("RS", "FS"),
                 n_presentations: int = 3600, t_ms: int = 250, partial_mode: str = "continue",
                 train_taus: Sequence[float] | None = None,
                 feature_specs: Sequence[filters.FeatureSpec] | None = None, cv: int = 5,
                 random_state: int = 0, n_jobs: int = 1):
        self.n_features = n_features
        self.n_levels = n_levels
        self.neurons_per_level = neurons_per_level
        self.n_bins = n_bins
        self.nhnf_axis = nhnf_axis
        self.classifier = classifier
        self.kernels = kernels
        self.n_presentations = n_presentations
        self.t_ms = t_ms
        self.partial_mode = partial_mode
        self.train_taus = train_taus
        self.feature_specs = feature_specs
        self.cv = cv
        self.random_state = random_state
        self.n_jobs = n_jobs

    # ------------------------------------------------------------------ fitting
    def __sklearn_tags__(self):
        return event_list_tags(super().__sklearn_tags__())

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X: Sequence[np.ndarray], y) -> "TTSNetClassifier":
        """Select features, train the SNN group with STDP, fit the base classifier."""
        for tau in self.train_taus if self.train_taus is not None else ():
            prefix_length(1, float(tau))
        X = check_events(X, None)
        y = self._encode_labels(y, len(X))
        self.n_features_in_ = X[0].shape[1]
        if self.feature_specs is None:
            channels = [f"channel {i}" for i in range(self.n_features_in_)]  # names only label specs
            self.feature_specs_ = filters.select_features(X, y, channels, m=int(self.n_features))
        else:
            self.feature_specs_ = list(self.feature_specs)
            for spec in self.feature_specs_:
                if not 0 <= spec.channel < self.n_features_in_:
                    raise InputError(f"feature spec {spec} names channel {spec.channel}, "
                                     f"events have {self.n_features_in_} channels")
        features = [filters.extract(x, self.feature_specs_) for x in X]
        self.quantizer_ = PercentileQuantizer(self.n_levels).fit(features)
        levels = self.quantizer_.transform(features)

        config = SNNConfig(kernels=tuple(self.kernels), t_ms=self.t_ms,
                           n_presentations=self.n_presentations)
        self.networks_ = []
        self.groups_ = []
        self.training_logs_ = []
        for j in range(len(self.feature_specs_)):
            seed = _feature_seed(self.random_state, j)
            net = SpikingNetwork.build(config, seed=seed)
            groups = level_neurons(self.n_levels, self.neurons_per_level, net.n_exc, seed)
            stimuli = [encode(lv[:, j], groups, self.t_ms) for lv in levels]
            self.training_logs_.append(net.train(stimuli, seed=seed))
            self.networks_.append(net)
            self.groups_.append(groups)

        descriptors, labels = [descriptors_of(*self._simulate(levels), self.n_bins, self.nhnf_axis)], [y]
        for tau in self.train_taus or ():
            descriptors.append(self._descriptors(X, float(tau), self.partial_mode))
            labels.append(y)
        self._fit_head(np.concatenate(descriptors), np.concatenate(labels))
        return self

    def _fit_head(self, descriptors: np.ndarray, labels: np.ndarray) -> None:
        self.train_descriptors_ = descriptors
        self.train_labels_ = labels
        self.scaler_ = StandardScaler().fit(descriptors)
        z = self.scaler_.transform(descriptors)
        self.classifier_params_ = best_params(self.classifier, z, labels, self.random_state,
                                              cv=self.cv, n_jobs=self.n_jobs)
        self.classifier_ = fit_classifier(self.classifier, self.classifier_params_, z, labels,
                                          self.random_state)

    # --------------------------------------------------------------- prediction
    def responses(self, X: Sequence[np.ndarray], tau: float = 1.0,
                  mode: str | None = None) -> tuple[list, np.ndarray]:
        """Spikes of every network for the first ``tau`` of each event, and each event's
        descriptor window in ms: ``(one SpikeBatch per network, t_end (n_events,))``."""
        check_is_fitted(self, "networks_")
        X = check_events(X, self.n_features_in_)
        mode = self.partial_mode if mode is None else mode
        if mode not in PARTIAL_MODES:
            raise InputError(f"mode must be one of {PARTIAL_MODES}, got {mode!r}")
        prefix_length(1, tau)  # validates tau
        return self._responses(X, tau, mode)

    def _responses(self, X: list[np.ndarray], tau: float, mode: str) -> tuple[list, np.ndarray]:
        if mode == "continue":
            # the input is the first tau of the event: nothing after it reaches the filters
            X = [x[: prefix_length(x.shape[0], tau)] for x in X]
        levels = self.quantizer_.transform([filters.extract(x, self.feature_specs_) for x in X])
        if mode == "continue":
            return self._simulate(levels)
        observed = np.array([prefix_length(min(x.shape[0], self._max_frames), tau) for x in X])
        spikes, _ = self._simulate(levels)
        return spikes, observed * self.neurons_per_level

    def _descriptors(self, X: list[np.ndarray], tau: float, mode: str) -> np.ndarray:
        return descriptors_of(*self._responses(X, tau, mode), self.n_bins, self.nhnf_axis)

    def descriptors(self, X: Sequence[np.ndarray], tau: float = 1.0, mode: str | None = None,
                    n_bins: int | None = None) -> np.ndarray:
        """NHNF descriptors (n_events x n_features * n_bins) of the first ``tau`` of each event."""
        spikes, t_end = self.responses(X, tau, mode)
        return descriptors_of(spikes, t_end, self.n_bins if n_bins is None else n_bins, self.nhnf_axis)

    def predict_proba(self, X: Sequence[np.ndarray], tau: float = 1.0,
                      mode: str | None = None) -> np.ndarray:
        """(n_events x 2) probabilities of keep and give from the first ``tau`` of each event."""
        z = self.scaler_.transform(self.descriptors(X, tau, mode))
        return self.classifier_.predict_proba(z)

    def predict(self, X: Sequence[np.ndarray], tau: float = 1.0, mode: str | None = None) -> np.ndarray:
        """Predicted labels (in the encoding of ``y`` given to ``fit``)."""
        proba = self.predict_proba(X, tau, mode)
        return self.classes_[np.argmax(proba, axis=1)]

    @property
    def _max_frames(self) -> int:
        return frames_that_fit(self.t_ms, self.neurons_per_level)

    def _simulate(self, levels: list[np.ndarray]) -> tuple[list, np.ndarray]:
        """Each network's response to its feature's level sequences, over the full T window."""
        spikes = []
        for j, (net, groups) in enumerate(zip(self.networks_, self.groups_)):
            spikes.append(net.simulate([encode(lv[:, j], groups, self.t_ms) for lv in levels]))
        return spikes, np.full(len(levels), self.t_ms)

    # ------------------------------------------------------------------ helpers
    def _encode_labels(self, y, n: int) -> np.ndarray:
        y = np.asarray(y)
        if y.shape != (n,):
            raise InputError(f"y must hold one label per event ({n}), got shape {y.shape}")
        self.classes_, encoded = np.unique(y, return_inverse=True)
        if self.classes_.size != 2:
            raise InputError(f"training needs exactly two classes (keep and give), got {self.classes_.tolist()}")
        return encoded.astype(np.int64)

    # -------------------------------------------------------------- persistence
    def save(self, directory: str | Path) -> None:
        """Write the fitted model as JSON + .npz files (no pickle) into ``directory``."""
        check_is_fitted(self, "networks_")
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        params = self.get_params()
        params["kernels"] = list(self.kernels)
        params["train_taus"] = None if self.train_taus is None else [float(t) for t in self.train_taus]
        params["feature_specs"] = None if self.feature_specs is None else [
            [s.channel, s.filter] for s in self.feature_specs]
        meta = {
            "format_version": _FORMAT_VERSION,
            "params": params,
            "n_features_in": int(self.n_features_in_),
            "classes": self.classes_.tolist(),
            "feature_specs": [[s.channel, s.filter] for s in self.feature_specs_],
            "classifier_params": jsonable(self.classifier_params_),
        }
        (directory / "model.json").write_text(json.dumps(meta, indent=2))
        np.savez(directory / "head.npz", low=self.quantizer_.low_, high=self.quantizer_.high_,
                 groups=np.stack(self.groups_), descriptors=self.train_descriptors_,
                 labels=self.train_labels_)
        for j, net in enumerate(self.networks_):
            net.save(directory / f"network_{j:02d}.npz")

    @classmethod
    def load(cls, directory: str | Path) -> "TTSNetClassifier":
        """Read a model written by :meth:`save`; its predictions equal the saved model's.

        The base classifier is refitted on the stored training descriptors with the stored
        parameters and seed, which reproduces it exactly without serialising estimator objects.
        """
        directory = Path(directory)
        meta_path = directory / "model.json"
        if not meta_path.is_file():
            raise InputError(f"{meta_path}: missing; not a saved TTSNet model directory")
        meta = json.loads(meta_path.read_text())
        if meta.get("format_version") != _FORMAT_VERSION:
            raise InputError(f"{meta_path}: format_version {meta.get('format_version')!r}, "
                             f"expected {_FORMAT_VERSION}")
        params = dict(meta["params"])
        params["kernels"] = tuple(params["kernels"])
        if params["feature_specs"] is not None:
            params["feature_specs"] = [filters.FeatureSpec(c, f) for c, f in params["feature_specs"]]
        model = cls(**params)
        model.n_features_in_ = int(meta["n_features_in"])
        model.classes_ = np.asarray(meta["classes"])
        model.feature_specs_ = [filters.FeatureSpec(c, f) for c, f in meta["feature_specs"]]
        with np.load(directory / "head.npz") as head:
            model.quantizer_ = PercentileQuantizer(model.n_levels)
            model.quantizer_.low_, model.quantizer_.high_ = head["low"], head["high"]
            model.quantizer_.n_features_in_ = head["low"].shape[0]
            model.groups_ = list(head["groups"])
            descriptors, labels = head["descriptors"], head["labels"]
        model.networks_ = [SpikingNetwork.load(directory / f"network_{j:02d}.npz")
                           for j in range(len(model.feature_specs_))]
        model.training_logs_ = []
        model.train_descriptors_, model.train_labels_ = descriptors, labels
        model.scaler_ = StandardScaler().fit(descriptors)
        model.classifier_params_ = meta["classifier_params"]
        model.classifier_ = fit_classifier(model.classifier, model.classifier_params_,
                                           model.scaler_.transform(descriptors), labels,
                                           model.random_state)
        return model


def _feature_seed(random_state: int, j: int) -> int:
    return int(np.random.SeedSequence([int(random_state), j]).generate_state(1)[0])


def descriptors_of(spikes: list, t_end: np.ndarray, n_bins: int, axis: str = "neuron") -> np.ndarray:
    """Concatenated NHNF descriptors of the networks' responses (see :meth:`responses`)."""
    return np.concatenate([nhnf(batch, t_end, n_bins, axis) for batch in spikes], axis=1)


def check_events(X, n_channels: int | None) -> list[np.ndarray]:
    """Validate a list of (frames x channels) events: non-empty, finite, one channel count
    (``n_channels`` when given); returns them as float64 arrays."""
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
        x = np.asarray(x, dtype=np.float64)
        if x.ndim != 2 or x.shape[0] == 0:
            raise InputError(f"event {k}: expected a non-empty (frames x channels) array, got shape {x.shape}")
        if not np.all(np.isfinite(x)):
            raise InputError(f"event {k}: contains NaN or infinite values; preprocess (fill dropouts) first")
        expected = n_channels if n_channels is not None else events[0].shape[1] if events else x.shape[1]
        if x.shape[1] != expected:
            raise InputError(f"event {k}: has {x.shape[1]} channels, expected {expected}")
        events.append(x)
    return events
