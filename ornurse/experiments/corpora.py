"""Where an experiment's corpus comes from, the facts of the machine it ran on, and where its
results go."""

from __future__ import annotations

import hashlib
import json
import os
import platform
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from ttsnet.corpus import Corpus, load_corpus


def experiment_corpus(path: Path | None, seed: int = 0, *, signals: bool = True
                      ) -> tuple[Corpus, str]:
    """The corpus in directory ``path``, or the default synthetic corpus for ``seed``; with a
    one-line description for the results files."""
    if path is not None:
        corpus = load_corpus(path, signals=signals)
        return corpus, (f"corpus {path}: {len(corpus.subjects)} subjects, {len(corpus.events)} "
                        "events")
    from or_env.surgeon import default_corpus

    corpus = default_corpus(seed)
    return corpus, (f"synthetic default corpus (SurgeonConfig(seed={seed}): "
                    f"{len(corpus.subjects)} subjects, {len(corpus.events)} events)")


def subset(corpus: Corpus, subjects: Sequence[str]) -> Corpus:
    """The recordings and events of ``subjects`` only."""
    keep = set(subjects)
    return Corpus(corpus.rate_hz, corpus.channels, corpus.instruments,
                  [e for e in corpus.events if e.subject in keep],
                  {k: r for k, r in corpus.recordings.items() if k[0] in keep})


def fingerprint(corpus: Corpus) -> str:
    """A digest of the corpus's content (events and signals), for cache keys."""
    h = hashlib.sha256(json.dumps([corpus.rate_hz, list(corpus.channels), list(corpus.instruments)]).encode())
    for e in sorted(corpus.events, key=lambda e: (e.subject, e.trial, e.start)):
        h.update(repr((e.subject, e.trial, e.start, e.end, e.label, e.instrument)).encode())
    for key in sorted(corpus.recordings):
        h.update(repr(key).encode())
        h.update(np.ascontiguousarray(corpus.recordings[key].signals).tobytes())
    return h.hexdigest()[:16]


def machine() -> dict:
    """Cores, 1/15-minute load averages and platform, recorded beside every timing."""
    load1, _, load15 = os.getloadavg()
    return {"cores": os.cpu_count(), "load_1min": round(load1, 2), "load_15min": round(load15, 2),
            "platform": platform.platform()}


def config_record(config) -> dict:
    """An experiment config dataclass as a JSON-able dict (tuples as lists), for its results."""
    return {k: list(v) if isinstance(v, tuple) else v for k, v in vars(config).items()}


TIMER_RESOLUTION_S = 0.01  # below it a process-time reading is noise (and rounds to 0.0)


def growth_exponent(sizes, seconds) -> float | None:
    """The least-squares slope of log(seconds) against log(sizes): 1 is linear growth; None
    with fewer than two sizes, or when a time is below :data:`TIMER_RESOLUTION_S` (too fast to
    time: a slope through it would be fitted to noise)."""
    seconds = np.asarray(seconds, dtype=float)
    if len(sizes) < 2 or seconds.min() < TIMER_RESOLUTION_S:
        return None
    return float(np.polyfit(np.log(np.asarray(sizes, dtype=float)), np.log(seconds), 1)[0])


def write_json_and_markdown(results: dict, directory: Path, stem: str,
                            markdown: Callable[[dict], str]) -> list[Path]:
    """``stem.json`` (the results) and ``stem.md`` (``markdown(results)``) in ``directory``."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = [directory / f"{stem}.json", directory / f"{stem}.md"]
    paths[0].write_text(json.dumps(results, indent=2))
    paths[1].write_text(markdown(results))
    return paths
