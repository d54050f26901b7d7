"""SNN-PNG baseline: polychronous-group sequences of the SNN group compared by LCS
(paper section VI.C.3, eqs. (13)-(15)).

It reuses TTSNet's trained, frozen SNN group (same features, quantisation, neuron mapping and
networks; nothing is retrained) and replaces the NHNF descriptor and classifier by template
matching on the raw firing patterns:

- Polychronous groups (eq. (13)): in one network's firing map (N x T, eq. (7)) the set of
  neurons firing in millisecond t is that millisecond's group P_t. A response is the sequence
  of its non-empty groups in time order; a silent millisecond has no group (an empty set has
  no neurons to compare, and keeping it would let two silences "match").
- Binarised Jaccard index: two groups match iff |P n Q| / |P u Q| >= J, J in {0.1, 0.5, 0.9}
  (0.9 default).
- Similarity of two responses A, B (eq. (14)): the length of their longest common subsequence
  under that match relation, normalised by the longer sequence,
  S(A, B) = LCS(A, B) / max(|A|, |B|), so S lies in [0, 1] and S = 1 iff the two sequences
  match group for group; two responses with no group at all have S = 0 (no evidence).
- Templates: ``n_templates`` = 20 training events per class drawn at random (seeded; all of a
  class's events if it has fewer), simulated on full events.
- Decision (eq. (15)): the mean similarity of a query to each class's templates, averaged over
  the M networks of the group (each network sees one feature; the mean gives every feature the
  same weight, as NHNF concatenation does for TTSNet). The paper writes eq. (15) as an argmin,
  but S is a similarity, so the closer class is the one of *larger* mean similarity: we take
  the argmax (argmin would pick the farther class). A tie goes to keep.

Early prediction uses one of the SNN group's partial-observation modes (``partial_mode``, see
:mod:`ttsnet.model`). The default here is "prefix": the group sequence observed so far, i.e. the
full-event response up to 5 ceil(tau L) ms, which is causal (no spike in the window depends on
later frames) and lets one simulation of an event serve every tau. "continue" (TTSNet's default:
feed the first ceil(tau L) frames, let the network run on for T ms) simulates once per tau;
on one fold of the synthetic corpus (600 STDP presentations) their F1 differed by at most 0.03
at tau = 0.1, 0.3, 0.5, 0.7 and 1.0.
Templates are full events in either mode.

The LCS and the Jaccard test are numba kernels over CSR arrays; queries run in parallel
(``prange``). Two groups can only match if they share a neuron, so the LCS is computed from the
matching pairs alone (Hunt-Szymanski, through an inverted index neuron -> template positions)
rather than by the O(|A| |B|) dynamic programme, which :func:`lcs_length` keeps as the
reference definition; a Jaccard test is skipped when the sizes alone rule a match out
(Jaccard <= min(|P|, |Q|) / max(|P|, |Q|)).
"""

from __future__ import annotations

from dataclasses import dataclass
from numbers import Integral, Real
from typing import Sequence

import numpy as np
from numba import njit, prange
from sklearn.base import BaseEstimator, ClassifierMixin, _fit_context
from sklearn.exceptions import NotFittedError
from sklearn.utils._param_validation import HasMethods, Interval, StrOptions
from sklearn.utils.validation import check_is_fitted

from ttsnet.checks import is_real
from ttsnet.baselines.inputs import check_events
from ttsnet.sklearn_api import encode_labels, event_list_tags, give_labels, positive_score
from ttsnet.encoding import prefix_length
from ttsnet.model import PARTIAL_MODES
from ttsnet.errors import InputError

JACCARD_THRESHOLD = 0.9  # section VI.C.3: J in {0.1, 0.5, 0.9}, 0.9 by default
N_TEMPLATES = 20  # section VI.C.3: templates per class


# --------------------------------------------------------------------------- kernels
@njit(cache=True)
def jaccard_match(a: np.ndarray, a0: int, a1: int, b: np.ndarray, b0: int, b1: int,
                  threshold: float) -> bool:
    """True iff the Jaccard index of the sorted neuron sets ``a[a0:a1]`` and ``b[b0:b1]``
    reaches ``threshold``. Empty sets never match."""
    na, nb = a1 - a0, b1 - b0
    if na == 0 or nb == 0:
        return False
    if min(na, nb) < threshold * max(na, nb):  # even full overlap of the smaller set is too little
        return False
    i, j, inter = a0, b0, 0
    while i < a1 and j < b1:
        if a[i] == b[j]:
            inter += 1
            i += 1
            j += 1
        elif a[i] < b[j]:
            i += 1
        else:
            j += 1
    return inter >= threshold * (na + nb - inter)


