"""The surgeon's timeline: a recorded trial replayed frame by frame, stretched by waiting.

Rules (one frame = 1 / rate_hz s, 50 ms at 20 Hz):
- The trial's recording plays one frame per step.
- Each give event is a request for its instrument. From the request's first frame on the
  surgeon is *ready*: an instrument of that kind reaching the open hand is taken
  (:meth:`SurgeonTimeline.deliver`). Once taken, the request is satisfied and the rest of the
  recording plays on.
- If the request's last frame has played and the instrument has not been taken, the surgeon
  *waits*: the recording stops and frames of the surgeon waiting with the hand held out are
  shown instead (from ``waiting_source``), until the right instrument is in the hand. So the
  wait delays the rest of the trial.
- A wrong instrument presented to a ready surgeon is refused (:meth:`refuse`): counted once per
  request, it stays with the robot, which must take it back.
- The episode ends when the recording's last frame has played and no request is pending.

Per request the timeline records the surgeon's idle time (waiting frames), the handover time
(request start to instrument in hand), wrong deliveries, and the robot's idle time while that
request was the next one to serve (frames in which the caller reported the robot idle).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from ttsnet.corpus import Event
from ttsnet.errors import InputError


@dataclass
class Request:
    """One instrument request and how it was served (times in frames; see ``as_dict``)."""

    instrument: str
    start: int  # first frame of the give event (recording frames)
    end: int  # one past its last frame
    started_step: int | None = None  # env step at which its first frame was shown
    delivered_step: int | None = None  # env step at which the right instrument was taken
    idle_frames: int = 0  # frames the surgeon waited after the request ended
    robot_idle_frames: int = 0  # frames the robot stood idle while this was the next request
    wrong_deliveries: int = 0  # 0 or 1: a wrong instrument was presented for this request
    named: bool = True  # the surgeon said the instrument's name (or_env.speech)
    heard_step: int | None = None  # env step of the first recognised name (said or answered)
    questions: int = 0  # "which one?" questions the robot asked about this request

    def as_dict(self, rate_hz: float) -> dict:
        """Seconds instead of frames (``None`` for a request not served yet).

        ``idle_from_end_s`` (= ``surgeon_idle_s``): from the request's end to the instrument in
        the hand, the waiting the request's end leaves; ``idle_from_start_s`` (= ``handover_s``):
        from the request's first frame to the instrument in the hand (the time the surgeon's
        hands are off the work for it); ``heard_s``: from the request's first frame to the first
        recognised name; ``robot_idle_s``.
        """
        d = asdict(self)
        handover = heard = None
        if self.delivered_step is not None and self.started_step is not None:
            handover = (self.delivered_step - self.started_step + 1) / rate_hz
        if self.heard_step is not None and self.started_step is not None:
            heard = (self.heard_step - self.started_step) / rate_hz
        idle = self.idle_frames / rate_hz
        d.update(surgeon_idle_s=idle, idle_from_end_s=idle, handover_s=handover,
                 idle_from_start_s=handover, heard_s=heard,
                 robot_idle_s=self.robot_idle_frames / rate_hz)
        return d


class SurgeonTimeline:
    """Replays ``signals`` (L x M, NaN = dropout) with the give ``events`` as requests."""

    def __init__(self, signals: np.ndarray, events: Sequence[Event],
                 waiting_source: Callable[[int], np.ndarray], rate_hz: float,
                 waiting_chunk: int = 40):
        signals = np.asarray(signals, dtype=float)
        if signals.ndim != 2 or signals.shape[0] < 1:
            raise InputError(f"SurgeonTimeline: signals must be (frames x channels), got shape "
                             f"{signals.shape}")
        if waiting_chunk < 1 or rate_hz <= 0:
            raise InputError("SurgeonTimeline: waiting_chunk >= 1 and rate_hz > 0 are required")
        self.signals, self.rate_hz = signals, float(rate_hz)
        self._source, self._chunk = waiting_source, int(waiting_chunk)
        gives = sorted((e for e in events if e.label == "give"), key=lambda e: e.start)
        for e in gives:
            if not 0 <= e.start < e.end <= signals.shape[0]:
                raise InputError(f"SurgeonTimeline: give event [{e.start}, {e.end}) of "
                                 f"{e.subject}/{e.trial} lies outside the {signals.shape[0]} frames")
            if not e.instrument:
                raise InputError(f"SurgeonTimeline: give event at frame {e.start} of "
                                 f"{e.subject}/{e.trial} names no instrument")
        for a, b in zip(gives, gives[1:]):
            if b.start < a.end:
                raise InputError(f"SurgeonTimeline: give events at frames {a.start} and {b.start} "
                                 "overlap")
        self.requests = [Request(e.instrument, e.start, e.end) for e in gives]
        self.t = 0  # next recording frame
        self.step_index = 0
        self.current = 0  # index of the first request not yet satisfied
        self.waiting = False
        self._buffer = np.empty((0, signals.shape[1]))
        self._wait_pos = 0

    # ------------------------------------------------------------------ queries
    @property
    def done(self) -> bool:
        return self.t >= self.signals.shape[0] and not self.waiting

    @property
    def request(self) -> Request | None:
        """The request being served or next to serve (None once all are satisfied)."""
        return self.requests[self.current] if self.current < len(self.requests) else None

    @property
    def ready(self) -> bool:
        """The surgeon is asking for (or waiting for) an instrument right now."""
        r = self.request
        return r is not None and (self.waiting or self.t >= r.start)

    @property
    def request_starts_now(self) -> bool:
        """The frame about to be shown is a request's first frame."""
        r = self.request
        return r is not None and not self.waiting and self.t == r.start

    def frame(self) -> np.ndarray:
        """The cue frame shown at this step (a copy; NaN = dropout)."""
        if self.waiting:
            if self._wait_pos >= self._buffer.shape[0]:
                chunk = np.asarray(self._source(self._chunk), dtype=float)
                if chunk.shape != (self._chunk, self.signals.shape[1]):
                    raise InputError(f"waiting_source returned shape {chunk.shape}, expected "
                                     f"{(self._chunk, self.signals.shape[1])}")
                self._buffer, self._wait_pos = chunk, 0
            return self._buffer[self._wait_pos].copy()
        if self.t >= self.signals.shape[0]:
            raise InputError("SurgeonTimeline.frame: the trial is over")
        return self.signals[self.t].copy()

    # ------------------------------------------------------------------ events of this step
    def mark_started(self) -> None:
        if self.request_starts_now:
            self.request.started_step = self.step_index

    def deliver(self, instrument: str) -> bool:
        """An instrument reached the ready surgeon's hand; True if taken (the right one)."""
        r = self.request
        if r is None or not self.ready or instrument != r.instrument:
            return False
        r.delivered_step = self.step_index
        if r.started_step is None:
            r.started_step = self.step_index
        self.current += 1
        self.waiting = False
        return True

    def refuse(self) -> bool:
        """A wrong instrument was presented to the ready surgeon; True the first time per request.

        Counted once per request (issue 13, item 1(d)), not once per presentation: an arm that
        re-enters its presenting phase with the same or another wrong instrument is no new error.
        """
        if not self.ready or self.request.wrong_deliveries:
            return False
        self.request.wrong_deliveries = 1
        return True

    def advance(self, robot_idle: bool) -> None:
        """Finish this step: move the recording on, or count a waiting frame."""
        r = self.request
        if r is not None and robot_idle:
            r.robot_idle_frames += 1
        if self.waiting:
            r.idle_frames += 1
            self._wait_pos += 1
        else:
            self.t += 1
            if r is not None and self.t >= r.end:
                self.waiting = True
                self._buffer, self._wait_pos = self._buffer[:0], 0
        self.step_index += 1

    def summary(self) -> list[dict]:
        """Every request so far (served or not) in seconds."""
        return [r.as_dict(self.rate_hz) for r in self.requests]
