"""Speed of the spiking-network engine against Brian2 (issue 2, section 4).

Same network (``SNNConfig()``, seed 0: 250 Izhikevich neurons, 25 synapses each, delays 1-20
ms) and the same input for every engine:

(a) plastic simulation, pair STDP on, 900 s simulated: 8 stimuli of 250 ms (one random neuron
    stimulated per ms) presented 3600 times in the engine's random repeated order;
(b) frozen inference of 256 stimuli x 250 ms, each from the same initial state: the engine runs
    them as one parallel batch; Brian2 runs 256 independent copies of the network side by side
    in one group (its fastest way to run a batch; separate ``run()`` calls pay set-up each).

Brian2 runs in subprocesses (one per target): the ``cython`` runtime target (its compilation
happens in a first ``run(0 ms)``, reported as build) and the ``cpp_standalone`` device (C++
generation and compilation reported as build; run = the binary's wall time, with Brian2's own
in-simulation timer beside it), both single-threaded as by default (Brian2's OpenMP option
was tried and is many times slower on a loaded 2-core machine: its threads meet at barriers
every step). Engine timings: wall clock after a warm-up call that loads the numba cache,
median and best of repeats, and CPU time; (b) is timed with numba's default threading layer
and with ``NUMBA_THREADING_LAYER=workqueue``.

    python benchmarks/snn_speed.py            # full run, writes benchmarks/results/snn_speed.*
    python benchmarks/snn_speed.py --quick    # 20 s plastic, 32 inputs: a smoke run
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

from ornurse.commands import positive_int
from ttsnet.snn import SNNConfig, SpikingNetwork, presentation_order

RESULTS = Path(__file__).resolve().parent / "results"
N_STIMULI = 8
PER_MS = 1  # stimulated neurons per ms
SEED = 0


def stimuli(n: int, t_ms: int, seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    times = np.repeat(np.arange(t_ms), PER_MS)
    return [np.stack([times, rng.integers(0, 250, times.size)], 1).astype(np.int32)
            for _ in range(n)]


def plastic_events(n_presentations: int, t_ms: int) -> tuple[np.ndarray, np.ndarray]:
    """The global (time, neuron) events the engine's train() presents, for Brian2."""
    stims = stimuli(N_STIMULI, t_ms, seed=1)
    order = presentation_order(N_STIMULI, n_presentations, np.random.default_rng([SEED, 1]))
    events = np.concatenate([stims[k] + [p * t_ms, 0] for p, k in enumerate(order)])
    return events[:, 0], events[:, 1]


def batch_events(n_inputs: int, t_ms: int, n_neurons: int) -> tuple[np.ndarray, np.ndarray]:
    """Input k on copy k of the network (neurons offset by k * N), for Brian2."""
    stims = stimuli(n_inputs, t_ms, seed=2)
    events = np.concatenate([s + [0, k * n_neurons] for k, s in enumerate(stims)])
    return events[:, 0], events[:, 1]


# --- this engine (also run in its own process, so the threading layer can be chosen) ------------

def engine_worker(case: str, plastic_s: int, n_inputs: int, repeats: int) -> dict:
    cfg = SNNConfig()
    out: dict = {"target": "ttsnet", "case": case}
    if case == "plastic":
        stims = stimuli(N_STIMULI, cfg.t_ms, seed=1)
        n_pres = plastic_s * 1000 // cfg.t_ms
        t0 = time.perf_counter()
        SpikingNetwork.build(cfg, seed=SEED).train(stims, n_presentations=2)
        out["warmup_s"] = time.perf_counter() - t0
        walls, cpus = [], []
        for _ in range(repeats):
            net = SpikingNetwork.build(cfg, seed=SEED)
            t0, c0 = time.perf_counter(), time.process_time()
            log = net.train(stims, n_presentations=n_pres, snapshot_every=4)
            walls.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
        out.update(spikes=log.n_spikes,
                   weight_change_norm_per_s_last=float(log.weight_change_norm[-1]),
                   mean_exc_weight=float(net.weights[:cfg.n_exc].mean()), threads=1)
    else:
        net = SpikingNetwork.build(cfg, seed=SEED)
        batch = stimuli(n_inputs, cfg.t_ms, seed=2)
        t0 = time.perf_counter()
        net.simulate(batch[:2])
        out["warmup_s"] = time.perf_counter() - t0
        walls, cpus = [], []
        for _ in range(repeats * 3):
            t0, c0 = time.perf_counter(), time.process_time()
            res = net.simulate(batch)
            walls.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
        out.update(spikes=int(res.counts().sum()), spikes_per_input=res.counts().tolist(),
                   rate_hz=float(res.counts().mean() / cfg.n_neurons / (cfg.t_ms / 1000)),
                   threads=numba.get_num_threads())
    out.update(wall_s=walls, run_s=statistics.median(walls), best_s=min(walls),
               cpu_s=statistics.median(cpus), threading_layer=os.environ.get(
                   "NUMBA_THREADING_LAYER", "default"))
    if case == "inference" and walls:
        out["threading_layer_used"] = numba.threading_layer()
    return out


