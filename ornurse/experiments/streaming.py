"""Streaming TTSNet: per-frame latency, memory over a one-hour stream, and detection metrics.

1. Latency: one frame in, p(give) out, on one core (numba set to one thread) with the default
   ten networks; p50 / p99 / max over the stream (target p99 <= 5 ms), beside the model's
   batch ``predict_proba`` timed on the same windows in the same run (and whether both give
   the same p).
2. Memory: the resident set size and Python's traced allocations along an ``--hours`` stream
   (the held-out recordings looped), sampled every simulated 5 minutes.
3. Detection on held-out subjects (each in turn, ``--folds`` of them): at each threshold, the
   seconds before a request ends at which p(give) first reaches it, missed requests, and false
   alarms per minute of operating (keep) time; beside the offline F1(tau) of
   ``fig12.json`` in the output directory when that exists.

Writes ``streaming.{json,md}``.
"""

from __future__ import annotations

import json
import resource
import sys
import time
import tracemalloc
from dataclasses import dataclass, field
from pathlib import Path

import numba
import numpy as np

from ornurse.experiments.corpora import machine
from or_env.surgeon import default_corpus
from ttsnet.checks import is_real
from ttsnet.loso import run_folds, split_subjects
from ttsnet.sklearn_api import give_column
from ttsnet.streaming import StreamingConfig, StreamingPredictor, detection_metrics

THRESHOLDS = (0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)


def rss_mib() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * resource.getpagesize() / 2**20


def _stream_fold(corpus, held_out: str, presentations: int):
    """Train on the other subjects, stream the held-out recordings frame by frame on one core:
    (detection rows, per-frame latencies in s, the predictor, the held-out recording keys)."""
    others, _ = split_subjects(corpus.subjects, held_out)
    t0 = time.perf_counter()
    predictor = StreamingPredictor.fit(corpus, others, StreamingConfig(),
                                       n_presentations=presentations, random_state=0)
    train_s = time.perf_counter() - t0
    keys = sorted(k for k in corpus.recordings if k[0] == held_out)
    numba.set_num_threads(1)
    probabilities, latencies, batch, same = {}, [], [], 0
    give = give_column(predictor.model.classes_)
    for key in keys:
        predictor.reset()
        p = np.empty(corpus.recordings[key].n_frames)
        for t, frame in enumerate(corpus.recordings[key].signals):
            start = time.perf_counter()
            p[t] = predictor.step(frame)
            latencies.append(time.perf_counter() - start)
            # the peer: the model's batch predict_proba on the same window
            window = [predictor.window()]
            start = time.perf_counter()
            same += predictor.model.predict_proba(window)[0, give] == p[t]
            batch.append(time.perf_counter() - start)
        probabilities[key] = p
    events = [e for e in corpus.events if e.subject == held_out]
    rows = [{"subject": held_out, "train_s": train_s, **row}
            for row in detection_metrics(probabilities, events, THRESHOLDS, corpus.rate_hz)]
    print(f"fold {held_out}: trained in {train_s:.0f} s", flush=True)
    return rows, (latencies, batch, same), predictor, keys


@dataclass(frozen=True)
class StreamingBenchConfig:
    quick: bool = field(default=False, metadata={"help": "1 fold, 300 presentations, a 2-minute stream"})
    folds: int = field(default=2, metadata={"help": "held-out subjects", "min": 1, "quick": True})
    hours: float = field(default=1.0, metadata={"help": "length of the memory stream (h)",
                                                "above": 0, "quick": True})
    presentations: int = field(default=3600, metadata={"help": "STDP presentations per network",
                                                       "min": 1, "quick": True})
    seed: int = field(default=0, metadata={"help": "corpus seed", "min": 0})


CONFIG = StreamingBenchConfig


def run_streaming(config: StreamingBenchConfig = StreamingBenchConfig()) -> dict:
    folds, hours, presentations = ((1, 2 / 60, 300) if config.quick
                                   else (config.folds, config.hours, config.presentations))
    corpus = default_corpus(config.seed)
    rate = corpus.rate_hz
    folds_out = run_folds(_stream_fold, corpus, corpus.subjects[:folds], presentations)
    rows = [row for fold_rows, _, _, _ in folds_out for row in fold_rows]
    lat_all = [x for _, (lat, _, _), _, _ in folds_out for x in lat]
    batch_all = [x for _, (_, lat, _), _, _ in folds_out for x in lat]
    same = sum(n for _, (_, _, n), _, _ in folds_out)
    _, _, predictor, keys = folds_out[-1]
    memory = []

    # memory over a long stream: loop the last fold's recordings
    frames = np.concatenate([corpus.recordings[k].signals for k in keys])
    n_frames = int(hours * 3600 * rate)
    every = int(5 * 60 * rate)
    tracemalloc.start()
    predictor.reset()
    start = time.perf_counter()
    for t in range(n_frames):
        predictor.step(frames[t % len(frames)])
        if t % every == 0 or t == n_frames - 1:
            memory.append({"stream_s": t / rate, "rss_mib": rss_mib(),
                           "traced_mib": tracemalloc.get_traced_memory()[0] / 2**20})
    stream_wall = time.perf_counter() - start
    tracemalloc.stop()

    def percentiles(seconds):
        ms = np.array(seconds) * 1e3
        return {"p50": float(np.percentile(ms, 50)), "p99": float(np.percentile(ms, 99)),
                "max": float(ms.max()), "frames": int(ms.size), "threads": 1}

    summary = {}
    for h in THRESHOLDS:
        sel = [r for r in rows if r["threshold"] == h]
        leads = [r["lead_s_mean"] for r in sel if r["lead_s_mean"] is not None]
        summary[f"{h:.1f}"] = {
            "lead_s_mean": float(np.mean(leads)) if leads else None,
            "missed_fraction": sum(r["missed"] for r in sel) / max(sum(r["requests"] for r in sel), 1),
            "false_alarms_per_min": float(np.mean([r["false_alarms_per_min"] for r in sel])),
            "keep_time_above": float(np.mean([r["keep_time_above"] for r in sel])),
        }
    return {"latency_ms": percentiles(lat_all), "batch_latency_ms": percentiles(batch_all),
            "identical_to_batch": same / len(lat_all),
            "memory": memory, "stream_hours": hours, "stream_frames": n_frames,
            "stream_wall_s": stream_wall, "detection": summary, "per_fold": rows,
            "presentations": presentations, "folds": folds, "machine": machine()}


