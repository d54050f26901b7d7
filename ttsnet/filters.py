"""The filter bank and chi-square feature selection (paper section VI.B, Table 2).

Each of the M channels is filtered by six 1-D filters, giving M x 6 candidate features
``(channel, filter)``. The filters act along time (frames at 20 Hz) on z-normalised signals.
Two modes (``causal``):

- centred (``causal=False``, the paper's reading): the kernels are centred, so frame t sees
  frames after it; they run offline on whole event segments, edges replicating the first/last
  frame (``mode="nearest"``). A prefix of an event filtered this way has seen the future.
- causal (``causal=True``, issue 11): each kernel is delayed by its radius r (the standard way
  to make a linear-phase FIR filter causal), so output t is the centred response at t - r and
  depends on frames t - 2r .. t only; Canny's non-maximum suppression needs one more frame
  (delay r + 1). Frames before the first are the first frame repeated. Run on the stream
  before events are cut (:data:`LEAD_FRAMES` of lead-in are enough to warm every filter up),
  a prefix sees only its past.

=========  ==================================================================================
identity   ``y = x``
Sobel      first derivative of a [1, 2, 1]-smoothed signal: correlation with [-1, -2, 0, 2, 1]/8
Canny      1-D Canny: derivative of a Gaussian (sigma 1.5 frames), non-maximum suppression along
           time (keep local maxima of ``|g|``), then a threshold ``CANNY_THRESHOLD`` (0.05 per
           frame in z units; hysteresis reduces to one threshold in 1-D since a suppressed 1-D
           gradient has no connected edges); other frames are 0
LoG        second derivative of a Gaussian (sigma 2 frames, radius 6), zero-sum kernel
Gabor 1    even Gabor ``exp(-t^2 / 2 s^2) cos(2 pi f t)``, f = 1 Hz (0.05 cycles/frame), s = 5 frames
Gabor 2    even Gabor, f = 2.5 Hz (0.125 cycles/frame), s = 2.5 frames
=========  ==================================================================================

Both Gabor kernels are made zero-mean (no response to a constant) and unit-L2.

Selection: every candidate is quantised into ``n_levels`` levels (per-feature quantiles of the
training frames); each event becomes the frequency of each level over its frames (non-negative,
sums to 1); sklearn's ``chi2`` scores each level against the turn labels and a feature's score is
the sum over its levels (the Pearson chi-square of the level x label table in event units). The
top m = 10 are kept (paper section VI.B).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import correlate1d
from sklearn.feature_selection import chi2
from ttsnet.checks import is_int
from ttsnet.errors import ConfigError, InputError

FILTERS: tuple[str, ...] = ("identity", "sobel", "canny", "log", "gabor_1", "gabor_2")
FILTER_LABELS: dict[str, str] = {"identity": "identity", "sobel": "Sobel", "canny": "Canny",
                                 "log": "LoG", "gabor_1": "Gabor 1", "gabor_2": "Gabor 2"}
CANNY_SIGMA = 1.5  # frames
CANNY_THRESHOLD = 0.05  # z units per frame
LOG_SIGMA = 2.0  # frames


def _gaussian_t(sigma: float) -> tuple[np.ndarray, np.ndarray]:
    r = int(np.ceil(3 * sigma))
    t = np.arange(-r, r + 1, dtype=float)
    return t, np.exp(-t * t / (2 * sigma * sigma))


def _gabor(freq_cycles_per_frame: float, sigma: float) -> np.ndarray:
    t, g = _gaussian_t(sigma)
    k = g * np.cos(2 * np.pi * freq_cycles_per_frame * t)
    k -= g * (k.sum() / g.sum())  # zero mean, keeping the Gaussian envelope
    return k / np.linalg.norm(k)


def _gaussian_derivative(sigma: float, order: int) -> np.ndarray:
    t, g = _gaussian_t(sigma)
    g /= g.sum()
    if order == 1:
        k = -t / sigma ** 2 * g
        return k / -(k * t).sum()  # unit response to a unit ramp
    k = (t * t / sigma ** 4 - 1 / sigma ** 2) * g
    k -= k.mean()
    return k / (0.5 * (k * t * t).sum())  # unit response to t^2 / 2


KERNELS: dict[str, np.ndarray] = {
    "sobel": np.array([-1.0, -2.0, 0.0, 2.0, 1.0]) / 8.0,
    "log": _gaussian_derivative(LOG_SIGMA, 2),
    "gabor_1": _gabor(0.05, 5.0),
    "gabor_2": _gabor(0.125, 2.5),
}
_CANNY_KERNEL = _gaussian_derivative(CANNY_SIGMA, 1)
# frames of history a causal filter reads (the widest kernel, plus Canny's one-frame look-ahead)
LEAD_FRAMES = max([k.size for k in KERNELS.values()] + [_CANNY_KERNEL.size + 1])


def _check_name(name: str) -> None:
    if name not in FILTERS:
        raise InputError(f"unknown filter {name!r}; expected one of {FILTERS}")


def _check_signal(x, what: str) -> tuple[np.ndarray, bool]:
    a = np.asarray(x)
    if a.dtype.kind not in "fiub" or a.ndim not in (1, 2) or a.shape[0] == 0:
        raise InputError(f"{what}: expected a non-empty numeric (L,) or (L, M) array, got "
                         f"shape {a.shape}, dtype {a.dtype}")
    a = a.astype(np.float64)
    if not np.isfinite(a).all():
        raise InputError(f"{what}: signal contains NaN or inf (preprocess it first)")
    return (a[:, None], True) if a.ndim == 1 else (a, False)


def apply_filter(x: np.ndarray, name: str, causal: bool = False) -> np.ndarray:
    """Filter x ((L,) or (L, M), frames along axis 0) with filter ``name``; same shape.
    ``causal``: the delayed one-sided version (see the module docstring)."""
    _check_name(name)
    a, was_1d = _check_signal(x, f"apply_filter({name!r})")
    if name == "identity":
        out = a.copy()
    elif name == "canny":
        out = _canny(a, causal)
    else:
        out = _correlate(a, KERNELS[name], causal)
    return out[:, 0] if was_1d else out


def _correlate(a: np.ndarray, kernel: np.ndarray, causal: bool) -> np.ndarray:
    if not causal:
        return correlate1d(a, kernel, axis=0, mode="nearest")
    r = kernel.size // 2
    # 2r copies of the first frame in front: centred output r + t reads padded[t .. t + 2r],
    # i.e. frames t - 2r .. t of the signal
    padded = np.concatenate([np.repeat(a[:1], 2 * r, axis=0), a])
    return correlate1d(padded, kernel, axis=0, mode="nearest")[r: r + a.shape[0]]


def _canny(a: np.ndarray, causal: bool) -> np.ndarray:
    g = _correlate(a, _CANNY_KERNEL, causal)
    mag = np.abs(g)
    pad = np.pad(mag, ((1, 1), (0, 0)), mode="edge")
    prev, nxt = pad[:-2], pad[2:]
    peak = (mag > prev) & (mag >= nxt)  # on a two-frame plateau keep the first frame
    out = np.where(peak & (mag >= CANNY_THRESHOLD), g, 0.0)
    if causal:  # frame t's peak test reads frame t + 1: report it one frame later
        out = np.concatenate([np.zeros_like(out[:1]), out[:-1]])
    return out


@dataclass(frozen=True)
class FeatureSpec:
    """One candidate feature: a channel index filtered by one of ``FILTERS``."""

    channel: int
    filter: str

    def __post_init__(self) -> None:
        _check_name(self.filter)
        if not is_int(self.channel, low=0):
            raise ConfigError(f"FeatureSpec.channel must be a non-negative integer, got {self.channel!r}")

    def name(self, channels) -> str:
        """Display name in the paper's Table 2 style, e.g. ``Epoc.gyro_y (LoG)``."""
        if self.channel >= len(channels):
            raise InputError(f"FeatureSpec channel {self.channel} out of range for "
                             f"{len(channels)} channels")
        return f"{channels[self.channel]} ({FILTER_LABELS[self.filter]})"