@njit(cache=True)
def lcs_length(a_neurons: np.ndarray, a_groups: np.ndarray, b_neurons: np.ndarray,
               b_groups: np.ndarray, threshold: float) -> int:
    """Longest common subsequence of two group sequences under :func:`jaccard_match`.

    A sequence is CSR: group g is ``neurons[groups[g]:groups[g + 1]]`` (sorted); it has
    ``len(groups) - 1`` groups. The textbook two-row dynamic programme, O(|A| |B|) time: the
    reference definition that the sparse kernel behind :func:`similarity_matrix` is tested
    against."""
    n, m = a_groups.shape[0] - 1, b_groups.shape[0] - 1
    prev = np.zeros(m + 1, np.int64)
    cur = np.zeros(m + 1, np.int64)
    for i in range(n):
        for j in range(m):
            if jaccard_match(a_neurons, a_groups[i], a_groups[i + 1],
                             b_neurons, b_groups[j], b_groups[j + 1], threshold):
                cur[j + 1] = prev[j] + 1
            else:
                cur[j + 1] = max(prev[j + 1], cur[j])
        prev, cur = cur, prev
    return prev[m]


@njit(cache=True)
def inverted_index(neurons: np.ndarray, groups: np.ndarray, seqs: np.ndarray,
                   n_neurons: int) -> tuple[np.ndarray, np.ndarray]:
    """Where each neuron fires in each sequence: positions (group index within the sequence,
    ascending) of sequence s and neuron n are ``pos[ptr[s * n_neurons + n]:ptr[s * n_neurons + n + 1]]``."""
    n_seqs = seqs.shape[0] - 1
    ptr = np.zeros(n_seqs * n_neurons + 1, np.int64)
    for s in range(n_seqs):
        for g in range(seqs[s], seqs[s + 1]):
            for k in range(groups[g], groups[g + 1]):
                ptr[s * n_neurons + neurons[k] + 1] += 1
    for i in range(ptr.shape[0] - 1):
        ptr[i + 1] += ptr[i]
    fill = ptr[:-1].copy()
    pos = np.empty(ptr[-1], np.int64)
    for s in range(n_seqs):
        for g in range(seqs[s], seqs[s + 1]):
            for k in range(groups[g], groups[g + 1]):
                slot = s * n_neurons + neurons[k]
                pos[fill[slot]] = g - seqs[s]
                fill[slot] += 1
    return ptr, pos


@njit(cache=True)
def _sparse_lcs(q_neurons, q_groups, g0, g1, t_neurons, t_groups, t_first, t, ptr, pos, n_neurons,
                threshold, stamp, mark, cand, tails):
    """:func:`lcs_length` of query groups ``g0:g1`` against template ``t`` (first group
    ``t_first``) by Hunt-Szymanski: the LCS is the longest chain of matching pairs rising in
    both sequences, i.e. the longest strictly increasing run of template positions when the
    matches of each query group are taken in decreasing position order. Only template groups
    sharing a neuron with the query group can match (J > 0), found through the inverted index,
    so the cost grows with the number of candidate pairs, not |A| |B|. ``mark`` (template
    length) and the running ``stamp`` de-duplicate candidates; returns (LCS, next stamp)."""
    length = 0
    for g in range(g0, g1):
        a0, a1 = q_groups[g], q_groups[g + 1]
        stamp += 1
        n_cand = 0
        for k in range(a0, a1):
            neuron = q_neurons[k]
            if neuron >= n_neurons:  # fires in no template
                continue
            slot = t * n_neurons + neuron
            for p in range(ptr[slot], ptr[slot + 1]):
                j = pos[p]
                if mark[j] != stamp:
                    mark[j] = stamp
                    if jaccard_match(q_neurons, a0, a1, t_neurons, t_groups[t_first + j],
                                     t_groups[t_first + j + 1], threshold):
                        c = n_cand  # insertion sort, decreasing j (a handful of candidates)
                        while c > 0 and cand[c - 1] < j:
                            cand[c] = cand[c - 1]
                            c -= 1
                        cand[c] = j
                        n_cand += 1
        for c in range(n_cand):  # decreasing j: one match per query group at most
            j = cand[c]
            lo, hi = 0, length
            while lo < hi:  # first tail >= j
                mid = (lo + hi) // 2
                if tails[mid] < j:
                    lo = mid + 1
                else:
                    hi = mid
            tails[lo] = j
            if lo == length:
                length += 1
    return length, stamp


