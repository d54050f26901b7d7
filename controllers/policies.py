"""Decision policies: when to fetch, what, and when to hand it over (issue 13, items 1(b) and 4).

Every policy drives ``ornurse/ScrubNurse-v0`` through ``env.step`` with ``act(obs, info)``.
Only :class:`OraclePolicy` reads ``info["oracle"]`` (the ground truth, for the lower bound); the
others see the observation (the cue window, the recognised names ``obs["heard"]``, the open hand
held out ``obs["hand_out"]``, the instruments handed so far, the arm's state) and the
surgeon's refusals (``info["refusals"]``, one per refused presentation: a refusal is seen and
heard; a refused named kind was misheard, and :class:`Asker` asks again).

Names come from the environment's recogniser, already delayed by its latency and only when the
surgeon said one; every policy asks "which one?" (:class:`Asker`) when the surgeon holds a hand
out and no name has come, so a silent request is resolved the same way for all of them.

- :class:`ReactivePolicy`: the voice-driven nurse: fetches the recognised name. It waits hovering
  above the tray (``reactive``, the strong baseline) or at home (``reactive-home``).
- :class:`ProactivePolicy` (issue 13, item 4): right after each handover it stages the
  next-instrument model's top-1 guess g at the staging pose; it presents g at once when
  p(g) >= ``present_now``, when the streaming TTSNet signals the request (p(give) >=
  ``threshold`` for ``confirm_frames``) and p(g) >= ``present_when``, or when the recognised
  name is g. A recognised name other than g, or a refusal, swaps: the named kind, else the next
  guess. With ``park_min`` set, before staging g it parks the runner-up guess r on the spare tray
  beside the hand when p(r) >= ``park_min`` and r is not there yet, so that a swap to r is short
  (``proactive-park``). When TTSNet signals a request and g is too uncertain to present, it asks "which one?"
  at once rather than waiting for the hand. Ablations: ``stage-only`` (no TTSNet),
  ``what-only`` (stages, presents only on the name), ``when-only`` (no next-instrument model:
  hovers above the tray, asks when TTSNet signals).
- :class:`ProactiveV0Policy` (``proactive-v0``): the earlier design, fetching on p(give) alone.
- :class:`OraclePolicy`: knows the next request: stages it right after each handover and
  presents ``lead_s`` before the request starts (the lower bound on waiting).

Degraded input: a NaN is a dropout (filled by the preprocessing); when every cue channel has
been silent for ``sensor_timeout_s``, p(give) is not trusted (the policy acts as if it never
fires) until the cues return. An instrument kind with none left on the tray is never guessed.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Mapping, Protocol, Sequence

import numpy as np

from controllers.actions import ASK, CANCEL, NOOP, PREPARE, PRESENT, fetch, park, stage
from controllers.handover import PHASE_NAMES
from ttsnet.checks import first_difference, is_int, plain_numbers
from ttsnet.errors import ConfigError, InputError

_PHASE = {name: i for i, name in enumerate(PHASE_NAMES)}
_FREE = (_PHASE["idle"], _PHASE["home"])


class Policy(Protocol):
    name: str

    def reset(self, instruments: Sequence[str],
              channels: Sequence[str] | int | None = None) -> None: ...

    def act(self, obs: dict, info: dict) -> int: ...


def _episodic(cls):
    """A policy class whose ``act`` needs the state its ``reset(instruments, channels)`` sets up:
    ``act`` before a reset that went through is a clear error, not an AttributeError from
    whichever piece of that state it happens to read first."""
    reset, act = cls.reset, cls.act

    @functools.wraps(reset)
    def started(self, *args, **kwargs) -> None:
        self._episode = False  # a reset that raises (models not fitting the tray) starts none
        reset(self, *args, **kwargs)
        self._episode = True

    @functools.wraps(act)
    def checked(self, obs: dict, info: dict) -> int:
        if not getattr(self, "_episode", False):
            raise InputError(f"{type(self).__name__}.act: call reset(instruments, channels) first")
        return act(self, obs, info)

    cls.reset, cls.act = started, checked
    return cls


def _frames(seconds: float, rate_hz: float) -> int:
    return int(round(seconds * rate_hz))


@dataclass(frozen=True)
class AskConfig:
    """When a policy asks "which one?" (s on the cue clock)."""

    hand_out_s: float = 0.5  # the open hand held out this long with no name: ask
    again_s: float = 3.0  # no answer this long after a question: ask again
    rate_hz: float = 20.0

    def __post_init__(self):
        if not self.hand_out_s >= 0 or not self.again_s > 0 or not self.rate_hz > 0:
            raise ConfigError(f"AskConfig: hand_out_s >= 0, again_s > 0 and rate_hz > 0 are "
                              f"required, got {self.hand_out_s}, {self.again_s}, {self.rate_hz}")


class Asker:
    """Names heard for the request being served, and when to ask "which one?".

    ``update`` once per frame returns the kind id (1-based) newly recognised this frame, or 0,
    and sets ``refused``: the surgeon refused a presented instrument since the last frame
    (``info["refusals"]`` grew). A policy presents a named kind only once a name is heard, so
    a refusal then means the name was misheard: it is forgotten and "which one?" is asked again
    at once (else the arm would offer the refused kind until the wait ran out), and an answer
    that names a kind refused for this request is misheard too and asked again.
    """

    def __init__(self, config: AskConfig = AskConfig()):
        self.config = config
        self._hand_frames = _frames(config.hand_out_s, config.rate_hz)
        self._again = _frames(config.again_s, config.rate_hz)
        self.reset()

    def reset(self) -> None:
        self.count = 0
        self.name = 0  # kind id named for the current request (0: none yet)
        self.frame = 0
        self.refused = False
        self._refusals = 0
        self._hand = 0
        self._asked_at: int | None = None
        self._misheard = False
        self._refused_names: set[int] = set()  # kinds named, then refused, for this request

    def new_request(self) -> None:
        """The last request was served: what was said about it is over."""
        self.name, self._hand, self._asked_at, self._misheard = 0, 0, None, False
        self._refused_names = set()

    def update(self, obs: dict, info: Mapping | None = None) -> int:
        self.frame += 1
        refusals = int((info or {}).get("refusals", self._refusals))
        self.refused, self._refusals = refusals > self._refusals, refusals
        if self.refused and self.name:
            self._refused_names.add(self.name)
            self.name, self._misheard = 0, True
        kind, count = int(obs["heard"][0]), int(obs["heard"][1])
        self._hand = self._hand + 1 if int(obs.get("hand_out", 0)) else 0
        if count > self.count:
            self.count = count
            if kind in self._refused_names:  # it cannot be the request
                self._misheard = True
                return 0
            self.name, self._misheard = kind, False
            return kind
        return 0

    def should_ask(self, now: bool = False) -> bool:
        """Ask now? (``now``: another cue says a request is on, the hand need not be out.)"""
        if self.name:
            return False
        if self._misheard:  # the surgeon refused the named kind: ask again, and at once
            self._misheard, self._asked_at = False, self.frame
            return True
        if self._asked_at is not None and self.frame - self._asked_at < self._again:
            return False
        if now or self._hand >= max(self._hand_frames, 1):
            self._asked_at = self.frame
            return True
        return False


def pursue(obs: dict, kind: int, n_kinds: int, staged: bool = False) -> int:
    """The action that keeps the arm on instrument kind id ``kind`` (1-based; 0 = none).

    ``staged``: bring it to the staging pose only. Re-issued every frame rather than once,
    because a fetch is ignored while the tray has none of that kind (the last one may still be in
    the surgeon's hand) and must then be asked again.
    """
    if not kind or obs["target"] == kind or obs["held"] == kind or obs["tray"][kind - 1] == 0:
        return NOOP
    return stage(kind - 1, n_kinds) if staged else fetch(kind - 1)


_NOT_YET = tuple(_PHASE[n] for n in ("to_handover", "present", "release", "retreat"))


def drive(obs: dict, kind: int, n_kinds: int, present: bool) -> int:
    """:func:`pursue` kind id ``kind``, staged or presented; an arm already on it that should
    present gets ``PRESENT`` (re-issued until it is on its way to the hand)."""
    action = pursue(obs, kind, n_kinds, staged=not present)
    if action == NOOP and present and kind and kind in (obs["target"], obs["held"]) \
            and obs["phase"] not in _NOT_YET:
        return PRESENT
    return action


def _check_models(policy, instruments: Sequence[str], channels: Sequence[str] | int | None
                  ) -> None:
    what, turn = getattr(policy, "what", None), getattr(policy, "turn", None)
    if what is not None and list(what.instruments) != list(instruments):
        raise InputError(f"next-instrument model knows {list(what.instruments)}, the tray holds "
                         f"{list(instruments)}")
    if turn is None or channels is None:
        return
    names = None if isinstance(channels, (int, np.integer)) else [str(c) for c in channels]
    count = len(names) if names is not None else int(channels)
    if count != turn.n_channels:
        raise InputError(f"the turn-taking model reads {turn.n_channels} cue channels, the "
                         f"environment gives {count}: another channel layout")
    known = getattr(turn, "channels", None)
    j = None if names is None or known is None else first_difference(list(known), names)
    if j is not None:  # the counts agree, so j indexes both
        raise InputError(f"the turn-taking model's cue channel {j} is {known[j]!r}, the "
                         f"environment's is {names[j]!r}: another channel layout")


class _History:
    """Every instrument handed in this trial, in order, rebuilt from the observation.

    ``obs["last_delivered"]`` shows only the last three, but ``obs["delivered"]`` counts every
    delivery, and a step hands over at most one instrument: when the count grows, the newest of
    the last three is the one just taken. The next-instrument model then sees the whole trial,
    as it was trained to.
    """

    def __init__(self) -> None:
        self.names: list[str] = []

    def reset(self) -> None:
        self.names = []

    def update(self, obs: dict, instruments: Sequence[str]) -> list[str]:
        count = int(np.sum(obs["delivered"]))
        if count > len(self.names):
            self.names.append(instruments[int(np.asarray(obs["last_delivered"])[-1]) - 1])
        if count != len(self.names):
            raise InputError(f"observations skipped a delivery: {count} delivered, "
                             f"{len(self.names)} seen one step at a time")
        return self.names


class _Cues:
    """Feeds the turn-taking model (``observe``/``probability``, :class:`controllers.turn.LazyTurn`)
    and tells whether its p(give) can be trusted (the sensors are not all silent)."""

    def __init__(self, turn, timeout_frames: int):
        self.turn, self.timeout = turn, timeout_frames
        self.silent = 0

    def reset(self) -> None:
        self.turn.reset()
        self.silent = 0

    def observe(self, obs: dict) -> None:
        missing = np.asarray(obs["dropout"][-1], bool)
        self.silent = self.silent + 1 if missing.all() else 0
        self.turn.observe(np.where(missing, np.nan, obs["cues"][-1]))

    @property
    def degraded(self) -> bool:
        return self.silent >= self.timeout

    def p_give(self) -> float:
        return 0.0 if self.degraded else self.turn.probability()


@_episodic
class ReactivePolicy:
    """Fetch the recognised instrument (voice-driven nurse); wait above the tray or at home."""

    def __init__(self, wait_above_tray: bool = True, ask: AskConfig = AskConfig()):
        self.wait_above_tray = wait_above_tray
        self.name = "reactive" if wait_above_tray else "reactive-home"
        self._asker = Asker(ask)

    def reset(self, instruments: Sequence[str],
              channels: Sequence[str] | int | None = None) -> None:
        self.instruments = list(instruments)
        self._asker.reset()
        self.false_starts = 0
        self._delivered = 0

    def act(self, obs: dict, info: dict) -> int:
        delivered = int(np.sum(obs["delivered"]))
        if delivered > self._delivered:
            self._delivered = delivered
            self._asker.new_request()
        self._asker.update(obs, info)
        if self._asker.name:
            return pursue(obs, self._asker.name, len(self.instruments))
        if self._asker.should_ask():
            return ASK
        if self.wait_above_tray and obs["phase"] in _FREE and not obs["held"] and not obs["target"]:
            return PREPARE
        return NOOP


@dataclass(frozen=True)
class ProactiveConfig:
    """Thresholds of the redesigned proactive policy (probabilities in [0, 1], times in s).

    ``present_now`` and ``present_when`` are chosen per fold on the training subjects
    (``ornurse.experiments.efficiency.tune_thresholds``); the defaults here are for the demo.
    """

    present_now: float = 0.9  # p(next) that presents the staged guess at once
    present_when: float = 0.8  # p(next) that presents it when TTSNet signals the request
    threshold: float = 0.6  # p(give) that signals a request
    confirm_frames: int = 2  # consecutive frames at or above the threshold
    sensor_timeout_s: float = 1.0  # all cues missing this long: p(give) is not trusted
    rate_hz: float = 20.0
    # Park the runner-up guess r beside the hand before staging the top guess when a swap to r
    # is at least this likely. Off by default (inf): the park delays staging the top guess by a
    # pick and place (about 3.8 s), and on 12 held-out subjects with park_min 0.2 that cost more
    # than the shorter swaps saved (the ablation ``proactive-park`` of the efficiency benchmark).
    park_min: float = float("inf")

    def __post_init__(self):
        for name in ("present_now", "present_when", "threshold", "park_min"):
            if not 0.0 <= getattr(self, name) <= 1.0 and getattr(self, name) != float("inf"):
                raise ConfigError(f"ProactiveConfig.{name} must lie in [0, 1] (or inf: never), "
                                  f"got {getattr(self, name)!r}")
        if not is_int(self.confirm_frames, low=1):
            raise ConfigError(f"ProactiveConfig.confirm_frames must be a positive integer, got {self.confirm_frames!r}")
        plain_numbers(self, ints=("confirm_frames",))
        if not self.sensor_timeout_s > 0 or not self.rate_hz > 0:
            raise ConfigError("ProactiveConfig: sensor_timeout_s > 0 and rate_hz > 0 are required")


@_episodic
class ProactivePolicy:
    """Stage the likely next instrument, present it early when sure enough (see the module).

    ``turn``: a :class:`controllers.turn.LazyTurn` (or None: no TTSNet); ``what``: the
    next-instrument model (``instruments``, ``probability_vector(handed_so_far)``) or None (no
    staging: hover above the tray, as ``when-only``).
    """

    def __init__(self, turn=None, what=None, config: ProactiveConfig = ProactiveConfig(),
                 name: str = "proactive", ask: AskConfig = AskConfig()):
        if turn is None and what is None:
            raise InputError("ProactivePolicy needs a turn predictor, a next-instrument model or "
                             "both; with neither it is ReactivePolicy")
        self.turn, self.what, self.config, self.name = turn, what, config, name
        self._cues = None if turn is None else _Cues(turn, _frames(config.sensor_timeout_s, config.rate_hz))
        self._asker = Asker(ask)
        self._history = _History()
        self.p_give = 0.0

    def reset(self, instruments: Sequence[str],
              channels: Sequence[str] | int | None = None) -> None:
        """Start an episode; a model that does not fit the tray or the cue layout is an error
        now rather than mid-episode."""
        self.instruments = list(instruments)
        _check_models(self, instruments, channels)
        if self._cues is not None:
            self._cues.reset()
        self._asker.reset()
        self._history.reset()
        self.false_starts = 0
        self.p_give = 0.0
        self.predicted = ""
        self.degraded = False
        self._delivered = 0
        self._new_request()

    def _new_request(self) -> None:
        self._asker.new_request()
        self._target = 0  # kind id the arm is on for this request
        self._p = 0.0  # the model's probability of it
        self._presented = False
        self._excluded: set[int] = set()  # kinds refused for this request
        self._above = 0
        self._asked_early = False
        self._park_kind = 0  # kind id being parked on the spare tray for this request
        self._park_decided = False
        self._runner_up = (0, 0.0)  # (kind id, probability) of the second guess

    def _guess(self, obs: dict) -> tuple[int, float]:
        """Most likely next kind id (1-based) on the tray and not refused, and its probability
        among those (renormalised); the runner-up goes to ``_runner_up``."""
        p = np.asarray(self.what.probability_vector(self._history.names), dtype=float)
        allowed = np.asarray(obs["tray"]) > 0
        allowed[[k - 1 for k in self._excluded]] = False
        self._runner_up = (0, 0.0)
        if not allowed.any():
            return 0, 0.0
        p = np.where(allowed, p, 0.0)
        # every allowed kind at 0 (a one-hot model): uniform over them, never a masked one
        p = p / p.sum() if p.sum() > 0 else allowed / allowed.sum()
        order = np.argsort(np.where(allowed, -p, np.inf), kind="stable")
        kind = int(order[0])
        self.predicted = self.instruments[kind]
        if allowed.sum() > 1:
            self._runner_up = (int(order[1]) + 1, float(p[order[1]]))
        return kind + 1, float(p[kind])

    def _parking(self, obs: dict) -> bool:
        """Decide once per request whether to park the runner-up first; True while it is
        being parked (the top guess waits)."""
        spare = np.asarray(obs.get("spare", ()))
        if not self._park_decided:
            self._park_decided = True
            kind, p = self._runner_up
            if kind and p >= self.config.park_min and kind not in spare and (spare == 0).any():
                self._park_kind = kind
        kind = self._park_kind
        carried = kind in (obs["held"], obs["target"])
        if not kind or self._presented or kind in spare or (
                not carried and (obs["tray"][kind - 1] == 0 or not (spare == 0).any())):
            self._park_kind = 0
            return False
        return True

    def act(self, obs: dict, info: dict) -> int:
        c, k = self.config, len(self.instruments)
        self._history.update(obs, self.instruments)
        delivered = int(np.sum(obs["delivered"]))
        if delivered > self._delivered:  # a request was served: start afresh for the next one
            self._delivered = delivered
            self._new_request()
        self._asker.update(obs, info)
        if self._cues is not None:
            self._cues.observe(obs)
            self.degraded = self._cues.degraded

        if self._asker.name:  # the spoken (or answered) name settles it
            self._target, self._presented = self._asker.name, True
            return drive(obs, self._target, k, True)
        if self._asker.refused and self._target:  # wrong guess, or misheard: the next one
            self._excluded.add(self._target)
            self._target, self._presented = 0, False
        if self.what is not None and not self._target:
            self._target, self._p = self._guess(obs)

        signal = False
        if self._cues is not None and not self._presented and not self._asked_early:
            undecided = self.what is None or self._p < c.present_now
            if undecided:  # classify only when the answer can change what the arm does
                self.p_give = self._cues.p_give()
                self._above = self._above + 1 if self.p_give >= c.threshold else 0
                signal = self._above >= c.confirm_frames
        if self._target and not self._presented and (
                self._p >= c.present_now or (signal and self._p >= c.present_when)):
            self._presented = True
        if signal and not self._presented and not self._asked_early and self._asker.should_ask(now=True):
            self._asked_early = True
            return ASK
        if self._asker.should_ask():
            return ASK
        if not self._target:  # nothing to stage: wait above the tray
            if obs["phase"] in _FREE and not obs["held"]:
                return PREPARE
            return NOOP
        if self._parking(obs):
            kind = self._park_kind
            return NOOP if kind in (obs["target"], obs["held"]) else park(kind - 1, k)
        return drive(obs, self._target, k, self._presented)


@dataclass(frozen=True)
class ProactiveV0Config:
    """The earlier proactive policy's thresholds (p(give) in [0, 1], times in s)."""

    threshold: float = 0.6  # p(give) that starts a fetch
    prepare_threshold: float = 0.4  # p(give) that pre-positions above the tray
    confirm_frames: int = 2  # consecutive frames at or above a threshold before acting
    cancel_after_s: float = 6.0  # a commitment older than this with no name heard is cancelled
    sensor_timeout_s: float = 1.0  # all cues missing this long: fall back to the spoken name
    rate_hz: float = 20.0

    def __post_init__(self):
        if not 0.0 <= self.prepare_threshold <= self.threshold <= 1.0:
            raise ConfigError("ProactiveV0Config: 0 <= prepare_threshold <= threshold <= 1 is required, "
                              f"got {self.prepare_threshold} and {self.threshold}")
        if not is_int(self.confirm_frames, low=1):
            raise ConfigError(f"ProactiveV0Config.confirm_frames must be a positive integer, got {self.confirm_frames!r}")
        plain_numbers(self, ints=("confirm_frames",))
        for name in ("cancel_after_s", "sensor_timeout_s", "rate_hz"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"ProactiveV0Config.{name} must be > 0, got {getattr(self, name)!r}")


@_episodic
class ProactiveV0Policy:
    """``proactive-v0``: fetch the model's guess once p(give) crosses ``threshold``.

    Pre-positions above the tray at ``prepare_threshold``; a recognised name that disagrees
    retargets; a commitment with no name within ``cancel_after_s`` while p(give) has fallen
    back below ``prepare_threshold`` is a false alarm: cancelled, counted as a false start.
    """

    name = "proactive-v0"

    def __init__(self, turn, what, config: ProactiveV0Config = ProactiveV0Config(),
                 ask: AskConfig = AskConfig()):
        if turn is None or what is None:
            raise InputError(f"ProactiveV0Policy needs a turn predictor and a next-instrument "
                             f"model, got turn={turn!r}, what={what!r} (ProactivePolicy takes "
                             f"either alone)")
        self.turn, self.what, self.config = turn, what, config
        self._cues = _Cues(turn, _frames(config.sensor_timeout_s, config.rate_hz))
        self._asker = Asker(ask)
        self._cancel_frames = _frames(config.cancel_after_s, config.rate_hz)
        self._history = _History()
        self.p_give = 0.0

    def reset(self, instruments: Sequence[str],
              channels: Sequence[str] | int | None = None) -> None:
        self.instruments = list(instruments)
        _check_models(self, instruments, channels)
        self._cues.reset()
        self._asker.reset()
        self._history.reset()
        self._delivered = 0
        self._target, self._committed_at, self._prepared = 0, None, False
        self._above = {"fetch": 0, "prepare": 0}
        self.p_give = 0.0
        self.false_starts = 0
        self.predicted = ""
        self.degraded = False

    def _guess(self, obs: dict) -> int:
        p = self.what.probability_vector(self._history.names)
        p = np.where(np.asarray(obs["tray"]) > 0, p, -1.0)  # never a kind the tray has run out of
        kind = int(np.argmax(p))
        self.predicted = self.instruments[kind]
        return kind + 1

    def act(self, obs: dict, info: dict) -> int:
        c, k = self.config, len(self.instruments)
        self._history.update(obs, self.instruments)
        delivered = int(np.sum(obs["delivered"]))
        if delivered > self._delivered:
            self._delivered = delivered
            self._asker.new_request()
            self._target, self._committed_at, self._prepared = 0, None, False
        named = self._asker.update(obs, info)
        self._cues.observe(obs)
        self.degraded = self._cues.degraded
        self.p_give = self._cues.p_give()
        for key, level in (("fetch", c.threshold), ("prepare", c.prepare_threshold)):
            self._above[key] = self._above[key] + 1 if self.p_give >= level else 0

        if named:
            self._committed_at = None  # the name settles it (and confirms a commitment)
            self._target = named
            return pursue(obs, named, k)
        if self._asker.should_ask():
            return ASK
        if self._committed_at is not None and self._asker.frame - self._committed_at > self._cancel_frames \
                and self._above["prepare"] == 0:
            self.false_starts += 1
            self._target, self._committed_at, self._prepared = 0, None, False
            return CANCEL
        if not self._target and self._above["fetch"] >= c.confirm_frames:
            self._committed_at = self._asker.frame
            self._target = self._guess(obs)
            return pursue(obs, self._target, k)
        if not self._target and not self._prepared and self._above["prepare"] >= c.confirm_frames:
            self._prepared = True
            return PREPARE
        return pursue(obs, self._target, k)


@_episodic
class OraclePolicy:
    """Stages the true next instrument after each handover, presents ``lead_s`` before the
    request starts (lower bound). Reads ``info["oracle"]`` (ground truth); for benchmarks only."""

    name = "oracle"

    def __init__(self, lead_s: float = 1.0, rate_hz: float = 20.0):
        if not lead_s >= 0 or not rate_hz > 0:
            raise InputError(f"OraclePolicy: lead_s >= 0 and rate_hz > 0 are required, got {lead_s}, {rate_hz}")
        self.lead_frames = _frames(lead_s, rate_hz)

    def reset(self, instruments: Sequence[str],
              channels: Sequence[str] | int | None = None) -> None:
        self.instruments = list(instruments)
        self.false_starts = 0

    def act(self, obs: dict, info: dict) -> int:
        oracle = info["oracle"]
        if not oracle["requested"]:
            return NOOP
        kind = self.instruments.index(oracle["requested"]) + 1
        return drive(obs, kind, len(self.instruments), oracle["frames_to_next_request"] <= self.lead_frames)
