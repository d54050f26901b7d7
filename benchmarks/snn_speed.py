"""Speed of the spiking-network engine against Brian2 (issue 2, section 4).

Same network (``SNNConfig()``, seed 0: 250 Izhikevich neurons, 25 synapses each, delays 1-20
ms) and the same input for every engine:

(a) plastic simulation, pair STDP on, 900 s simulated: 8 stimuli of 250 ms (one random neuron
    stimulated per ms) presented 3600 times in the engine's random repeated order;
(b) frozen inference of 256 stimuli x 250 ms, each from the same initial state: the engine runs
    them as one parallel batch; Brian2 runs 256 independent copies of the network side by side
    in one group (its fastest way to run a batch; separate ``run()`` calls pay set-up each).

Brian2 runs in subprocesses (one per target and round): the ``cython`` runtime target (its
compilation happens in a first ``run(0 ms)``, reported as build) and the ``cpp_standalone``
device (C++ generation and compilation reported as build), single-threaded and, for (b), also
with its OpenMP option on 2 threads. What is compared is the simulation alone: for
``cpp_standalone`` Brian2's own in-simulation timer (the binary's wall time, which adds loading
its arrays, creating the synapses and writing results, is shown beside it), for ``cython`` the
``run()`` call, for this engine the ``train`` / ``simulate`` call (the network built before the
timer). Each ratio sets an engine beside this engine on as many threads: (b) times this engine
on 1 thread (``NUMBA_NUM_THREADS=1``) and on 2 (numba's default threading layer and
``NUMBA_THREADING_LAYER=workqueue``).

Every engine is timed in ``--rounds`` interleaved rounds (each round runs every job once, in the
same order), so a change of the machine's load reaches all of them; the table gives the median
over the rounds and its range. This engine's value in a round is the median of ``--repeats``
runs after a warm-up call; its build column gives that warm-up (numba's cache load) and the
first call with an empty numba cache (its JIT compilation), measured once.

    python benchmarks/snn_speed.py            # full run, writes benchmarks/results/snn_speed.*
    python benchmarks/snn_speed.py --quick    # 20 s plastic, 32 inputs, 1 round: a smoke run
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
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
    out.update(wall_s=walls, run_s=statistics.median(walls), sim_s=statistics.median(walls),
               best_s=min(walls),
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
    threads = BRIAN2_TARGETS[target]
    out: dict = {"target": target, "case": case, "threads": threads}
    if target == "cython":
        b2.prefs.codegen.target = "cython"
        t0 = time.perf_counter()
        model = snn_brian2.build(net, times, neurons, **kwargs)
        model.run(0)  # code generation and compilation (cached by Brian2 between runs)
        out["build_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        model.run(duration)
        out["run_s"] = out["sim_s"] = time.perf_counter() - t0
        counts = np.asarray(model.spikes.count[:])
    else:
        directory = tempfile.mkdtemp(prefix="snn_speed_cpp_")
        try:
            b2.set_device("cpp_standalone", directory=directory, build_on_run=False)
            b2.prefs.devices.cpp_standalone.openmp_threads = threads if threads > 1 else 0
            t0 = time.perf_counter()
            model = snn_brian2.build(net, times, neurons, **kwargs)
            model.run(duration)
            b2.device.build(directory=directory, compile=True, run=False)
            out["build_s"] = time.perf_counter() - t0
            t0 = time.perf_counter()
            b2.device.run(directory=directory)
            out["run_s"] = time.perf_counter() - t0  # the binary: loading, synapses, run, writing
            out["sim_s"] = float(b2.device._last_run_time)  # Brian2's own timer of the run
            counts = np.asarray(model.spikes.count[:])
        finally:  # about 85 MB of generated code and results a run
            shutil.rmtree(directory, ignore_errors=True)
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

def summarise(rounds: list[dict]) -> dict:
    """One job over its rounds: the last round's details, the medians and ranges of its times."""
    ok = [r for r in rounds if "error" not in r]
    if not ok:
        return rounds[-1]
    out = dict(ok[-1])
    for key in ("run_s", "sim_s", "cpu_s", "build_s", "warmup_s"):
        values = [r[key] for r in ok if key in r]
        if values:
            out[key] = statistics.median(values)
            out[key + "_range"] = [min(values), max(values)]
    out["rounds"] = len(ok)
    return out