@njit(cache=True, parallel=True)
def similarity_matrix_csr(q_neurons, q_groups, q_seqs, t_neurons, t_groups, t_seqs,
                          threshold: float) -> np.ndarray:
    """S(A, B) = LCS / max(|A|, |B|) (eq. (14)) of every query against every template.

    Batches of sequences are nested CSR: sequence s owns groups ``seqs[s]:seqs[s + 1]``, group g
    owns ``neurons[groups[g]:groups[g + 1]]`` (``groups`` holds absolute offsets)."""
    nq, nt = q_seqs.shape[0] - 1, t_seqs.shape[0] - 1
    out = np.zeros((nq, nt))
    if nq == 0 or nt == 0:
        return out
    n_neurons = t_neurons.max() + 1 if t_neurons.shape[0] else 1
    ptr, pos = inverted_index(t_neurons, t_groups, t_seqs, n_neurons)
    longest_template = max(1, np.max(t_seqs[1:] - t_seqs[:-1]))
    for q in prange(nq):
        mark = np.zeros(longest_template, np.int64)
        cand = np.empty(longest_template, np.int64)
        tails = np.empty(longest_template, np.int64)
        stamp = 0
        g0, g1 = q_seqs[q], q_seqs[q + 1]
        for t in range(nt):
            longest = max(g1 - g0, t_seqs[t + 1] - t_seqs[t])
            if longest > 0:
                lcs, stamp = _sparse_lcs(q_neurons, q_groups, g0, g1, t_neurons, t_groups, t_seqs[t], t,
                                         ptr, pos, n_neurons, threshold, stamp, mark, cand, tails)
                out[q, t] = lcs / longest
    return out


# ------------------------------------------------------------------- group sequences
@dataclass(frozen=True)
class GroupSequences:
    """A batch of polychronous-group sequences, nested CSR (see :func:`similarity_matrix_csr`)."""

    neurons: np.ndarray  # (n_spikes,) int32, sorted within each group
    groups: np.ndarray  # (n_groups + 1,) int64 absolute offsets into neurons
    seqs: np.ndarray  # (n_sequences + 1,) int64 offsets into groups

    def __len__(self) -> int:
        return self.seqs.shape[0] - 1

    def lengths(self) -> np.ndarray:
        """Number of groups of each sequence."""
        return np.diff(self.seqs)

    @classmethod
    def from_spikes(cls, offsets: np.ndarray, times: np.ndarray, neurons: np.ndarray,
                    t_end) -> "GroupSequences":
        """Group a CSR spike batch (input i: ``times/neurons[offsets[i]:offsets[i+1]]``, ms)
        by millisecond, keeping the spikes before ``t_end`` (one window length, or one per input)."""
        offsets = np.asarray(offsets, np.int64)
        times, neurons = np.asarray(times, np.int64), np.asarray(neurons, np.int32)
        n_inputs = offsets.shape[0] - 1
        if offsets[0] != 0 or np.any(np.diff(offsets) < 0) or offsets[-1] != times.shape[0] \
                or times.shape != neurons.shape:
            raise InputError("spike batch: offsets must rise from 0 to the number of spikes")
        owner = np.repeat(np.arange(n_inputs), np.diff(offsets))
        end = np.broadcast_to(np.asarray(t_end, np.int64), (n_inputs,))
        keep = times < end[owner]
        owner, times, neurons = owner[keep], times[keep], neurons[keep]
        order = np.lexsort((neurons, times, owner))  # by input, then ms, then neuron
        owner, times, neurons = owner[order], times[order], neurons[order]
        starts = np.ones(times.shape[0], bool)
        starts[1:] = (times[1:] != times[:-1]) | (owner[1:] != owner[:-1])
        first = np.flatnonzero(starts)
        groups = np.append(first, times.shape[0]).astype(np.int64)
        seqs = np.zeros(n_inputs + 1, np.int64)
        seqs[1:] = np.cumsum(np.bincount(owner[first], minlength=n_inputs))
        return cls(neurons, groups, seqs)

    @classmethod
    def from_groups(cls, sequences: Sequence[Sequence[Sequence[int]]]) -> "GroupSequences":
        """Build from explicit groups: ``sequences[s][g]`` is a collection of neuron ids."""
        sets = [np.unique(np.fromiter(g, np.int64)) for seq in sequences for g in seq]
        if any(s.size == 0 for s in sets):
            raise InputError("a polychronous group needs at least one neuron")
        sizes = np.array([s.size for s in sets], np.int64)
        groups = np.zeros(len(sets) + 1, np.int64)
        groups[1:] = np.cumsum(sizes)
        seqs = np.zeros(len(sequences) + 1, np.int64)
        seqs[1:] = np.cumsum([len(seq) for seq in sequences])
        neurons = np.concatenate(sets).astype(np.int32) if sets else np.zeros(0, np.int32)
        return cls(neurons, groups, seqs)


