"""The environment's speech recogniser and the "which one?" question (issue 13, item 1(a)).

A name reaches a policy only when the surgeon actually said one, ``SpeechConfig.latency_s``
after the surgeon finished saying it, and with probability ``confusion_rate`` as another
instrument's name (drawn from the episode's seed). The surgeon names the instrument in only part
of the requests (``SubjectStyle.p_speech``, ``Difficulty.verbal_only_prob``); a request with no
spoken name is resolved by what the robot observes (the cues, the instruments handed so far) or
by asking: the ``ask`` action ("which one?") makes the ready surgeon say the name
``answer_delay_s`` after the question, which the recogniser then hears like any other name.

Every policy gets names through this one recogniser, so the latency, the confusions and the
cost of asking are the same for all of them. Times inside are in env steps (cue frames).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from or_env.timeline import Request
from ttsnet.checks import config_numbers
from ttsnet.errors import ConfigError


@dataclass(frozen=True)
class SpeechConfig:
    """The recogniser (times in s, rates in [0, 1])."""

    # Issue 13: 0.50 s measured from the end of the spoken name to the recognised word.
    latency_s: float = 0.5
    # P(a recognised name is another instrument's). 0 by default: a clean benchmark; raise it to
    # study robustness to recognition errors.
    confusion_rate: float = 0.0
    # "Which one?" to the end of the surgeon's answer: the question (about 0.5 s), the surgeon's
    # reaction (about 0.5 s) and the name (0.3-0.7 s in the synthetic surgeon's requests).
    answer_delay_s: float = 1.5

    def __post_init__(self) -> None:
        config_numbers(self)  # finite numbers: an infinite delay failed in the env
        if not self.latency_s >= 0 or not self.answer_delay_s > 0:
            raise ConfigError(f"SpeechConfig: latency_s >= 0 and answer_delay_s > 0 are required, "
                              f"got {self.latency_s!r}, {self.answer_delay_s!r}")
        if not 0.0 <= self.confusion_rate <= 1.0:
            raise ConfigError("SpeechConfig.confusion_rate must lie in [0, 1], "
                              f"got {self.confusion_rate!r}")


def _frames(seconds: float, rate_hz: float) -> int:
    """``seconds`` on the cue clock, rounded to whole frames."""
    return int(round(seconds * rate_hz))


class SpeechRecogniser:
    """Hears the names of the surgeon's requests and the answers to "which one?".

    ``reset(said, rng)`` takes, per request (keyed by its first recording frame), the frames
    after the request's start at which the surgeon has finished saying its name; a request
    missing from ``said`` is not named. ``update(request, step)`` runs once per env step with the
    request being served (``SurgeonTimeline.request``); names of requests already served are
    dropped, so every name in ``heard`` belongs to the request being served.
    """

    def __init__(self, config: SpeechConfig, kinds: Sequence[str], rate_hz: float):
        self.config, self.kinds = config, tuple(kinds)
        self._latency = _frames(config.latency_s, rate_hz)
        self._answer = max(1, _frames(config.answer_delay_s, rate_hz))
        self.reset({}, np.random.default_rng(0))

    def reset(self, said: Mapping[int, int], rng: np.random.Generator) -> None:
        self._said, self._rng = dict(said), rng
        self._due: list[tuple[int, int]] = []  # (step the name is recognised, request start)
        self._scheduled: set[int] = set()  # requests whose own utterance has been scheduled
        self.kind_id, self.count = 0, 0
        self.stray_questions = 0  # questions asked while the surgeon asked for nothing

    @property
    def heard(self) -> np.ndarray:
        """``[kind id of the latest recognised name (1-based, 0 = none yet), names so far]``."""
        return np.array([self.kind_id, self.count], np.int64)

    def ask(self, request: Request | None, ready: bool, step: int) -> bool:
        """The robot asks "which one?" at env step ``step``; False if the surgeon has nothing to say.

        Only a ready surgeon (asking or waiting for ``request``) answers; the answer is heard
        ``answer_delay_s + latency_s`` later, unless the request is served first.
        """
        if request is None or not ready:
            self.stray_questions += 1
            return False
        request.questions += 1
        self._due.append((step + self._answer + self._latency, request.start))
        return True

    def update(self, request: Request | None, step: int) -> None:
        """Recognise every name due by env step ``step`` for ``request`` (None: all served)."""
        if request is None:
            self._due.clear()
            return
        self._due = [d for d in self._due if d[1] == request.start]
        if (request.started_step is not None and request.start in self._said
                and request.start not in self._scheduled):
            self._scheduled.add(request.start)
            self._due.append((request.started_step + self._said[request.start] + self._latency,
                              request.start))
        n_due = sum(d[0] <= step for d in self._due)
        self._due = [d for d in self._due if d[0] > step]
        for _ in range(n_due):
            self._recognise(request, step)

    def _recognise(self, request: Request, step: int) -> None:
        kind = request.instrument
        if self.config.confusion_rate > 0 and len(self.kinds) > 1 \
                and self._rng.random() < self.config.confusion_rate:
            others = [k for k in self.kinds if k != kind]
            kind = others[int(self._rng.integers(len(others)))]
        self.kind_id, self.count = self.kinds.index(kind) + 1, self.count + 1
        if request.heard_step is None:
            request.heard_step = step