def _peer(res: dict, case: str, threads: int) -> dict | None:
    """This engine's job of ``case`` on ``threads`` threads, the ratio's reference."""
    for key, d in res["runs"].items():
        if key.endswith("/" + case) and key.startswith("ttsnet") and d.get("threads") == threads \
                and d.get("threading_layer", "default") == "default" and "sim_s" in d:
            return d
    return None


def table(res: dict) -> str:
    sim_s, n_in = res["plastic_s"], res["inputs"]
    steps = n_in * 250
    rows = ["| case | engine | threads | build s | simulation s (median [range]) | x real time | "
            "network-steps/s | simulation time / ttsnet on as many threads |",
            "|---|---|---|---|---|---|---|---|"]
    for case, label in (("plastic", f"(a) {sim_s} s plastic"),
                        ("inference", f"(b) {n_in} x 250 ms frozen")):
        for key, d in res["runs"].items():
            if not key.endswith("/" + case):
                continue
            name = key.split("/")[0]
            if "sim_s" not in d:
                rows.append(f"| {label} | {name} | | failed: {d.get('error')} | | | | |")
                continue
            lo, hi = d["sim_s_range"]
            run = f"{d['sim_s']:.4f} [{lo:.4f}-{hi:.4f}]"
            if name.startswith("ttsnet"):
                layer = f", {d['threading_layer_used']}" if "threading_layer_used" in d else ""
                desc = f"ttsnet numba{layer}"
                cold = res.get("cold_compile_s", {}).get(case)
                build = f"{d['warmup_s']:.2f} cached" + (f", {cold:.2f} JIT" if cold else "")
                run += f" (cpu {d['cpu_s']:.4f})"
            else:
                desc = f"Brian2 {name.split('-')[0]}"
                build = f"{d['build_s']:.2f}"
                if d["sim_s"] != d["run_s"]:
                    run += f" (binary wall {d['run_s']:.3f})"
            peer = _peer(res, case, d["threads"])
            ratio = f"{d['sim_s'] / peer['sim_s']:.1f}" if peer else ""
            total = sim_s * 1000 if case == "plastic" else steps
            rows.append(f"| {label} | {desc} | {d['threads']} | {build} | {run} | "
                        f"{total / 1000 / d['sim_s']:.0f} | {total / d['sim_s'] / 1e6:.2f} M | "
                        f"{ratio} |")
    return "\n".join(rows)


# Brian2's targets and their threads (OpenMP on 2 for the batch, beside this engine's 2 threads)
BRIAN2_TARGETS = {"cython": 1, "cpp_standalone": 1, "cpp_standalone-omp2": 2}


