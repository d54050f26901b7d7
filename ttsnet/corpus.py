"""Corpus: the on-disk layout for multimodal cue recordings and their annotated turn events.

A corpus is a directory with
- ``meta.json``: ``{"rate_hz": 20, "channels": [names...], "instruments": [names...]}``
- ``signals.csv``: ``subject,trial,frame,<one column per channel, in meta order>``; an empty
  field is a dropout (NaN). Optional: next-instrument prediction needs only events. An
  *events-only* corpus (request sequences alone) has ``"channels": []`` and no signals.csv.
- ``events.csv``: ``subject,trial,start_frame,end_frame,label,instrument``; frames half-open
  ``[start, end)``; label ``give`` or ``keep``; instrument empty for keep events.

This module is the contract every other module codes against. :func:`load_corpus` validates
everything it reads and raises :class:`ValueError` naming the file, the line and the field of the
first problem; :func:`save_corpus` writes the same layout back (and validates before writing).
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable

import numpy as np
from ttsnet.checks import is_int, is_real
from ttsnet.errors import CorpusError, InputError

LABELS = ("keep", "give")  # class index 0 = keep (turn-keeping), 1 = give (turn-giving)

META_FILE = "meta.json"
SIGNALS_FILE = "signals.csv"
EVENTS_FILE = "events.csv"
SIGNAL_KEY_COLUMNS = ("subject", "trial", "frame")
EVENT_COLUMNS = ("subject", "trial", "start_frame", "end_frame", "label", "instrument")
# Characters a subject id may not contain: the signals parser splits on commas without quoting.
_FORBIDDEN_ID_CHARS = (",", '"', "\n", "\r")
_MIN_RATE_HZ, _MAX_RATE_HZ = 1e-6, 1e9  # samples per second
_WHOLE = 2**53  # the largest whole number every float64 up to it holds exactly


@dataclass(frozen=True)
class Event:
    """One annotated turn event: frames ``[start, end)`` of recording (subject, trial)."""

    subject: str
    trial: int
    start: int  # first frame, inclusive
    end: int  # last frame, exclusive
    label: str  # "give" or "keep"
    instrument: str | None = None  # requested instrument name for give events, else None

    @property
    def length(self) -> int:
        """Length in frames."""
        return self.end - self.start

    @property
    def key(self) -> tuple[str, int]:
        """The (subject, trial) of the recording this event is a segment of."""
        return (self.subject, self.trial)


@dataclass
class Recording:
    """One continuous stream: ``signals`` is (L frames x M channels) float64, NaN = dropout."""

    subject: str
    trial: int
    signals: np.ndarray

    @property
    def n_frames(self) -> int:
        return int(self.signals.shape[0])


@dataclass
class Corpus:
    """A set of recordings and events sharing one channel layout and instrument list."""

    rate_hz: float
    channels: list[str]
    instruments: list[str]
    events: list[Event]
    recordings: dict[tuple[str, int], Recording] = field(default_factory=dict)

    # ----------------------------------------------------------------- views
    @property
    def subjects(self) -> list[str]:
        """Sorted unique subject ids of the events and recordings."""
        ids = {e.subject for e in self.events} | {k[0] for k in self.recordings}
        return sorted(ids)

    @property
    def has_signals(self) -> bool:
        return bool(self.recordings)

    @property
    def events_only(self) -> bool:
        """No channels: a corpus of annotated events (request sequences) alone."""
        return not self.channels

    def labels(self, events: Iterable[Event] | None = None) -> np.ndarray:
        """Class index of each event (``LABELS``: 0 = keep, 1 = give), shape (n,) int64."""
        evs = self.events if events is None else list(events)
        return np.array([LABELS.index(e.label) for e in evs], dtype=np.int64)

    def event_segments(self, events: Iterable[Event] | None = None) -> list[np.ndarray]:
        """The (L x M) slice of its recording for each event (views, not copies)."""
        evs = self.events if events is None else list(events)
        out = []
        for e in evs:
            rec = self.recordings.get(e.key)
            if rec is None:
                raise CorpusError(
                    f"event {e.subject}/{e.trial} [{e.start}, {e.end}): the corpus has no signals "
                    "for this recording (loaded without signals.csv?)"
                )
            if e.end > rec.n_frames:
                raise CorpusError(
                    f"event {e.subject}/{e.trial} [{e.start}, {e.end}) ends after the recording "
                    f"({rec.n_frames} frames)"
                )
            out.append(rec.signals[e.start:e.end])
        return out

    def events_of(self, subject: str, trial: int) -> list[Event]:
        """The events of one recording in time order."""
        return sorted((e for e in self.events if e.key == (subject, trial)), key=lambda e: e.start)

    def instrument_sequences(self) -> dict[tuple[str, int], list[str]]:
        """Requested instruments of the give events of each (subject, trial), in time order.

        Give events without an instrument (unknown) are not part of a sequence.
        """
        seqs: dict[tuple[str, int], list[str]] = {}
        for e in sorted(self.events, key=lambda e: (e.subject, e.trial, e.start)):
            seqs.setdefault(e.key, [])
            if e.label == "give" and e.instrument is not None:
                seqs[e.key].append(e.instrument)
        return seqs

    def with_signals(self, signals: dict[tuple[str, int], np.ndarray]) -> "Corpus":
        """A copy of this corpus whose recordings carry ``signals`` (e.g. preprocessed ones).

        Each array must keep its recording's frame count; the channel count may change only
        if ``channels`` is updated by the caller (names are kept here).
        """
        recs = {}
        for key, rec in self.recordings.items():
            if key not in signals:
                raise CorpusError(f"with_signals: no signals given for recording {key}")
            x = np.asarray(signals[key], dtype=np.float64)
            if x.ndim != 2 or x.shape[0] != rec.n_frames:
                raise CorpusError(
                    f"with_signals: recording {key} needs ({rec.n_frames}, M) signals, got {x.shape}"
                )
            recs[key] = Recording(rec.subject, rec.trial, x)
        return Corpus(self.rate_hz, list(self.channels), list(self.instruments),
                      list(self.events), recs)

    def statistics(self) -> dict:
        """Counts and summaries for ``ttsnet corpus check`` (plain JSON-able values)."""
        lengths = np.array([e.length for e in self.events], dtype=np.int64)
        labels = Counter(e.label for e in self.events)
        per_subject = {
            s: {lab: sum(1 for e in self.events if e.subject == s and e.label == lab)
                for lab in LABELS}
            for s in self.subjects
        }
        instruments = Counter(e.instrument for e in self.events
                              if e.label == "give" and e.instrument is not None)
        stats = {
            "rate_hz": self.rate_hz,
            "n_channels": len(self.channels),
            "n_instruments": len(self.instruments),
            "n_subjects": len(self.subjects),
            "n_recordings": len({e.key for e in self.events} | set(self.recordings)),
            "n_events": len(self.events),
            "events_per_label": {lab: labels.get(lab, 0) for lab in LABELS},
            "events_per_subject": per_subject,
            "event_length_frames": (
                {"min": int(lengths.min()), "mean": float(lengths.mean()), "max": int(lengths.max())}
                if lengths.size else {"min": 0, "mean": 0.0, "max": 0}
            ),
            "requests_per_instrument": {name: instruments.get(name, 0) for name in self.instruments},
            "has_signals": self.has_signals,
        }
        if self.has_signals:
            n_frames = sum(r.n_frames for r in self.recordings.values())
            n_nan = sum(int(np.isnan(r.signals).sum()) for r in self.recordings.values())
            stats["n_frames"] = n_frames
            stats["duration_s"] = n_frames / self.rate_hz
            stats["dropout_fraction"] = n_nan / max(1, n_frames * len(self.channels))
        return stats

    def validate(self) -> None:
        """Check the in-memory corpus is consistent; raises ValueError naming the first problem."""
        _check_meta(self.rate_hz, self.channels, self.instruments, where="corpus")
        lengths = None
        if self.recordings and self.events_only:
            raise CorpusError("corpus: field 'channels': empty (an events-only corpus) but the "
                              f"corpus holds {len(self.recordings)} recordings")
        if self.recordings:
            lengths = {}
            for key, rec in self.recordings.items():
                where = f"recording {key[0]}/{key[1]}"
                _check_subject_id(rec.subject, where)
                if key != (rec.subject, rec.trial):
                    raise CorpusError(f"{where}: stored under key {key} but is {rec.subject}/{rec.trial}")
                x = rec.signals
                if not isinstance(x, np.ndarray) or x.ndim != 2 or x.shape[1] != len(self.channels):
                    raise CorpusError(f"{where}: signals must be (L, {len(self.channels)}) arrays, "
                                     f"got {getattr(x, 'shape', type(x))}")
                if x.dtype.kind not in "iuf":  # complex or object signals failed inside numpy at save
                    raise CorpusError(f"{where}: signals must be real numbers, got dtype {x.dtype}")
                if x.shape[0] == 0:  # no rows in signals.csv: the recording vanished on reload
                    raise CorpusError(f"{where}: signals have no frames")
                if np.isinf(x).any():
                    raise CorpusError(f"{where}: signals contain infinite values")
                lengths[key] = x.shape[0]
        for i, e in enumerate(self.events):
            _check_subject_id(e.subject, f"event {i}")
        _check_events(self.events, self.instruments, lengths, lambda i: f"event {i}")


# --------------------------------------------------------------------------- validation
def _check_subject_id(subject, where: str) -> None:
    if not isinstance(subject, str) or not subject:
        raise CorpusError(f"{where}: field 'subject': expected a non-empty string, got {subject!r}")
    if any(c in subject for c in _FORBIDDEN_ID_CHARS):
        raise CorpusError(f"{where}: field 'subject': {subject!r} contains a comma, quote or newline")


def _check_meta(rate_hz, channels, instruments, where: str) -> None:
    # bounded so durations stay finite (5e-324 Hz made `corpus check --json` print Infinity)
    if not is_real(rate_hz) or not _MIN_RATE_HZ <= rate_hz <= _MAX_RATE_HZ:
        raise CorpusError(f"{where}: field 'rate_hz': expected a positive number of Hz in "
                          f"[{_MIN_RATE_HZ:g}, {_MAX_RATE_HZ:g}], got {rate_hz!r}")
    # channels may be empty: an events-only corpus (request sequences, no sensor streams)
    for name, values in (("channels", channels), ("instruments", instruments)):
        if not isinstance(values, (list, tuple)):
            raise CorpusError(f"{where}: field '{name}': expected a list of names, "
                             f"got {values!r}")
        for v in values:
            if not isinstance(v, str) or not v.strip() or any(c in v for c in _FORBIDDEN_ID_CHARS):
                raise CorpusError(f"{where}: field '{name}': {v!r} is not a valid name "
                                 "(non-empty string without comma, quote or newline)")
            if name == "channels" and v != v.strip():  # signals.csv's header names are stripped
                raise CorpusError(f"{where}: field 'channels': {v!r} is not a valid name "
                                 "(no whitespace at either end: signals.csv's header is read "
                                 "stripped)")
        dup = [v for v, n in Counter(values).items() if n > 1]
        if dup:
            raise CorpusError(f"{where}: field '{name}': duplicate name {dup[0]!r}")


def _check_events(events: list[Event], instruments, lengths: dict | None,
                  where: Callable[[int], str]) -> None:
    """Labels, instruments, frame ranges, overlaps and (if lengths given) the signal extent."""
    known = set(instruments)
    for i, e in enumerate(events):
        # whole numbers a float64 holds exactly, as signals.csv reads them back (a start of 2.9
        # was saved as 2, a trial of 2**60 + 1 saved but could not be loaded)
        if not is_int(e.trial, -_WHOLE, _WHOLE):
            raise CorpusError(f"{where(i)}: field 'trial': expected an integer of at most "
                              f"2**53 in size, got {e.trial!r}")
        for name, frame in (("start_frame", e.start), ("end_frame", e.end)):
            if not is_int(frame, high=_WHOLE):
                raise CorpusError(f"{where(i)}: field '{name}': expected a whole frame number of "
                                  f"at most 2**53, got {frame!r}")
        if e.start < 0:
            raise CorpusError(f"{where(i)}: field 'start_frame': must be >= 0, got {e.start}")
        if e.end <= e.start:
            raise CorpusError(f"{where(i)}: field 'end_frame': must be > start_frame ({e.start}), "
                             f"got {e.end}")
        if e.label not in LABELS:
            raise CorpusError(f"{where(i)}: field 'label': expected one of {LABELS}, got {e.label!r}")
        if e.label == "keep" and e.instrument is not None:
            raise CorpusError(f"{where(i)}: field 'instrument': must be empty for a keep event, "
                             f"got {e.instrument!r}")
        if e.instrument is not None and e.instrument not in known:
            raise CorpusError(f"{where(i)}: field 'instrument': unknown instrument {e.instrument!r}; "
                             f"meta.json lists {list(instruments)}")
        if lengths is not None:
            if e.key not in lengths:
                raise CorpusError(f"{where(i)}: field 'subject'/'trial': no signals for recording "
                                 f"{e.subject}/{e.trial} in {SIGNALS_FILE}")
            if e.end > lengths[e.key]:
                raise CorpusError(f"{where(i)}: field 'end_frame': {e.end} is outside the signal "
                                 f"(recording {e.subject}/{e.trial} has {lengths[e.key]} frames)")
    order = sorted(range(len(events)), key=lambda i: (events[i].subject, events[i].trial,
                                                      events[i].start, events[i].end))
    for a, b in zip(order, order[1:]):
        ea, eb = events[a], events[b]
        if ea.key == eb.key and eb.start < ea.end:
            first, second = sorted((a, b))
            raise CorpusError(f"{where(second)}: field 'start_frame': event "
                             f"[{events[second].start}, {events[second].end}) overlaps "
                             f"[{events[first].start}, {events[first].end}) ({where(first)})")


# --------------------------------------------------------------------------- loading
def _read_text(fname: Path) -> str:
    """The file as text with ``\\n`` line ends: UTF-8, with or without a byte-order mark (as
    spreadsheets save "CSV UTF-8"); anything else is an error naming the line."""
    raw = fname.read_bytes()
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        raise CorpusError(f"{fname}: line {line}: not UTF-8 text (byte {raw[exc.start]:#04x} "
                          f"at offset {exc.start}); save the file as UTF-8") from None
    return text.replace("\r\n", "\n").replace("\r", "\n")


def _read_meta(path: Path) -> tuple[float, list[str], list[str]]:
    fname = path / META_FILE
    if not fname.is_file():
        raise CorpusError(f"{fname}: missing file (a corpus directory needs {META_FILE})")
    try:
        meta = json.loads(_read_text(fname))
    except json.JSONDecodeError as exc:
        raise CorpusError(f"{fname}: line {exc.lineno}: invalid JSON: {exc.msg}") from None
    if not isinstance(meta, dict):
        raise CorpusError(f"{fname}: line 1: expected a JSON object")
    for key in ("rate_hz", "channels", "instruments"):
        if key not in meta:
            raise CorpusError(f"{fname}: field '{key}': missing")
    _check_meta(meta["rate_hz"], meta["channels"], meta["instruments"], where=str(fname))
    return float(meta["rate_hz"]), list(meta["channels"]), list(meta["instruments"])


def _parse_int(text: str, fname: Path, line: int, name: str) -> int:
    """A whole number, also when written as one (``1.0``, ``1e0``), as ``signals.csv`` reads it."""
    try:
        return int(text)
    except ValueError:
        try:
            value = float(text)
        except ValueError:
            value = float("nan")
    if math.isfinite(value) and value == round(value) and abs(value) <= _WHOLE:
        return int(value)
    raise CorpusError(f"{fname}: line {line}: field '{name}': expected an integer, got {text!r}")


def _read_events(path: Path, instruments: list[str]) -> tuple[list[Event], list[int]]:
    fname = path / EVENTS_FILE
    if not fname.is_file():
        raise CorpusError(f"{fname}: missing file (a corpus directory needs {EVENTS_FILE})")
    rows = list(csv.reader(io.StringIO(_read_text(fname))))
    if not rows:
        raise CorpusError(f"{fname}: line 1: empty file, expected header {','.join(EVENT_COLUMNS)}")
    header = [h.strip() for h in rows[0]]
    for col in EVENT_COLUMNS:
        if col not in header:
            raise CorpusError(f"{fname}: line 1: missing column '{col}' "
                             f"(expected header {','.join(EVENT_COLUMNS)})")
    extra = [h for h in header if h not in EVENT_COLUMNS]
    repeated = [h for h, n in Counter(header).items() if n > 1]
    if extra or repeated:
        what = f"unexpected column {extra[0]!r}" if extra else f"repeated column {repeated[0]!r}"
        raise CorpusError(f"{fname}: line 1: {what} (expected header {','.join(EVENT_COLUMNS)})")
    col = {name: header.index(name) for name in EVENT_COLUMNS}
    events, lines = [], []
    for lineno, row in enumerate(rows[1:], start=2):
        if not row:
            continue  # csv yields [] for blank lines
        if len(row) != len(header):
            raise CorpusError(f"{fname}: line {lineno}: expected {len(header)} fields, got {len(row)}")
        subject = row[col["subject"]]
        _check_subject_id(subject, f"{fname}: line {lineno}")
        trial = _parse_int(row[col["trial"]], fname, lineno, "trial")
        start = _parse_int(row[col["start_frame"]], fname, lineno, "start_frame")
        end = _parse_int(row[col["end_frame"]], fname, lineno, "end_frame")
        label = row[col["label"]]
        instrument = row[col["instrument"]] or None
        events.append(Event(subject, trial, start, end, label, instrument))
        lines.append(lineno)
    _check_events(events, instruments, None, lambda i: f"{fname}: line {lines[i]}")
    return events, lines


def _fill_empty_fields(text: str) -> str:
    """Write ``nan`` into every empty field after the first column (str.replace: C speed)."""
    text = text.replace(",,", ",nan,").replace(",,", ",nan,")  # twice: runs of empty fields
    text = text.replace(",\n", ",nan\n")
    return text + "nan" if text.endswith(",") else text


def _diagnose_numbers(fname: Path, lines: list[str], names: list[str]) -> None:
    """Slow path, only after the fast parser failed: find the first bad row or field and raise."""
    for i, text in enumerate(lines):
        fields = text.split(",")
        if len(fields) != len(names):
            raise CorpusError(f"{fname}: line {i + 2}: expected {len(names)} fields (subject, "
                             f"trial, frame and {len(names) - 3} channels), got {len(fields)}")
        for j, value in enumerate(fields[1:], start=1):
            if value == "":
                continue
            try:
                # the fast parser reads ASCII numbers only; Python's float also takes 1_000, ١٢
                if not value.isascii() or "_" in value:
                    raise ValueError
                float(value)
            except ValueError:
                raise CorpusError(f"{fname}: line {i + 2}: field '{names[j]}': expected a number, "
                                 f"got {value!r}") from None
    raise CorpusError(f"{fname}: could not parse the numeric columns")


def _read_signals(path: Path, channels: list[str]) -> dict[tuple[str, int], Recording]:
    fname = path / SIGNALS_FILE
    text = _read_text(fname)
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    if not lines:
        raise CorpusError(f"{fname}: line 1: empty file, expected a header")
    header = [h.strip() for h in lines[0].split(",")]
    names = list(SIGNAL_KEY_COLUMNS) + list(channels)
    for j, key in enumerate(SIGNAL_KEY_COLUMNS):
        if j >= len(header) or header[j] != key:
            raise CorpusError(f"{fname}: line 1: missing column '{key}' (the header must start "
                             f"with {','.join(SIGNAL_KEY_COLUMNS)})")
    n_ch = len(header) - len(SIGNAL_KEY_COLUMNS)
    if n_ch != len(channels):
        raise CorpusError(f"{fname}: line 1: channel count mismatch: {n_ch} channel columns, "
                         f"{META_FILE} lists {len(channels)} channels")
    for j, (got, want) in enumerate(zip(header[3:], channels), start=4):
        if got != want:
            raise CorpusError(f"{fname}: line 1: column {j} is '{got}', expected channel "
                             f"'{want}' ({META_FILE} order)")
    body = lines[1:]
    while body and body[-1].strip() == "":
        body.pop()
    if not body:
        return {}
    subjects = [ln.partition(",")[0] for ln in body]
    for i, s in enumerate(subjects):
        if not s or '"' in s:
            _check_subject_id(s, f"{fname}: line {i + 2}")
            raise CorpusError(f"{fname}: line {i + 2}: field 'subject': quoting is not supported")
    joined = "\n".join(body)
    numeric = _fill_empty_fields(joined)
    try:
        values = np.loadtxt(io.StringIO(numeric), delimiter=",", usecols=range(1, len(names)),
                            dtype=np.float64, ndmin=2, comments=None)
    except ValueError:
        _diagnose_numbers(fname, body, names)
    # loadtxt fails on a row with too few fields but skips the surplus of one with too many
    if joined.count(",") != len(body) * (len(names) - 1):
        _diagnose_numbers(fname, body, names)
    keys = values[:, :2]
    for j, name in enumerate(("trial", "frame")):
        col = keys[:, j]
        bad = np.flatnonzero(~np.isfinite(col) | (col != np.round(col)) | (np.abs(col) > _WHOLE))
        if bad.size:
            i = int(bad[0])
            raise CorpusError(f"{fname}: line {i + 2}: field '{name}': expected an integer, got "
                             f"{body[i].split(',')[j + 1]!r}")
    inf = np.argwhere(np.isinf(values[:, 2:]))
    if inf.size:
        i, j = (int(v) for v in inf[0])
        raise CorpusError(f"{fname}: line {i + 2}: field '{channels[j]}': infinite value")
    trial = keys[:, 0].astype(np.int64)
    frame = keys[:, 1].astype(np.int64)
    subj = np.array(subjects)
    change = np.ones(len(body), dtype=bool)
    change[1:] = (subj[1:] != subj[:-1]) | (trial[1:] != trial[:-1])
    # within a recording frames count 0, 1, 2, ... without gaps
    expected = np.arange(len(body)) - np.maximum.accumulate(np.where(change, np.arange(len(body)), 0))
    bad = np.flatnonzero(frame != expected)
    if bad.size:
        i = int(bad[0])
        raise CorpusError(f"{fname}: line {i + 2}: field 'frame': expected {expected[i]} "
                         f"(frames count from 0 without gaps within {subjects[i]}/{trial[i]}), "
                         f"got {frame[i]}")
    starts = np.flatnonzero(change)
    ends = np.append(starts[1:], len(body))
    recordings: dict[tuple[str, int], Recording] = {}
    for a, b in zip(starts, ends):
        key = (subjects[a], int(trial[a]))
        if key in recordings:
            raise CorpusError(f"{fname}: line {a + 2}: field 'subject'/'trial': rows of recording "
                             f"{key[0]}/{key[1]} resume after other recordings (keep them together)")
        recordings[key] = Recording(key[0], key[1], np.ascontiguousarray(values[a:b, 2:]))
    return recordings


def requests_corpus(sequences: dict[tuple[str, int], list[str]], instruments: list[str],
                    rate_hz: float = 20.0) -> Corpus:
    """An events-only corpus from request sequences: the inverse of
    :meth:`Corpus.instrument_sequences`, for request logs without sensor data.

    Request k of a trial becomes a give event on frames [30 k, 30 k + 10); there are no channels
    and no recordings (enough for next-instrument prediction).
    """
    events = [Event(subject, trial, 30 * k, 30 * k + 10, "give", name)
              for (subject, trial), names in sequences.items() for k, name in enumerate(names)]
    return Corpus(rate_hz, [], list(instruments), events)


def load_corpus(path: str | Path, *, signals: bool = True) -> Corpus:
    """Read and validate a corpus directory.

    ``signals=False``, or a directory without ``signals.csv``, gives a corpus with empty
    ``recordings`` (enough for next-instrument prediction). Raises ValueError naming file, line
    and field of the first problem found.
    """
    path = Path(path)
    if not path.is_dir():
        raise CorpusError(f"{path}: not a corpus directory")
    rate_hz, channels, instruments = _read_meta(path)
    events, lines = _read_events(path, instruments)
    recordings: dict[tuple[str, int], Recording] = {}
    if (path / SIGNALS_FILE).exists() and not (path / SIGNALS_FILE).is_file():
        raise CorpusError(f"{path / SIGNALS_FILE}: not a file")  # was read as "no signals"
    if not channels and (path / SIGNALS_FILE).is_file():
        raise CorpusError(f"{path / SIGNALS_FILE}: {path / META_FILE} lists no channels (an "
                          f"events-only corpus), so there are no signals to read; remove "
                          f"{SIGNALS_FILE} or list its channels in field 'channels'")
    if signals and (path / SIGNALS_FILE).is_file():
        recordings = _read_signals(path, channels)
        lengths = {k: r.n_frames for k, r in recordings.items()}
        _check_events(events, instruments, lengths, lambda i: f"{path / EVENTS_FILE}: line {lines[i]}")
    return Corpus(rate_hz, channels, instruments, events, recordings)


# --------------------------------------------------------------------------- saving
def save_corpus(corpus: Corpus, path: str | Path, *, float_format: str | None = None) -> None:
    """Write ``corpus`` as a corpus directory (created if missing); validates first.

    ``signals.csv`` is written only when the corpus has recordings (an older one in the directory
    is removed). Values are written exactly by default (the shortest text that reads back as the
    same float64); ``float_format``, a printf float format such as ``"%.7g"``, writes smaller
    files that round what it cannot hold. NaN is written as an empty field.
    """
    corpus.validate()
    if float_format is not None and not (isinstance(float_format, str)
                                         and re.fullmatch(r"%[-+ 0#]*\d*(\.\d+)?[eEfFgG]", float_format)):
        raise InputError(f"save_corpus: float_format must be a printf float format such as "
                         f"'%.7g', got {float_format!r}")
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    rate = corpus.rate_hz  # a numpy scalar passes validate() but is no JSON number
    meta = {"rate_hz": rate.item() if isinstance(rate, np.generic) else rate,
            "channels": list(corpus.channels),
            "instruments": list(corpus.instruments)}
    (path / META_FILE).write_text(json.dumps(meta, indent=1) + "\n", encoding="utf-8")
    with open(path / EVENTS_FILE, "w", newline="", encoding="utf-8") as fh:
        fh.write(",".join(EVENT_COLUMNS) + "\n")
        for e in corpus.events:
            fh.write(f"{e.subject},{int(e.trial)},{int(e.start)},{int(e.end)},{e.label},"
                     f"{e.instrument or ''}\n")
    if not corpus.recordings:
        (path / SIGNALS_FILE).unlink(missing_ok=True)  # else a re-save kept the old recordings
        return
    if float_format is None:  # repr: the shortest text float() reads back as the same value
        def text(row: list) -> str:
            return ",".join(map(repr, row))
    else:
        row_fmt = ",".join([float_format] * len(corpus.channels))

        def text(row: list) -> str:
            return row_fmt % tuple(row)
    with open(path / SIGNALS_FILE, "w", encoding="utf-8") as fh:
        fh.write(",".join(list(SIGNAL_KEY_COLUMNS) + list(corpus.channels)) + "\n")
        for (subject, trial), rec in corpus.recordings.items():
            prefix = f"{subject},{int(trial)},"
            values = rec.signals.astype(np.float64, copy=False).tolist()
            rows = "\n".join(f"{prefix}{t}," + text(r) for t, r in enumerate(values))
            # numbers never start with "nan" and the subject is not preceded by a comma
            fh.write(rows.replace(",nan", ",") + "\n")