def similarity_matrix(queries: GroupSequences, templates: GroupSequences,
                      threshold: float = 0.9) -> np.ndarray:
    """(len(queries) x len(templates)) similarities, eq. (14), under Jaccard threshold J."""
    threshold = _check_threshold(threshold)
    return similarity_matrix_csr(queries.neurons, queries.groups, queries.seqs,
                                 templates.neurons, templates.groups, templates.seqs, threshold)


def _check_threshold(threshold) -> float:
    if not is_real(threshold) or not 0.0 < threshold <= 1.0:
        raise InputError(f"Jaccard threshold must lie in (0, 1], got {threshold!r}")
    return float(threshold)


# --------------------------------------------------------------------- classifier
class SNNPNGClassifier(ClassifierMixin, BaseEstimator):
    """Template matching of polychronous-group sequences on a fitted TTSNet's SNN group.

    Parameters (section VI.C.3):
        snn_model: a fitted :class:`ttsnet.model.TTSNetClassifier`; its networks are used
            frozen, never refitted (``clone`` of this estimator would clone it unfitted).
        threshold: Jaccard threshold J of a group match (0.9; the paper sweeps 0.1, 0.5, 0.9).
        n_templates: templates per class (20).
        partial_mode: "prefix" (default) or "continue", how a partial event is presented.
        random_state: seed of the template draw.
    """

    _parameter_constraints: dict = {
        "snn_model": [HasMethods(["responses"]), None],
        "threshold": [Interval(Real, 0, 1, closed="right")],
        "n_templates": [Interval(Integral, 1, None, closed="left")],
        "partial_mode": [StrOptions(set(PARTIAL_MODES))],
        "random_state": [Interval(Integral, 0, None, closed="left")],
    }

    def __init__(self, snn_model=None, threshold: float = JACCARD_THRESHOLD, n_templates: int = N_TEMPLATES,
                 partial_mode: str = "prefix", random_state: int = 0):
        self.snn_model = snn_model
        self.threshold = threshold
        self.n_templates = n_templates
        self.partial_mode = partial_mode
        self.random_state = random_state

    def __sklearn_tags__(self):
        return event_list_tags(super().__sklearn_tags__())

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X: Sequence[np.ndarray], y) -> "SNNPNGClassifier":
        """Draw the templates of each class from the (full) training events and record their
        group sequences in every network."""
        if self.snn_model is None:
            raise InputError("snn_model: a fitted TTSNetClassifier is needed (its SNN group is reused)")
        try:
            check_is_fitted(self.snn_model, "networks_")
        except NotFittedError:
            raise NotFittedError(
                "snn_model is not fitted: SNN-PNG reuses a fitted TTSNetClassifier's networks, "
                "and clone() (cross_val_score, GridSearchCV) unfits it; pass "
                "snn_model=sklearn.frozen.FrozenEstimator(fitted_model) to keep it fitted") from None
        X = check_events(X, self.snn_model.n_features_in_)
        self.classes_, y = encode_labels(y, len(X))
        self.n_features_in_ = X[0].shape[1]
        self.template_indices_ = draw_templates(y, self.n_templates, self.random_state)
        self.template_labels_ = y[self.template_indices_]
        self.templates_ = self._sequences([X[i] for i in self.template_indices_], (1.0,))[0]
        return self

    def similarities(self, X: Sequence[np.ndarray], tau: float = 1.0) -> np.ndarray:
        """(n_events x 2): mean similarity (eq. (14)) of each event's first ``tau`` to the
        templates of each class, averaged over the networks."""
        return self.similarities_at(X, (tau,))[0]

    def similarities_at(self, X: Sequence[np.ndarray], taus: Sequence[float]) -> np.ndarray:
        """(n_taus x n_events x 2) :meth:`similarities` for several fractions; in "prefix" mode
        one simulation of each event serves every tau."""
        check_is_fitted(self, "templates_")
        X = check_events(X, self.n_features_in_)
        out = []
        for queries in self._sequences(X, taus):
            per_network = [similarity_matrix(q, t, self.threshold) for q, t in zip(queries, self.templates_)]
            mean = np.mean(per_network, axis=0)  # (n_events x n_templates)
            out.append(np.stack([mean[:, self.template_labels_ == c].mean(axis=1) for c in range(2)], axis=1))
        return np.stack(out)

    def predict(self, X: Sequence[np.ndarray], tau: float = 1.0) -> np.ndarray:
        """The class of larger mean similarity (eq. (15), argmax: S is a similarity)."""
        return self.predict_at_taus(X, (tau,))[0]

    def predict_at_taus(self, X: Sequence[np.ndarray], taus: Sequence[float]) -> np.ndarray:
        """(n_taus x n_events) :meth:`predict` for several fractions; a tie goes to keep."""
        s = self.similarities_at(X, taus)
        return give_labels(self.classes_, s[..., 1] > s[..., 0])

    def decision_function(self, X: Sequence[np.ndarray], tau: float = 1.0) -> np.ndarray:
        """Score of ``classes_[1]`` from the first ``tau`` of each event: mean similarity to
        the give templates minus that to the keep ones, negated when ``classes_[1]`` is keep
        (labels "give" / "keep")."""
        s = self.similarities_at(X, (tau,))[0]
        return positive_score(self.classes_, s[:, 1] - s[:, 0])

    def _sequences(self, X: list[np.ndarray], taus: Sequence[float]) -> list[list[GroupSequences]]:
        """Group sequences per tau and network (a list over taus of a list over networks)."""
        for tau in taus:
            prefix_length(1, tau)  # before float(): it takes "0.5" and fails on None
        taus = [float(t) for t in taus]
        if self.partial_mode == "continue":
            responses = [self.snn_model.responses(X, tau, "continue") for tau in taus]
        else:  # the prefix window of one full simulation; t_end at tau = 1 is 5 L ms
            spikes, t_full = self.snn_model.responses(X, 1.0, "prefix")
            per = self.snn_model.neurons_per_level
            responses = [(spikes, np.array([prefix_length(int(n), tau) * per for n in t_full // per]))
                         for tau in taus]
        return [[GroupSequences.from_spikes(b.offsets, b.times, b.neurons, t_end) for b in spikes]
                for spikes, t_end in responses]


class SNNPNGMethod:
    """The evaluation protocol's view of a fitted :class:`SNNPNGClassifier`: the first call
    scores the held-out events for every tau of the protocol at once (one simulation in
    "prefix" mode) and later calls on the same events list are answered from that. It is
    handed the events with their lead-in, as its TTSNet was trained on them."""

    wants_context = True

    def __init__(self, model: SNNPNGClassifier, taus: Sequence[float]):
        self.model = model
        self.taus = tuple(float(t) for t in taus)
        self._events = None
        self._similarities: dict[float, np.ndarray] = {}

    def _at(self, events: Sequence[np.ndarray], tau: float) -> np.ndarray:
        if events is not self._events:  # holding the list keeps its identity unambiguous
            self._events = events
            self._similarities = dict(zip(self.taus, self.model.similarities_at(events, self.taus)))
        if float(tau) not in self._similarities:
            self._similarities[float(tau)] = self.model.similarities(events, tau)
        return self._similarities[float(tau)]

    def predict_at(self, events: Sequence[np.ndarray], tau: float) -> np.ndarray:
        s = self._at(events, tau)
        return give_labels(self.model.classes_, s[:, 1] > s[:, 0])

    def scores_at(self, events: Sequence[np.ndarray], tau: float) -> np.ndarray:
        """Give score: mean similarity to the give templates minus that to the keep ones."""
        s = self._at(events, tau)
        return s[:, 1] - s[:, 0]


def draw_templates(y: np.ndarray, n_templates: int, seed: int) -> np.ndarray:
    """Indices of ``n_templates`` events of each class (0 and 1) drawn without replacement
    (all of a class's events when it has fewer), sorted within each class; seeded."""
    rng = np.random.default_rng(seed)
    chosen = []
    for c in range(2):
        members = np.flatnonzero(y == c)
        take = min(n_templates, members.size)
        chosen.append(np.sort(rng.choice(members, size=take, replace=False)))
    return np.concatenate(chosen)


def snn_png_method(context) -> SNNPNGMethod:
    """Factory for :data:`ttsnet.evaluate.METHODS`: the fold's shared TTSNet SNN group."""
    data = context.data
    model = SNNPNGClassifier(context.ttsnet(), random_state=context.config.seed).fit(
        data.train_context, data.train_labels)
    return SNNPNGMethod(model, context.config.taus)
