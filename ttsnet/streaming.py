"""Streaming turn-taking prediction: one cue frame in, p(give) out (issue: policies, section 1).

The offline TTSNet classifies whole events. A robot sees a stream instead, so the streaming
predictor keeps the latest ``window`` preprocessed frames and classifies that window every
frame. Its TTSNet is trained for this use: training examples are windows that *end inside* an
event, labelled by that event (windows ending inside give events against windows ending inside
keep events), sampled every ``stride`` frames. A window ending early in a request therefore
looks like what the robot sees then: mostly the operating period before it and the first
implicit cues.

Preprocessing is the same fill -> EWMA -> z-score pipeline as offline, fitted on the training
subjects and run causally (:class:`ttsnet.preprocess.CausalPreprocessor`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from sklearn.utils.validation import check_is_fitted

from ttsnet.checks import is_int
from ttsnet.corpus import Corpus, Event
from ttsnet.model import PAPER_PARAMS, TTSNetClassifier
from ttsnet.preprocess import CausalPreprocessor, make_preprocessor
from ttsnet.errors import ConfigError, InputError
from ttsnet.window_scorer import WindowScorer


@dataclass(frozen=True)
class StreamingConfig:
    """Window and sampling of the streaming predictor (frames at the corpus rate)."""

    # 40 frames (2 s at 20 Hz): events are shorter than 2 s (section VI.A), so a window ending
    # inside a request also holds the run-up to it, where the implicit cues start. A pilot on one
    # held-out surgeon (S02) gave a window AUC of 0.70 against 0.58 for 1 s windows.
    window: int = 40
    stride: int = 2  # one training window every `stride` frames of each event
    max_windows: int = 1500  # per class, drawn at random (seeded) when there are more
    seed: int = 0

    def __post_init__(self):
        for name in ("window", "stride", "max_windows"):
            value = getattr(self, name)
            if not is_int(value, low=1):
                raise ConfigError(f"StreamingConfig.{name} must be a positive integer, got {value!r}")
        if not is_int(self.seed, low=0):
            raise ConfigError(f"StreamingConfig.seed must be an integer >= 0, got {self.seed!r}")


def window_dataset(recordings: dict[tuple[str, int], np.ndarray], events: Sequence[Event],
                   config: StreamingConfig) -> tuple[list[np.ndarray], np.ndarray]:
    """Windows ending inside each event (every ``stride`` frames), labelled 1 for give."""
    windows, labels = [], []
    for event in events:
        signals = recordings[(event.subject, event.trial)]
        for end in range(event.start + 1, event.end + 1, config.stride):
            windows.append(signals[max(0, end - config.window):end])
            labels.append(1 if event.label == "give" else 0)
    return windows, np.array(labels, dtype=np.int64)


class StreamingPredictor:
    """p(give) per frame from a sliding window over a causally preprocessed stream."""

    def __init__(self, model: TTSNetClassifier, preprocessor: CausalPreprocessor,
                 config: StreamingConfig = StreamingConfig(),
                 channels: Sequence[str] | None = None):
        check_is_fitted(model, "classifier_")  # before any fitted attribute is read
        self.model = model
        self.preprocessor = preprocessor
        self.config = config
        self.n_channels = preprocessor.n_features
        if model.n_features_in_ != self.n_channels:
            raise InputError(f"model expects {model.n_features_in_} channels, the preprocessor "
                             f"{self.n_channels}: they come from different channel layouts")
        # the names of the channels it was trained on, in order (None: not known)
        self.channels = None if channels is None else tuple(str(c) for c in channels)
        if self.channels is not None and len(self.channels) != self.n_channels:
            raise InputError(f"channels names {len(self.channels)} channels, the model reads "
                             f"{self.n_channels}")
        self.scorer = WindowScorer(model)  # p(give) of one window, as predict_proba gives it
        self._buffer = np.zeros((config.window, self.n_channels))
        self.reset()

    @classmethod
    def fit(cls, corpus: Corpus, subjects: Sequence[str], config: StreamingConfig = StreamingConfig(),
            **model_params) -> "StreamingPredictor":
        """Train on the recordings and events of ``subjects`` only.

        The window model is TTSNet in :data:`ttsnet.model.PAPER_PARAMS` (full-window training,
        Platt probabilities: the stream needs p(give) every frame), overridden by
        ``model_params``. A window ends at the current frame, so even centred filters see no
        frame after "now"."""
        if isinstance(subjects, str):
            raise InputError(f"subjects must be a list of subject ids, got the string "
                             f"{subjects!r} (for one subject: [{subjects!r}])")
        subjects = set(subjects)
        unknown = sorted(subjects - {k[0] for k in corpus.recordings})
        if unknown:
            raise InputError(f"subjects {unknown} have no recordings in the corpus (it has "
                             f"{sorted({k[0] for k in corpus.recordings})})")
        keys = sorted(k for k in corpus.recordings if k[0] in subjects)
        if not keys:
            raise InputError(f"no recordings for subjects {sorted(subjects)}")
        pipeline = make_preprocessor().fit([corpus.recordings[k].signals for k in keys])
        recordings = {k: pipeline.transform(corpus.recordings[k].signals) for k in keys}
        events = [e for e in corpus.events if e.subject in subjects]
        windows, labels = window_dataset(recordings, events, config)
        rng = np.random.default_rng(config.seed)
        keep = np.concatenate([rng.permutation(np.flatnonzero(labels == c))[: config.max_windows]
                               for c in (0, 1)])
        keep.sort()
        model = TTSNetClassifier(**{**PAPER_PARAMS, **model_params}).fit(
            [windows[i] for i in keep], labels[keep])
        return cls(model, CausalPreprocessor(pipeline), config, corpus.channels)

    def reset(self) -> None:
        """Start a new stream (a new recording)."""
        self.preprocessor.reset()
        self._filled = 0

    def observe(self, frame: np.ndarray) -> None:
        """Consume one raw (M,) frame (NaN = dropout): preprocess it and slide the window,
        without scoring (microseconds; the causal preprocessing must see every frame)."""
        x = self.preprocessor.step(frame)
        if self._filled < self.config.window:
            self._buffer[self._filled] = x
            self._filled += 1
        else:
            self._buffer[:-1] = self._buffer[1:]
            self._buffer[-1] = x

    def probability(self) -> float:
        """p(give) for the window ending at the last observed frame (0 before any frame):
        ``model.predict_proba([self.window()])``'s give column, computed by :attr:`scorer`."""
        return self.scorer(self._buffer[: self._filled]) if self._filled else 0.0

    def step(self, frame: np.ndarray) -> float:
        """``observe(frame)`` then ``probability()``: p(give) for the window ending now."""
        self.observe(frame)
        return self.probability()

    def window(self) -> np.ndarray:
        """A copy of the preprocessed window ending at the last frame (frames x channels; up
        to ``config.window`` frames, empty before the first frame)."""
        return self._buffer[: self._filled].copy()

    def run(self, signals: np.ndarray) -> np.ndarray:
        """p(give) for every frame of one recording, streamed from its start."""
        signals = np.asarray(signals, dtype=np.float64)
        if signals.ndim != 2 or signals.shape[1] != self.n_channels:
            raise InputError(f"signals must be (frames x {self.n_channels}), got shape {signals.shape}")
        self.reset()
        return np.array([self.step(frame) for frame in signals])


