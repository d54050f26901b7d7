"""Does STDP converge? The weights of one fold's TTSNet after training, per STDP rule (issue 11).

    python benchmarks/stdp_convergence.py [--corpus DIR] [--held-out S01]

Trains the TTSNet of one leave-one-subject-out fold with the full protocol's settings
(``ttsnet.evaluate.EvalConfig``: 20 networks x 3600 presentations of 250 ms), once with the
paper's pair rule and once with Izhikevich's reference rule (``stdp_rule``), and reports per
rule: the 2-norm of the weight change per 1 s of training over its last 4 s (the paper's Fig. 8
settles near 0.75), the share of excitatory weights at 0 and at ``w_max``, and the firing rate
during training. Writes benchmarks/results/stdp_convergence.{json,md}.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from ornurse.experiments.corpora import experiment_corpus
from ttsnet.evaluate import EvalConfig, FoldContext, fold_data
from ttsnet.snn import STDP_RULES

RESULTS = Path(__file__).resolve().parent / "results"
LAST_SNAPSHOTS = 4  # snapshots are 1 s apart (4 presentations of 250 ms)


def measure(corpus, held_out: str, rule: str) -> dict:
    config = EvalConfig(stdp_rule=rule)
    model = FoldContext(fold_data(corpus, held_out, config.lead_in), config).ttsnet()
    last = [float(log.weight_change_norm[-LAST_SNAPSHOTS:].mean()) for log in model.training_logs_]
    cfg = model.networks_[0].config
    w = np.concatenate([net.weights[:cfg.n_exc].ravel() for net in model.networks_])
    seconds = model.n_presentations * cfg.t_ms / 1000.0
    rates = [log.n_spikes / (cfg.n_neurons * seconds) for log in model.training_logs_]
    return {"rule": rule, "weight_change_per_s_at_end": last,
            "weights_at_zero": float(np.mean(w <= 1e-6)),
            "weights_at_max": float(np.mean(w >= cfg.w_max - 1e-6)),
            "rate_hz": rates}


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--corpus", type=Path, default=None)
    ap.add_argument("--held-out", default="S01")
    args = ap.parse_args(argv)
    start = time.perf_counter()
    corpus, note = experiment_corpus(args.corpus, 0)
    rows = [measure(corpus, args.held_out, rule) for rule in STDP_RULES]
    result = {"corpus": note, "held_out": args.held_out, "rules": rows,
              "runtime_s": time.perf_counter() - start}
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "stdp_convergence.json").write_text(json.dumps(result, indent=2) + "\n")
    lines = [f"`python benchmarks/stdp_convergence.py{''.join(' ' + a for a in argv)}`", "",
             f"{note}; the TTSNet of the fold holding out {args.held_out}, full settings, "
             f"{len(rows[0]['rate_hz'])} networks; {result['runtime_s']:.0f} s. The weight change "
             f"is the 2-norm per 1 s of training, averaged over the last {LAST_SNAPSHOTS} s "
             "(range over the networks, median); the paper's Fig. 8 settles near 0.75.", "",
             "| STDP rule | weight change per 1 s at the end | excitatory weights at 0 | at w_max | "
             "firing rate during training (Hz) |", "|---|---|---|---|---|"]
    for r in rows:
        c = r["weight_change_per_s_at_end"]
        lines.append(f"| {r['rule']} | {min(c):.2f}-{max(c):.2f} (median {np.median(c):.2f}) | "
                     f"{r['weights_at_zero']:.0%} | {r['weights_at_max']:.0%} | "
                     f"{min(r['rate_hz']):.1f}-{max(r['rate_hz']):.1f} |")
    md = "\n".join(lines) + "\n"
    (RESULTS / "stdp_convergence.md").write_text(md)
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