def _check_segments(segments, labels, channels) -> tuple[list[np.ndarray], np.ndarray]:
    if not isinstance(segments, (list, tuple)) or not segments:
        raise InputError("rank_features: segments must be a non-empty list of (L, M) arrays")
    m = len(channels)
    segs = []
    for i, s in enumerate(segments):
        a, was_1d = _check_signal(s, f"rank_features: segment {i}")
        if was_1d or a.shape[1] != m:
            raise InputError(f"rank_features: segment {i} has shape {np.shape(s)}, expected "
                             f"(L, {m}) for {m} channels")
        segs.append(a)
    y = np.asarray(labels)
    if y.shape != (len(segs),) or y.dtype.kind not in "iub" or (y.size and y.min() < 0):
        raise InputError(f"rank_features: labels must be ({len(segs)},) non-negative integers, got "
                         f"shape {y.shape}, dtype {y.dtype}")
    if np.unique(y).size < 2:
        raise InputError("rank_features: labels need at least two classes")
    return segs, y.astype(np.int64)


def rank_features(segments, labels, channels, *, n_levels: int = 8, causal: bool = False,
                  lead_in: int = 0, prefix_taus=None) -> list[tuple[FeatureSpec, float]]:
    """All M x 6 candidates ranked by chi-square against the labels (highest first).

    ``segments``: list of (L_i x M) preprocessed event segments, each preceded by ``lead_in``
    frames of the stream before the event (filter warm-up, never counted); ``labels``: (n,)
    class index (0 = keep, 1 = give); ``channels``: the M channel names. ``prefix_taus``: rank
    on the first ``ceil(tau L)`` frames of every event for each tau (what an early prediction
    sees; issue 11) instead of the whole events. See the module docstring.
    """
    from ttsnet.encoding import prefix_length  # encoding does not import filters: no cycle

    if not is_int(n_levels, low=2):
        raise InputError(f"rank_features: n_levels must be an integer >= 2, got {n_levels!r}")
    segs, y = _check_segments(segments, labels, channels)
    if any(s.shape[0] <= lead_in for s in segs):
        raise InputError(f"rank_features: every segment needs more than lead_in={lead_in} frames")
    taus = (1.0,) if prefix_taus is None else tuple(float(t) for t in prefix_taus)
    cuts = [(i, lead_in + prefix_length(s.shape[0] - lead_in, tau))
            for tau in taus for i, s in enumerate(segs)]
    y = np.concatenate([y] * len(taus))
    m = len(channels)
    lengths = np.array([end - lead_in for _, end in cuts])
    event = np.repeat(np.arange(len(cuts)), lengths)
    weight = np.repeat(1.0 / lengths, lengths)
    # Every prefix is the start of its event: the N rows of all prefixes are rows of the events'
    # own frames (``base``, each event's longest prefix), ``row`` says which, ``count`` how often.
    longest = np.zeros(len(segs), dtype=np.int64)
    for i, end in cuts:
        longest[i] = max(longest[i], end - lead_in)
    offset = np.concatenate([[0], np.cumsum(longest)[:-1]])
    cut_event = np.array([i for i, _ in cuts])
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    row = np.arange(lengths.sum()) + np.repeat(offset[cut_event] - starts, lengths)
    count = np.bincount(row, minlength=int(longest.sum()))
    probs = np.linspace(0, 1, n_levels + 1)[1:-1]
    scores = np.zeros((m, len(FILTERS)))
    for k, name in enumerate(FILTERS):
        filtered = [apply_filter(s, name, causal) for s in segs]
        base = np.concatenate([f[lead_in:lead_in + n] for f, n in zip(filtered, longest)])  # (N0, M)
        qs = _repeated_quantiles(base, count, probs)  # (Q-1, M), as np.quantile of all N rows
        level = np.stack([np.searchsorted(qs[:, j], base[:, j], side="right")
                          for j in range(m)], axis=1)[row]  # (N, M) in 0..Q-1
        flat = (event[:, None] * m + np.arange(m)[None, :]) * n_levels + level
        hist = np.bincount(flat.ravel(), weights=np.repeat(weight, m),
                           minlength=len(cuts) * m * n_levels).reshape(len(cuts), m * n_levels)
        with np.errstate(divide="ignore", invalid="ignore"):
            c2, _ = chi2(hist, y)
        scores[:, k] = np.nan_to_num(c2, nan=0.0).reshape(m, n_levels).sum(axis=1)
    order = sorted(((c, k) for c in range(m) for k in range(len(FILTERS))),
                   key=lambda ck: (-scores[ck], ck))
    return [(FeatureSpec(c, FILTERS[k]), float(scores[c, k])) for c, k in order]


