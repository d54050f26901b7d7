"""Decision policies: when to fetch, and what (issue: policies, section 2).

Every policy drives ``ornurse/ScrubNurse-v0`` through ``env.step`` with ``act(obs, info)``.
Only :class:`OraclePolicy` reads ``info["oracle"]`` (the ground truth, for the lower bound);
the others see the observation alone: the cue window, the speech recogniser (``obs["heard"]``),
the instruments handed so far and the arm's state.

- :class:`ReactivePolicy`: today's voice-driven robotic nurse. It fetches once the request is
  complete and its spoken name is recognised, ``recognition_latency_s`` (0.5 s) after the
  surgeon finished saying it.
- :class:`ProactivePolicy`: the streaming TTSNet says *when*, the next-instrument HMM says
  *what*. At ``prepare_threshold`` it pre-positions above the tray; at ``threshold`` it fetches
  the HMM's choice. When the recognised name arrives and disagrees, it retargets; a commitment
  that sees no request heard within ``cancel_after_s`` while p(give) has fallen back below
  ``prepare_threshold`` is a false alarm: cancelled and counted as a false start.
  With ``what=None`` it is the "when only" policy (TTSNet timing, pre-positioning only, the
  instrument from the spoken name); with ``turn=None`` the "what only" policy (reactive timing:
  it starts with the HMM's choice the moment the surgeon stops speaking instead of after the
  recognition latency, and retargets when the recognised name disagrees).
  Degraded input: a NaN is a dropout, filled by the preprocessing's last value; when every cue
  channel has been silent for ``sensor_timeout_s`` (a sensor stopped), p(give) is no longer
  trusted and the policy acts on the spoken name only (reactive), until the cues return. An
  instrument kind with none left on the tray is never guessed: the next most likely kind is.
- :class:`OraclePolicy`: knows the request times and instruments and leaves ``lead_s`` before
  each request starts, so it presents by the time the surgeon asks: the lower bound on waiting.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, Sequence

import numpy as np

from controllers.actions import CANCEL, NOOP, PREPARE, fetch
from ttsnet.errors import ConfigError, InputError


class Policy(Protocol):
    name: str

    def reset(self, instruments: Sequence[str], n_channels: int | None = None) -> None: ...

    def act(self, obs: dict, info: dict) -> int: ...


class _Speech:
    """Turns the recogniser's ``heard`` counter into recognised names after a latency.

    Names of requests already served (``served`` of them so far) are stale and dropped: the
    surgeon may finish saying a name after a proactive robot already handed the instrument over.
    """

    def __init__(self, latency_frames: int):
        self.latency = latency_frames
        self.reset()

    def reset(self) -> None:
        self.count = 0
        self.frame = 0
        self.pending: list[tuple[int, int, int]] = []  # (kind id, request number, frame due)

    def update(self, heard: np.ndarray, served: int) -> tuple[int, int]:
        """(kind id whose speech just ended, kind id recognised now), 0 where none."""
        self.frame += 1
        ended = 0
        kind, count = int(heard[0]), int(heard[1])
        if count > self.count:
            self.count = count
            if count > served:
                ended = kind
                self.pending.append((kind, count, self.frame + self.latency))
        self.pending = [p for p in self.pending if p[1] > served]
        recognised = 0
        while self.pending and self.pending[0][2] <= self.frame:
            recognised = self.pending.pop(0)[0]
        return ended, recognised


def pursue(obs: dict, kind: int) -> int:
    """The action that keeps the arm on instrument kind id ``kind`` (1-based; 0 = none).

    Re-issued every frame rather than once, because a fetch is ignored while the tray has none
    of that kind (the last one may still be in the surgeon's hand) and must then be asked again.
    """
    if not kind or obs["target"] == kind or obs["held"] == kind or obs["tray"][kind - 1] == 0:
        return NOOP
    return fetch(kind - 1)


def _check_rate(rate_hz: float, latency_s: float) -> int:
    if not rate_hz > 0:
        raise InputError(f"rate_hz must be > 0, got {rate_hz!r}")
    if not latency_s >= 0:
        raise InputError(f"recognition_latency_s must be >= 0, got {latency_s!r}")
    return int(round(latency_s * rate_hz))


class ReactivePolicy:
    """Fetch the recognised instrument once the request is complete (voice-driven nurse)."""

    name = "reactive"

    def __init__(self, recognition_latency_s: float = 0.5, rate_hz: float = 20.0):
        self.recognition_latency_s = recognition_latency_s
        self._speech = _Speech(_check_rate(rate_hz, recognition_latency_s))

    def reset(self, instruments: Sequence[str], n_channels: int | None = None) -> None:
        self.instruments = list(instruments)
        self._speech.reset()
        self.false_starts = 0
        self._want, self._delivered = 0, 0

    def act(self, obs: dict, info: dict) -> int:
        delivered = int(np.sum(obs["delivered"]))
        if delivered > self._delivered:
            self._delivered, self._want = delivered, 0
        _, recognised = self._speech.update(obs["heard"], delivered)
        self._want = recognised or self._want
        return pursue(obs, self._want)


@dataclass(frozen=True)
class ProactiveConfig:
    """Thresholds and timings of the proactive policy (p(give) in [0, 1], times in s)."""

    threshold: float = 0.6  # p(give) that starts a fetch
    prepare_threshold: float = 0.4  # p(give) that pre-positions above the tray
    confirm_frames: int = 2  # consecutive frames at or above a threshold before acting
    cancel_after_s: float = 6.0  # a commitment older than this with no request heard is cancelled
    recognition_latency_s: float = 0.5  # the speech recogniser's latency
    sensor_timeout_s: float = 1.0  # all cues missing this long: fall back to the spoken name
    rate_hz: float = 20.0

    def __post_init__(self):
        if not 0.0 <= self.prepare_threshold <= self.threshold <= 1.0:
            raise ConfigError("ProactiveConfig: 0 <= prepare_threshold <= threshold <= 1 is required, "
                             f"got {self.prepare_threshold} and {self.threshold}")
        if not isinstance(self.confirm_frames, int) or self.confirm_frames < 1:
            raise ConfigError(f"ProactiveConfig.confirm_frames must be a positive integer, got {self.confirm_frames!r}")
        for name in ("cancel_after_s", "sensor_timeout_s"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"ProactiveConfig.{name} must be > 0, got {getattr(self, name)!r}")
        _check_rate(self.rate_hz, self.recognition_latency_s)


class ProactivePolicy:
    """TTSNet timing and HMM choice (either may be None for the ablations; see the module)."""

    def __init__(self, turn=None, what=None, config: ProactiveConfig = ProactiveConfig(),
                 name: str | None = None):
        if turn is None and what is None:
            raise InputError("ProactivePolicy needs a turn predictor, a next-instrument model or both; "
                             "with neither it is ReactivePolicy")
        self.turn, self.what, self.config = turn, what, config
        self.name = name or ("proactive" if turn is not None and what is not None
                             else "when-only" if turn is not None else "what-only")
        self._speech = _Speech(_check_rate(config.rate_hz, config.recognition_latency_s))
        self._cancel_frames = int(round(config.cancel_after_s * config.rate_hz))
        self._timeout_frames = int(round(config.sensor_timeout_s * config.rate_hz))
        self.p_give = 0.0

    def reset(self, instruments: Sequence[str], n_channels: int | None = None) -> None:
        """Start an episode; a model that does not fit the tray or the cue layout is an error
        now rather than mid-episode."""
        self.instruments = list(instruments)
        if self.what is not None and list(self.what.instruments) != self.instruments:
            raise InputError(f"next-instrument model knows {list(self.what.instruments)}, the tray "
                             f"holds {self.instruments}")
        if self.turn is not None and n_channels is not None and n_channels != self.turn.n_channels:
            raise InputError(f"the turn-taking model reads {self.turn.n_channels} cue channels, the "
                             f"environment gives {n_channels}: another channel layout")
        if self.turn is not None:
            self.turn.reset()
        self._speech.reset()
        self._delivered = 0
        self._target = 0  # kind id committed to (0 none)
        self._committed_at = None  # frame of a p(give)-triggered commitment not yet confirmed
        self._prepared = False
        self._above = {"fetch": 0, "prepare": 0}
        self.p_give = 0.0
        self.false_starts = 0
        self.predicted = ""
        self._silent = 0  # consecutive frames with every cue channel missing
        self.degraded = False

    def _history(self, obs: dict) -> list[str]:
        return [self.instruments[k - 1] for k in np.asarray(obs["last_delivered"]).tolist() if k > 0]

    def _guess(self, obs: dict) -> int:
        p = self.what.probability_vector(self._history(obs))
        p = np.where(np.asarray(obs["tray"]) > 0, p, -1.0)  # never a kind the tray has run out of
        kind = int(np.argmax(p))
        self.predicted = self.instruments[kind]
        return kind + 1

    def _commit(self, obs: dict, kind: int) -> int:
        self._target = kind
        return pursue(obs, kind)

    def act(self, obs: dict, info: dict) -> int:
        c = self.config
        delivered = int(np.sum(obs["delivered"]))
        ended, recognised = self._speech.update(obs["heard"], delivered)
        if delivered > self._delivered:  # a request was served: start afresh for the next one
            self._delivered = delivered
            self._target, self._committed_at, self._prepared = 0, None, False
        if self.turn is not None:
            missing = np.asarray(obs["dropout"][-1], bool)
            self._silent = self._silent + 1 if missing.all() else 0
            self.degraded = self._silent >= self._timeout_frames
            self.p_give = self.turn.step(np.where(missing, np.nan, obs["cues"][-1]))
            trusted = 0.0 if self.degraded else self.p_give
            for key, level in (("fetch", c.threshold), ("prepare", c.prepare_threshold)):
                self._above[key] = self._above[key] + 1 if trusted >= level else 0

        if recognised and recognised != self._target:  # the spoken name settles it
            self._committed_at = None
            return self._commit(obs, recognised)
        if recognised:
            self._committed_at = None  # confirmed
        if self.turn is None:
            if ended and not self._target:  # what only: go the moment the surgeon stops speaking
                return self._commit(obs, self._guess(obs))
            return pursue(obs, self._target)

        if self._committed_at is not None and self._speech.frame - self._committed_at > self._cancel_frames \
                and self._above["prepare"] == 0 and not self._speech.pending:
            self.false_starts += 1
            self._target, self._committed_at, self._prepared = 0, None, False
            return CANCEL
        if not self._target and self._above["fetch"] >= c.confirm_frames:
            self._committed_at = self._speech.frame
            if self.what is not None:
                return self._commit(obs, self._guess(obs))
            if not self._prepared:
                self._prepared = True
                return PREPARE
        if not self._target and not self._prepared and self._above["prepare"] >= c.confirm_frames:
            self._prepared = True
            return PREPARE
        return pursue(obs, self._target)


class OraclePolicy:
    """Leaves ``lead_s`` before each request starts with the requested instrument (lower bound).

    Reads ``info["oracle"]`` (ground truth); for benchmarks only."""

    name = "oracle"

    def __init__(self, lead_s: float = 5.0, rate_hz: float = 20.0):
        if not lead_s >= 0 or not rate_hz > 0:
            raise InputError(f"OraclePolicy: lead_s >= 0 and rate_hz > 0 are required, got {lead_s}, {rate_hz}")
        self.lead_frames = int(round(lead_s * rate_hz))

    def reset(self, instruments: Sequence[str], n_channels: int | None = None) -> None:
        self.instruments = list(instruments)
        self.false_starts = 0

    def act(self, obs: dict, info: dict) -> int:
        oracle = info["oracle"]
        if oracle["requested"] and oracle["frames_to_next_request"] <= self.lead_frames:
            return pursue(obs, self.instruments.index(oracle["requested"]) + 1)
        return NOOP