def _offline_f1(fig12: Path) -> dict | None:
    """The batch SVM's F1 curve from a Fig. 12 result beside this one, for comparison; None when
    there is none or it is unreadable (said on stderr: the streaming results, measured at
    length, are written all the same)."""
    if not fig12.exists():
        return None
    try:
        f1 = json.loads(fig12.read_text(encoding="utf-8"))["curves"]["svm"]["f1"]
        if isinstance(f1, dict) and all(is_real(v) for v in f1.values()):
            return f1
        why = f"curves.svm.f1 is {f1!r:.60}, not an object of F1 values by tau"
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError) as err:
        why = f"{type(err).__name__}: {err}"
    print(f"note: {fig12}: no offline SVM F1 to compare with ({why})", file=sys.stderr)
    return None


def write_streaming(results: dict, directory: Path) -> list[Path]:
    result = dict(results)
    result["offline_f1_svm"] = offline = _offline_f1(directory / "fig12.json")
    memory, summary = result["memory"], result["detection"]
    command = result.get("command", "")
    directory.mkdir(parents=True, exist_ok=True)
    json_path, md_path = directory / "streaming.json", directory / "streaming.md"
    json_path.write_text(json.dumps(result, indent=2))
    lat = result["latency_ms"]
    lines = [f"Produced by `{command}`: {result['folds']} held-out subject(s), streaming TTSNet of 10 networks x "
             f"{result['presentations']} presentations trained on the others.", "",
             f"Latency per frame on one core: p50 {lat['p50']:.2f} ms, "
             f"p99 {lat['p99']:.2f} ms, max {lat['max']:.1f} ms "
             f"over {lat['frames']} frames (target p99 <= 5 ms).", "",
             *_batch_lines(result), ""]
    lines += [
             f"Memory over a {result['stream_hours']:g} h stream ({result['stream_frames']} frames, "
             f"{result['stream_wall_s']:.0f} s wall): "
             f"RSS {memory[0]['rss_mib']:.1f} -> {memory[-1]['rss_mib']:.1f} MiB, traced Python allocations "
             f"{memory[0]['traced_mib']:.2f} -> {memory[-1]['traced_mib']:.2f} MiB.", "",
             "A false alarm is an onset of p(give) >= threshold inside an annotated keep (operating) event; "
             "at low thresholds p stays above for long runs, which count once, so onsets are not monotonic "
             "in the threshold; the time above it is.", "",
             "| threshold | first detection before request end (s, mean) | missed requests "
             "| false alarms / min of operating | operating time above threshold |",
             "|---|---|---|---|---|"]
    for h, s in summary.items():
        lead = "" if s["lead_s_mean"] is None else f"{s['lead_s_mean']:.2f}"
        lines.append(f"| {h} | {lead} | {s['missed_fraction']:.0%} | {s['false_alarms_per_min']:.1f} "
                     f"| {s['keep_time_above']:.0%} |")
    if offline:
        lines += ["", "Offline F1(tau) of the event classifier (fig12, SVM): "
                  + ", ".join(f"{k}: {v:.3f}" for k, v in offline.items())]
    md_path.write_text("\n".join(lines) + "\n")
    return [json_path, md_path]


def _batch_lines(result: dict) -> list[str]:
    """The side-by-side line: the window scorer against the model's batch path on the same
    windows, in the same run (absent from results written before it was measured)."""
    if "batch_latency_ms" not in result:
        return []
    lat, batch = result["latency_ms"], result["batch_latency_ms"]
    return [f"The same windows through the model's batch `predict_proba`, in the same run: p50 "
            f"{batch['p50']:.2f} ms, p99 {batch['p99']:.2f} ms, max {batch['max']:.1f} ms; the "
            f"streaming predictor's window scorer is {batch['p50'] / lat['p50']:.1f}x faster at "
            f"p50 and {batch['p99'] / lat['p99']:.1f}x at p99, and gives the same p(give) on "
            f"{result['identical_to_batch']:.1%} of the frames."]