def detection_metrics(probabilities: dict[tuple[str, int], np.ndarray], events: Sequence[Event],
                      thresholds: Sequence[float], rate_hz: float) -> list[dict]:
    """Per threshold: lead time of the first detection before each request ends, misses, and
    false alarms per minute of operating (keep) time.

    A request counts as detected at threshold h when p(give) >= h at some frame inside it; its
    lead time is (end - first such frame) / rate in seconds. A false alarm is an onset
    (p crossing h from below) at a frame inside a keep event. Onsets are not monotonic in h: at a
    low threshold p stays above it for long runs, which count once. ``keep_time_above`` (the
    fraction of keep frames with p >= h) is the monotonic companion.
    """
    give = [e for e in events if e.label == "give"]
    keep = [e for e in events if e.label == "keep"]
    keep_frames = sum(e.length for e in keep)
    keep_minutes = keep_frames / rate_hz / 60.0
    out = []
    for h in thresholds:
        leads, missed = [], 0
        for e in give:
            hits = np.flatnonzero(probabilities[(e.subject, e.trial)][e.start:e.end] >= h)
            if hits.size:
                leads.append((e.length - hits[0]) / rate_hz)
            else:
                missed += 1
        alarms = above_frames = 0
        for e in keep:
            p = probabilities[(e.subject, e.trial)]
            above = p[max(e.start - 1, 0):e.end] >= h
            alarms += int(np.count_nonzero(above[1:] & ~above[:-1])) + int(e.start == 0 and above[0])
            above_frames += int(np.count_nonzero(p[e.start:e.end] >= h))
        out.append({
            "threshold": float(h),
            "lead_s_mean": float(np.mean(leads)) if leads else None,
            "lead_s_median": float(np.median(leads)) if leads else None,
            "missed": missed,
            "requests": len(give),
            "false_alarms_per_min": alarms / keep_minutes if keep_minutes else 0.0,
            "keep_time_above": above_frames / keep_frames if keep_frames else 0.0,
        })
    return out