# --- Brian2 workers (run in their own process) --------------------------------------------------

def brian2_worker(target: str, case: str, plastic_s: int, n_inputs: int) -> dict:
    import brian2 as b2

    from ttsnet import snn_brian2

    b2.prefs.logging.console_log_level = "WARNING"
    cfg = SNNConfig()
    net = SpikingNetwork.build(cfg, seed=SEED)
    if case == "plastic":
        duration = plastic_s * 1000
        times, neurons = plastic_events(duration // cfg.t_ms, cfg.t_ms)
        kwargs = {"plastic": True, "n_copies": 1, "record": False}
    else:
        duration = cfg.t_ms
        times, neurons = batch_events(n_inputs, cfg.t_ms, net.n_neurons)
        kwargs = {"plastic": False, "n_copies": n_inputs, "record": True}
    out: dict = {"target": target, "case": case}
    if target == "cython":
        b2.prefs.codegen.target = "cython"
        t0 = time.perf_counter()
        model = snn_brian2.build(net, times, neurons, **kwargs)
        model.run(0)  # code generation and compilation (cached by Brian2 between runs)
        out["build_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        model.run(duration)
        out["run_s"] = time.perf_counter() - t0
    else:
        directory = tempfile.mkdtemp(prefix="snn_speed_cpp_")
        b2.set_device("cpp_standalone", directory=directory, build_on_run=False)
        t0 = time.perf_counter()
        model = snn_brian2.build(net, times, neurons, **kwargs)
        model.run(duration)
        b2.device.build(directory=directory, compile=True, run=False)
        out["build_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        b2.device.run(directory=directory)
        out["run_s"] = time.perf_counter() - t0
        out["brian2_internal_run_s"] = float(b2.device._last_run_time)
    counts = np.asarray(model.spikes.count[:])
    out["spikes"] = int(counts.sum())
    if case == "inference":
        out["spikes_per_input"] = counts.reshape(n_inputs, -1).sum(axis=1).tolist()
    return out


def run_worker(target: str, case: str, plastic_s: int, n_inputs: int, repeats: int,
               env: dict | None = None) -> dict:
    cmd = [sys.executable, __file__, "--worker", target, case, "--plastic-s", str(plastic_s),
           "--inputs", str(n_inputs), "--repeats", str(repeats)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=1800,
                          env={**os.environ, **(env or {})})
    if proc.returncode != 0:
        return {"target": target, "case": case, "error": proc.stderr.strip().splitlines()[-1:]}
    return json.loads(proc.stdout.strip().splitlines()[-1])


# --- report --------------------------------------------------------------------------------------

def table(res: dict) -> str:
    sim_s, n_in = res["plastic_s"], res["inputs"]
    steps = n_in * 250
    rows = ["| case | engine | build s | run s, wall (median) | x real time | "
            "network-steps/s | run time / ttsnet |", "|---|---|---|---|---|---|---|"]
    for case, label in (("plastic", f"(a) {sim_s} s plastic"),
                        ("inference", f"(b) {n_in} x 250 ms frozen")):
        ours = res["runs"][f"ttsnet/{case}"]
        for key, d in res["runs"].items():
            if not key.endswith("/" + case):
                continue
            name = key.split("/")[0]
            if "run_s" not in d:
                rows.append(f"| {label} | {name} | failed: {d.get('error')} | | | | |")
                continue
            if name.startswith("ttsnet"):
                layer = f", {d['threading_layer_used']}" if "threading_layer_used" in d else ""
                plural = "s" if d["threads"] > 1 else ""
                desc = f"ttsnet numba, {d['threads']} thread{plural}{layer}"
                build = f"{d['warmup_s']:.2f} (cache load)"
                run = f"{d['run_s']:.4f} (best {d['best_s']:.4f}, cpu {d['cpu_s']:.4f})"
            else:
                desc = f"Brian2 {name}, 1 thread"
                build = f"{d['build_s']:.2f}"
                run = f"{d['run_s']:.3f}"
                if "brian2_internal_run_s" in d:
                    run += f" (in-sim {d['brian2_internal_run_s']:.3f})"
            total = sim_s * 1000 if case == "plastic" else steps
            rows.append(f"| {label} | {desc} | {build} | {run} | "
                        f"{total / 1000 / d['run_s']:.0f} | {total / d['run_s'] / 1e6:.2f} M | "
                        f"{d['run_s'] / ours['run_s']:.1f} |")
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="20 s plastic, 32 inputs")
    parser.add_argument("--no-brian2", action="store_true", help="time this engine only")
    parser.add_argument("--repeats", type=positive_int, default=3)
    parser.add_argument("--plastic-s", type=positive_int, default=None)
    parser.add_argument("--inputs", type=positive_int, default=None)
    parser.add_argument("--worker", nargs=2, metavar=("TARGET", "CASE"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    plastic_s = args.plastic_s or (20 if args.quick else 900)
    n_inputs = args.inputs or (32 if args.quick else 256)
    if args.worker:
        target, case = args.worker
        out = (engine_worker(case, plastic_s, n_inputs, args.repeats) if target == "ttsnet"
               else brian2_worker(target, case, plastic_s, n_inputs))
        print(json.dumps(out))
        return 0

    load = os.getloadavg()[0]
    res = {"command": "python benchmarks/snn_speed.py" + (" --quick" if args.quick else ""),
           "plastic_s": plastic_s, "inputs": n_inputs, "stimulated_neurons_per_ms": PER_MS,
           "cpu": platform.processor() or platform.machine(), "cores": os.cpu_count(),
           "load_avg_1min_at_start": load, "runs": {}}
    jobs = [("ttsnet", case, None) for case in ("plastic", "inference")]
    jobs.append(("ttsnet-workqueue", "inference", {"NUMBA_THREADING_LAYER": "workqueue"}))
    if not args.no_brian2:
        jobs += [(tgt, case, None) for tgt in ("cython", "cpp_standalone")
                 for case in ("plastic", "inference")]
    for name, case, env in jobs:
        print(f"{name} {case} ...", file=sys.stderr, flush=True)
        target = "ttsnet" if name.startswith("ttsnet") else name
        res["runs"][f"{name}/{case}"] = run_worker(target, case, plastic_s, n_inputs,
                                                   args.repeats, env)
    ours = res["runs"]["ttsnet/inference"].get("spikes_per_input")
    for tgt in ("cython", "cpp_standalone"):
        theirs = res["runs"].get(f"{tgt}/inference", {}).get("spikes_per_input")
        if theirs is not None:
            res[f"inference_spike_counts_equal_{tgt}"] = theirs == ours
    res["load_avg_1min_at_end"] = os.getloadavg()[0]
    text = table(res)
    plastic_spikes = " / ".join(str(res["runs"].get(f"{k}/plastic", {}).get("spikes", "n/a"))
                                for k in ("ttsnet", "cython", "cpp_standalone"))
    note = (f"Load average (1 min) {load:.2f} at start, {res['load_avg_1min_at_end']:.2f} at end, "
            f"{os.cpu_count()} cores. Spike counts of (b) per input equal to Brian2 cython / "
            f"cpp_standalone: {res.get('inference_spike_counts_equal_cython')} / "
            f"{res.get('inference_spike_counts_equal_cpp_standalone')}. Total spikes of (a), "
            f"ttsnet / cython / cpp_standalone (float rounding of the STDP traces differs, so "
            f"the chaotic trains drift apart; the totals should stay close): {plastic_spikes}.")
    print(text)
    print(note)
    if not args.quick:
        RESULTS.mkdir(parents=True, exist_ok=True)
        (RESULTS / "snn_speed.json").write_text(json.dumps(res, indent=1))
        (RESULTS / "snn_speed.md").write_text(
            f"Produced by `{res['command']}`\n\n{text}\n\n{note}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