def _repeated_quantiles(x: np.ndarray, count: np.ndarray, probs: np.ndarray) -> np.ndarray:
    """``np.quantile(np.repeat(x, count, axis=0), probs, axis=0)`` (its default linear method,
    the same floating-point steps) without building the repeated array: (len(probs), M)."""
    n = int(count.sum())
    order = np.argsort(x, axis=0)  # ties hold equal values: their order does not matter
    sorted_x = np.take_along_axis(x, order, axis=0)
    cum = np.cumsum(count[order], axis=0)  # (N0, M): repeated rows up to each sorted value
    virtual = probs * (n - 1)
    previous = np.floor(virtual)
    nxt = np.minimum(previous + 1, n - 1)
    gamma = (virtual - previous)[:, None]
    out = np.empty((probs.size, x.shape[1]))
    for j in range(x.shape[1]):
        a = sorted_x[np.searchsorted(cum[:, j], previous, side="right"), j]
        b = sorted_x[np.searchsorted(cum[:, j], nxt, side="right"), j]
        out[:, j] = _lerp(a, b, gamma[:, 0])
    return out


def _lerp(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    # numpy's own interpolation in quantile (numpy.lib._function_base_impl._lerp)
    diff = b - a
    out = np.asarray(a + diff * t)
    np.subtract(b, diff * (1 - t), out=out, where=t >= 0.5)
    out[a == b] = a[a == b]
    return out


def select_features(segments, labels, channels, m: int = 10, *, n_levels: int = 8,
                    one_per_channel: bool = False, **ranking) -> list[FeatureSpec]:
    """The top ``m`` (channel, filter) features by chi-square (paper VI.B: m = 10).

    ``one_per_channel``: keep only each channel's best filter (issue 11: the six filters of one
    channel are strongly correlated, so the top m would otherwise crowd onto few channels).
    ``ranking``: passed to :func:`rank_features` (``causal``, ``lead_in``, ``prefix_taus``)."""
    if not is_int(m, low=1):
        raise InputError(f"select_features: m must be a positive integer, got {m!r}")
    ranked = rank_features(segments, labels, channels, n_levels=n_levels, **ranking)
    if one_per_channel:
        seen: set[int] = set()
        ranked = [(spec, v) for spec, v in ranked
                  if spec.channel not in seen and not seen.add(spec.channel)]
    return [spec for spec, _ in ranked[:m]]


def feature_table(ranked: list[tuple[FeatureSpec, float]], channels, m: int | None = 10) -> str:
    """The selected features as text in the form of the paper's Table 2 (rank, feature, chi2)."""
    rows = ranked if m is None else ranked[:m]
    names = [spec.name(channels) for spec, _ in rows]
    width = max([len("Feature")] + [len(n) for n in names])
    lines = [f"{'Rank':>4}  {'Feature':<{width}}  {'Chi2':>10}"]
    lines += [f"{i:>4}  {n:<{width}}  {v:>10.2f}" for i, (n, (_, v)) in enumerate(zip(names, rows), 1)]
    return "\n".join(lines)


def extract(segment: np.ndarray, specs: list[FeatureSpec], causal: bool = False) -> np.ndarray:
    """Apply the selected features to one (L x M) segment: (L x len(specs)), in specs order."""
    a, was_1d = _check_signal(segment, "extract")
    if was_1d:
        raise InputError(f"extract: segment must be (L, M), got shape {np.shape(segment)}")
    if not specs:
        raise InputError("extract: no features given")
    out = np.empty((a.shape[0], len(specs)))
    for name in {s.filter for s in specs}:
        idx = [i for i, s in enumerate(specs) if s.filter == name]
        cols = [specs[i].channel for i in idx]
        if max(cols) >= a.shape[1]:
            raise InputError(f"extract: channel {max(cols)} out of range for {a.shape[1]} channels")
        out[:, idx] = apply_filter(a[:, cols], name, causal)
    return out
