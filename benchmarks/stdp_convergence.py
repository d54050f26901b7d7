"""Does STDP converge? The weights of one fold's TTSNet after training, per STDP rule (issue 11).

    python benchmarks/stdp_convergence.py [--corpus DIR] [--held-out S01]

Trains the TTSNet of one leave-one-subject-out fold with the full protocol's settings
(``ttsnet.evaluate.EvalConfig``: 20 networks x 3600 presentations of 250 ms), with the paper's
pair rule and with Izhikevich's reference rule (``stdp_rule``) at the evaluation's stimulus
current, and with the pair rule at the paper's I = 20 (section IV.B), and reports per run: the
2-norm of the weight change per 1 s of training over its last 4 s (the paper's Fig. 8 settles
near 0.75), the share of excitatory weights at 0 and at ``w_max``, the firing rate during
training, and on the held-out subject's events the trained networks' spikes per stimulation
and the share of stimulations that the stimulated neuron answers with a spike within
:data:`ANSWER_MS` (issue 11, item 9: what the network drops of its input). Writes
benchmarks/results/stdp_convergence.{json,md}.
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
import time
from pathlib import Path

import numpy as np

from ornurse.experiments.corpora import experiment_corpus
from ttsnet.evaluate import EvalConfig, FoldContext, fold_data
from ttsnet.snn import STDP_RULES, SNNConfig

RESULTS = Path(__file__).resolve().parent / "results"
LAST_SNAPSHOTS = 4  # snapshots are 1 s apart (4 presentations of 250 ms)
PAPER_I_STIM = SNNConfig().i_stim  # section IV.B
ANSWER_MS = 5  # a stimulated neuron answers when it spikes within this many ms (one frame's 5 ms)


def measure(corpus, held_out: str, rule: str, i_stim: float) -> dict:
    config = EvalConfig(stdp_rule=rule, i_stim=i_stim)
    context = FoldContext(fold_data(corpus, held_out, config.lead_in), config)
    model = context.ttsnet()
    events = context.data.test_context
    spikes, _ = model.responses(events, 1.0)
    # the same model without its networks answers with the stimulus itself
    stimuli, _ = copy.copy(model).set_params(use_network=False).responses(events, 1.0)
    per_stimulation = [float(r.counts().sum() / s.counts().sum()) for r, s in zip(spikes, stimuli)]
    answered = [answered_share(r, s) for r, s in zip(spikes, stimuli)]
    last = [float(log.weight_change_norm[-LAST_SNAPSHOTS:].mean()) for log in model.training_logs_]
    cfg = model.networks_[0].config
    w = np.concatenate([net.weights[:cfg.n_exc].ravel() for net in model.networks_])
    seconds = model.n_presentations * cfg.t_ms / 1000.0
    rates = [log.n_spikes / (cfg.n_neurons * seconds) for log in model.training_logs_]
    return {"rule": rule, "i_stim": i_stim, "weight_change_per_s_at_end": last,
            "weights_at_zero": float(np.mean(w <= 1e-6)),
            "weights_at_max": float(np.mean(w >= cfg.w_max - 1e-6)),
            "rate_hz": rates, "spikes_per_stimulation": per_stimulation,
            "stimulations_answered": answered}


def answered_share(response, stimulus, within_ms: int = ANSWER_MS) -> float:
    """Share of the stimulations (ms, neuron) after which that neuron spikes within
    ``within_ms`` ms: how much of its input a network passes on."""
    hits = total = 0
    span = response.t_ms + within_ms
    for k in range(len(stimulus)):
        t_s, n_s = stimulus.spikes(k)
        t_r, n_r = response.spikes(k)
        keys = np.sort(n_r.astype(np.int64) * span + t_r)
        start = n_s.astype(np.int64) * span + t_s
        hits += int(np.sum(np.searchsorted(keys, start + within_ms) > np.searchsorted(keys, start)))
        total += t_s.size
    return hits / total


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--corpus", type=Path, default=None)
    ap.add_argument("--held-out", default="S01")
    args = ap.parse_args(argv)
    start = time.perf_counter()
    corpus, note = experiment_corpus(args.corpus, 0)
    runs = [(rule, EvalConfig().i_stim) for rule in STDP_RULES] + [("pair", PAPER_I_STIM)]
    rows = [measure(corpus, args.held_out, rule, i_stim) for rule, i_stim in runs]
    result = {"corpus": note, "held_out": args.held_out, "rules": rows,
              "runtime_s": time.perf_counter() - start}
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "stdp_convergence.json").write_text(json.dumps(result, indent=2) + "\n")
    lines = [f"`python benchmarks/stdp_convergence.py{''.join(' ' + a for a in argv)}`", "",
             f"{note}; the TTSNet of the fold holding out {args.held_out}, full settings, "
             f"{len(rows[0]['rate_hz'])} networks; {result['runtime_s']:.0f} s. The weight change "
             f"is the 2-norm per 1 s of training, averaged over the last {LAST_SNAPSHOTS} s "
             "(range over the networks, median); the paper's Fig. 8 settles near 0.75.", "",
             "| STDP rule | stimulus current | weight change per 1 s at the end | excitatory "
             "weights at 0 | at w_max | firing rate during training (Hz) | spikes per "
             f"stimulation (held-out events) | stimulations answered within {ANSWER_MS} ms |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        c = r["weight_change_per_s_at_end"]
        s, a = r["spikes_per_stimulation"], r["stimulations_answered"]
        lines.append(f"| {r['rule']} | {r['i_stim']:g} | {min(c):.2f}-{max(c):.2f} (median "
                     f"{np.median(c):.2f}) | {r['weights_at_zero']:.0%} | "
                     f"{r['weights_at_max']:.0%} | {min(r['rate_hz']):.1f}-{max(r['rate_hz']):.1f} "
                     f"| {min(s):.2f}-{max(s):.2f} | {min(a):.0%}-{max(a):.0%} |")
    md = "\n".join(lines) + "\n"
    (RESULTS / "stdp_convergence.md").write_text(md)
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
