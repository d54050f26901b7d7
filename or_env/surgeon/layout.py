"""A trial's time line: operating periods, requests (give events), handovers and keep events."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ttsnet.corpus import Event


@dataclass(frozen=True)
class Layout:
    """Where everything lies in one trial (frames from the trial's start)."""

    n: int  # frames in the trial
    op_start: np.ndarray  # (R + 1,) first frame of each operating period
    op_len: np.ndarray  # (R + 1,) its length
    give_start: np.ndarray  # (R,) first frame of each request
    give_len: np.ndarray  # (R,) its length
    hand_len: np.ndarray  # (R,) from the end of a request to work resuming
    keep_start: np.ndarray  # (k,) first frame of each keep event
    keep_len: np.ndarray  # (k,) its length
    events: list[Event]  # the keep and give events in time order


def lay_out(rng: np.random.Generator, event_frames: tuple[int, int],
            operating_frames: tuple[int, int], handover_frames: tuple[int, int],
            p_second_keep: float, keep_margin: int, subject: str, trial: int,
            requests: list[str]) -> Layout:
    """Operating period, request, handover, operating period, ...; one or two keep events in
    each operating period, ``keep_margin`` frames clear of its ends and of each other
    (``SurgeonConfig`` documents the arguments)."""
    elo, ehi = event_frames
    n_req = len(requests)
    op_len = rng.integers(operating_frames[0], operating_frames[1] + 1, n_req + 1)
    give_len = rng.integers(elo, ehi + 1, n_req)
    hand_len = rng.integers(handover_frames[0], handover_frames[1] + 1, n_req)
    op_start = np.concatenate([[0], np.cumsum(op_len[:-1] + give_len + hand_len)])
    give_start = op_start[:-1] + op_len[:-1]
    n = int(op_start[-1] + op_len[-1])

    keep_s, keep_l = [], []
    margin = keep_margin
    for a, length in zip(op_start, op_len):
        k = 1 + int(rng.random() < p_second_keep)
        lens = rng.integers(elo, ehi + 1, k)
        slack = int(length) - 2 * margin - int(lens.sum()) - (k - 1) * margin
        cuts = np.sort(rng.integers(0, slack + 1, k))
        s = int(a) + margin
        prev = 0
        for j in range(k):
            s += int(cuts[j] - prev)
            prev = cuts[j]
            keep_s.append(s)
            keep_l.append(int(lens[j]))
            s += int(lens[j]) + margin
    events = [Event(subject, trial, s, s + length, "keep", None) for s, length in zip(keep_s, keep_l)]
    events += [Event(subject, trial, int(s), int(s + length), "give", name)
               for s, length, name in zip(give_start, give_len, requests)]
    events.sort(key=lambda e: e.start)
    return Layout(n, op_start, op_len, give_start, give_len, hand_len,
                  np.asarray(keep_s, float), np.asarray(keep_l, float), events)