def jobs_of(with_brian2: bool) -> list[tuple[str, str, dict | None]]:
    """(name, case, environment) of every job of one round, in the order they run."""
    one = {"NUMBA_NUM_THREADS": "1"}
    jobs = [("ttsnet", "plastic", one)]
    if with_brian2:
        jobs += [("cpp_standalone", "plastic", None), ("cython", "plastic", None)]
    jobs += [("ttsnet-1", "inference", one), ("ttsnet", "inference", None),
             ("ttsnet-workqueue", "inference", {"NUMBA_THREADING_LAYER": "workqueue"})]
    if with_brian2:
        jobs += [(name, "inference", None) for name in BRIAN2_TARGETS]
    return jobs


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="20 s plastic, 32 inputs, 1 round")
    parser.add_argument("--no-brian2", action="store_true", help="time this engine only")
    parser.add_argument("--repeats", type=positive_int, default=3,
                        help="this engine's runs in one round (the median counts)")
    parser.add_argument("--rounds", type=positive_int, default=None,
                        help="interleaved rounds of every job (default 3, --quick 1)")
    parser.add_argument("--plastic-s", type=positive_int, default=None)
    parser.add_argument("--inputs", type=positive_int, default=None)
    parser.add_argument("--worker", nargs=2, metavar=("TARGET", "CASE"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    plastic_s = args.plastic_s or (20 if args.quick else 900)
    n_inputs = args.inputs or (32 if args.quick else 256)
    rounds = args.rounds or (1 if args.quick else 3)
    if args.worker:
        target, case = args.worker
        out = (engine_worker(case, plastic_s, n_inputs, args.repeats) if target == "ttsnet"
               else brian2_worker(target, case, plastic_s, n_inputs))
        print(json.dumps(out))
        return 0

    load = os.getloadavg()[0]
    command = "python benchmarks/snn_speed.py" + (" --quick" if args.quick else "")
    res = {"command": command, "plastic_s": plastic_s, "inputs": n_inputs, "rounds": rounds,
           "repeats": args.repeats, "stimulated_neurons_per_ms": PER_MS,
           "cpu": platform.processor() or platform.machine(), "cores": os.cpu_count(),
           "load_avg_1min_at_start": load, "runs": {}, "cold_compile_s": {}}
    with tempfile.TemporaryDirectory(prefix="snn_speed_numba_") as empty:  # no cached kernels
        for case in ("plastic", "inference"):
            print(f"ttsnet {case}, empty numba cache ...", file=sys.stderr, flush=True)
            cold = run_worker("ttsnet", case, plastic_s, n_inputs, 1, {"NUMBA_CACHE_DIR": empty})
            res["cold_compile_s"][case] = cold.get("warmup_s")
    per_round: dict[str, list[dict]] = {}
    for r in range(rounds):
        for name, case, env in jobs_of(not args.no_brian2):
            print(f"round {r + 1}/{rounds}: {name} {case} ...", file=sys.stderr, flush=True)
            target = "ttsnet" if name.startswith("ttsnet") else name
            per_round.setdefault(f"{name}/{case}", []).append(
                run_worker(target, case, plastic_s, n_inputs, args.repeats, env))
    res["runs"] = {key: summarise(values) for key, values in per_round.items()}
    ours = res["runs"]["ttsnet/inference"].get("spikes_per_input")
    for tgt in BRIAN2_TARGETS:
        theirs = res["runs"].get(f"{tgt}/inference", {}).get("spikes_per_input")
        if theirs is not None:
            res[f"inference_spike_counts_equal_{tgt}"] = theirs == ours
    res["load_avg_1min_at_end"] = os.getloadavg()[0]
    text = table(res)
    plastic_spikes = " / ".join(str(res["runs"].get(f"{k}/plastic", {}).get("spikes", "n/a"))
                                for k in ("ttsnet", "cython", "cpp_standalone"))
    equal = " / ".join(str(res.get(f"inference_spike_counts_equal_{t}")) for t in BRIAN2_TARGETS)
    note = (f"{rounds} interleaved round(s), {args.repeats} runs of this engine in each. Load "
            f"average (1 min) {load:.2f} at start, {res['load_avg_1min_at_end']:.2f} at end, "
            f"{os.cpu_count()} cores. Spike counts of (b) per input equal to Brian2 "
            f"{' / '.join(BRIAN2_TARGETS)}: {equal}. Total spikes of (a), ttsnet / cython / "
            f"cpp_standalone (float rounding of the STDP traces differs, so the chaotic trains "
            f"drift apart; the totals should stay close): {plastic_spikes}.")
    print(text)
    print(note)
    if not args.quick:
        RESULTS.mkdir(parents=True, exist_ok=True)
        (RESULTS / "snn_speed.json").write_text(json.dumps(res, indent=1))
        (RESULTS / "snn_speed.md").write_text(f"Produced by `{command}`\n\n{text}\n\n{note}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
