"""Speed of the scrub-nurse environment: env steps/s against raw physics, rendering, IK, ruckig.

    MUJOCO_GL=egl python benchmarks/env_speed.py [--episodes N] [--render-frames N]

Runs full episodes (default: one, subject S01 trial 1) with an oracle policy (it reads
``info["oracle"]`` and fetches the requested instrument about 5 s before each request: a
benchmark, not a policy) twice with the same seed, which gives the same episode:
1. plain, timing the wall clock of every ``env.step``;
2. instrumented: timing every ``mujoco.mj_step`` inside the steps (the same physics sub-steps of
   the same run), every IK solve and every ruckig plan.
The ratio env / physics says what the environment costs on top of the physics alone (target:
at most 2), after a 20-step warm-up (numba loading its compiled kernels is a one-time cost).
The ratio is taken inside the instrumented run, its steps' wall time (less the timers' own
cost per call, measured here) over the physics in them, so that both sides see the machine at
the same moments: this machine's speed drifts by 10-30 % between runs a minute apart, which a
plain run against a separate instrumented run would read as a change in the ratio. The pair is
run ``--repeats`` times and the median ratio is reported with its range.

The peer outside the environment, raw MuJoCo: one more run records the physics state
(``mjSTATE_INTEGRATION``: positions, velocities, controls, mocap bodies, active welds) before
every sub-step of every tenth env step; a plain loop over a fresh ``MjData`` of the same model
then sets each recorded state (not timed) and times one ``mj_step`` from it, the same physics
with nothing between the steps, in every repeat right after its env runs. env / raw MuJoCo
divides the env's time per step by that ``mj_step`` time x the sub-steps per env step. Then ``--render-frames`` frames at 640 x 480 are
rendered offscreen from each camera.
Writes env_speed.{json,md} to ``--out`` (benchmarks/results).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

import or_env.env as env_module
from controllers.ik import ArmIK
from controllers.trajectory import JointTrajectory
from or_env.env import CAMERAS, FETCH0, ScrubNurseEnv
from ornurse.commands import positive_int

RESULTS = Path(__file__).resolve().parent / "results"
LEAD_FRAMES = 100  # the oracle starts a fetch this long (5 s) before the request


def oracle_action(env: ScrubNurseEnv, obs: dict, info: dict) -> int:
    orc = info["oracle"]
    if orc["requested"] and obs["target"] == 0 and orc["frames_to_next_request"] < LEAD_FRAMES:
        return FETCH0 + env.instruments.index(orc["requested"])
    return 0


def run_episode(env: ScrubNurseEnv, seed: int, options: dict) -> tuple[float, int, dict]:
    obs, info = env.reset(seed=seed, options=options)
    wall, steps = 0.0, 0
    while True:
        a = oracle_action(env, obs, info)
        t = time.perf_counter()
        obs, _, term, trunc, info = env.step(a)
        wall += time.perf_counter() - t
        steps += 1
        if term or trunc:
            return wall, steps, info


def timer_overhead(n: int = 200_000) -> float:
    """Seconds a :class:`Timer` adds to each call it wraps (its own clock reads and sums)."""
    def noop():
        return None
    wrapped = Timer(noop)
    t = time.perf_counter()
    for _ in range(n):
        noop()
    bare = time.perf_counter() - t
    t = time.perf_counter()
    for _ in range(n):
        wrapped()
    return max(0.0, (time.perf_counter() - t - bare) / n)


class StateRecorder:
    """Wraps ``mujoco.mj_step``: keeps the integration state before the sub-steps of every
    ``every``-th env step (``substeps`` calls each)."""

    def __init__(self, fn, model: mujoco.MjModel, substeps: int, every: int = 10):
        self.fn, self.substeps, self.every, self.calls = fn, substeps, every, 0
        self.size = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_INTEGRATION)
        self.states: list[np.ndarray] = []

    def __call__(self, m, d):
        if (self.calls // self.substeps) % self.every == 0:
            state = np.empty(self.size)
            mujoco.mj_getState(m, d, state, mujoco.mjtState.mjSTATE_INTEGRATION)
            self.states.append(state)
        self.calls += 1
        return self.fn(m, d)


def raw_mj_step_s(model: mujoco.MjModel, states: list[np.ndarray]) -> float:
    """Mean seconds of one ``mj_step`` from each recorded state, on a fresh ``MjData``."""
    data = mujoco.MjData(model)
    times = np.empty(len(states))
    for k, state in enumerate(states):
        mujoco.mj_setState(model, data, state, mujoco.mjtState.mjSTATE_INTEGRATION)
        t = time.perf_counter()
        mujoco.mj_step(model, data)
        times[k] = time.perf_counter() - t
    return float(times.mean())


class Timer:
    """Wraps a callable, adding its wall time and call count."""

    def __init__(self, fn):
        self.fn, self.total, self.calls = fn, 0.0, 0

    def __call__(self, *args, **kwargs):
        t = time.perf_counter()
        try:
            return self.fn(*args, **kwargs)
        finally:
            self.total += time.perf_counter() - t
            self.calls += 1


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=positive_int, default=1)
    ap.add_argument("--render-frames", type=positive_int, default=40)
    ap.add_argument("--repeats", type=positive_int, default=3)
    ap.add_argument("--out", type=Path, default=RESULTS,
                    help="directory for env_speed.{json,md} (default benchmarks/results)")
    args = ap.parse_args(argv)
    episodes = [(s, {"subject": f"S{1 + s % 12:02d}", "trial": 1 + s % 5})
                for s in range(args.episodes)]

    env = ScrubNurseEnv()
    # warm-up: numba loads its compiled kernels at their first call, once per process
    obs, info = env.reset(seed=0, options=episodes[0][1])
    for _ in range(20):
        obs, _, _, _, info = env.step(oracle_action(env, obs, info))
    step_timer = Timer(mujoco.mj_step)
    solve_timer = Timer(ArmIK.solve)
    plan_timer = Timer(JointTrajectory.plan)
    overhead = timer_overhead()
    recorder = StateRecorder(mujoco.mj_step, env.model, env.frame_skip)
    env_module.mujoco.mj_step = recorder
    try:
        for seed, options in episodes:
            run_episode(env, seed, options)
    finally:
        env_module.mujoco.mj_step = recorder.fn
    ratios, plain_walls, physics, raw, raw_ratios = [], [], [], [], []
    for _ in range(args.repeats):
        plain_wall, plain_steps, summaries = 0.0, 0, []
        for seed, options in episodes:
            w, n, info = run_episode(env, seed, options)
            plain_wall, plain_steps = plain_wall + w, plain_steps + n
            summaries.append(info["episode_requests"])
        before = step_timer.total, step_timer.calls, solve_timer.calls, plan_timer.calls
        env_module.mujoco.mj_step = step_timer  # the module attribute the env's loop calls
        ArmIK.solve = lambda self, *a, **k: solve_timer(self, *a, **k)
        JointTrajectory.plan = lambda self, *a, **k: plan_timer(self, *a, **k)
        try:
            inst_wall, inst_steps = 0.0, 0
            for seed, options in episodes:
                w, n, _ = run_episode(env, seed, options)
                inst_wall, inst_steps = inst_wall + w, inst_steps + n
        finally:
            env_module.mujoco.mj_step = step_timer.fn
            ArmIK.solve, JointTrajectory.plan = solve_timer.fn, plan_timer.fn
        if inst_steps != plain_steps:
            raise RuntimeError("the instrumented run differs from the plain one: not deterministic")
        plain_walls.append(plain_wall)
        physics.append(step_timer.total - before[0])
        calls = (step_timer.calls - before[1]) + (solve_timer.calls - before[2]) + (plan_timer.calls - before[3])
        ratios.append((inst_wall - overhead * calls) / physics[-1])
        raw.append(raw_mj_step_s(env.model, recorder.states))  # beside this repeat's env run
        raw_ratios.append((inst_wall - overhead * calls) / inst_steps / (raw[-1] * env.frame_skip))
    env.close()
    middle = int(np.argsort(ratios)[len(ratios) // 2])  # the median pair (an actual run)
    plain_wall, physics_s = plain_walls[middle], physics[middle]
    env_s = ratios[middle] * physics_s  # that run's env steps, the timers' cost removed

    delivered = args.repeats * sum(1 for reqs in summaries for r in reqs if r["delivered_step"] is not None)
    render = {}
    renv = ScrubNurseEnv(render_mode="rgb_array", width=640, height=480)
    renv.reset(seed=0, options=episodes[0][1])
    for cam in CAMERAS:
        renv.camera = cam
        renv.render()  # context creation is not a frame
        t = time.perf_counter()
        for _ in range(args.render_frames):
            renv.step(0)
            renv.render()
        render[cam] = args.render_frames / (time.perf_counter() - t)
    renv.close()

    result = {
        "episodes": len(episodes),
        "env_steps": plain_steps,
        "substeps_per_step": env.frame_skip,
        "env_steps_per_s": plain_steps / plain_wall,
        "env_ms_per_step": 1e3 * env_s / inst_steps,
        "plain_env_ms_per_step": 1e3 * plain_wall / plain_steps,
        "physics_ms_per_step": 1e3 * physics_s / inst_steps,
        "mj_step_us": 1e6 * step_timer.total / step_timer.calls,
        "env_over_physics": ratios[middle],
        "timer_overhead_us": 1e6 * overhead,
        "env_over_physics_runs": ratios,
        "raw_mj_step_us": 1e6 * float(np.median(raw)),
        "raw_mj_step_us_runs": [1e6 * r for r in raw],
        "raw_states": len(recorder.states),
        "env_over_raw_mujoco": float(np.median(raw_ratios)),
        "env_over_raw_mujoco_runs": raw_ratios,
        "real_time_factor": plain_steps * 0.05 / plain_wall,
        "render_fps_640x480": render,
        "handovers": delivered,
        "ik_solves_per_handover": solve_timer.calls / delivered,
        "ik_ms_per_handover": 1e3 * solve_timer.total / delivered,
        "ik_ms_per_solve": 1e3 * solve_timer.total / solve_timer.calls,
        "ruckig_plans_per_handover": plan_timer.calls / delivered,
        "ruckig_us_per_handover": 1e6 * plan_timer.total / delivered,
        "ruckig_us_per_plan": 1e6 * plan_timer.total / plan_timer.calls,
        "oracle_surgeon_idle_s_per_request": float(np.mean(
            [r["surgeon_idle_s"] for reqs in summaries for r in reqs])),
        "oracle_handover_s_per_request": float(np.mean(
            [r["handover_s"] for reqs in summaries for r in reqs if r["handover_s"] is not None])),
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores "
                   f"(load average {os.getloadavg()[0]:.1f} at the end), MuJoCo "
                   f"{mujoco.__version__}, MUJOCO_GL={os.environ.get('MUJOCO_GL', '')}",
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "env_speed.json").write_text(json.dumps(result, indent=2) + "\n")
    cmd = "MUJOCO_GL=egl python benchmarks/env_speed.py" + "".join(f" {a}" for a in argv)
    r = result
    md = "\n".join([
        f"`{cmd}`", "",
        f"{r['episodes']} episode(s), {r['env_steps']} steps of 50 ms with "
        f"{r['substeps_per_step']} physics steps of 2 ms each, oracle policy; {r['machine']}.", "",
        "| quantity | value |", "|---|---|",
        f"| env steps per second (no rendering) | {r['env_steps_per_s']:.0f} |",
        f"| env time per step (plain run) | {r['plain_env_ms_per_step']:.3f} ms |",
        f"| env time per step, instrumented run less the timers' cost | {r['env_ms_per_step']:.3f} ms |",
        f"| raw `mj_step` time per env step (same sub-steps) | {r['physics_ms_per_step']:.3f} ms "
        f"({r['mj_step_us']:.1f} us per `mj_step`) |",
        f"| **env / physics** (target <= 2), median of {len(ratios)} runs | "
        f"**{r['env_over_physics']:.2f}** (range {min(ratios):.2f}-{max(ratios):.2f}) |",
        f"| raw MuJoCo: `mj_step` from {r['raw_states']} recorded states, fresh `MjData`, median "
        f"of {len(raw)} runs | {r['raw_mj_step_us']:.1f} us (range {min(r['raw_mj_step_us_runs']):.1f}"
        f"-{max(r['raw_mj_step_us_runs']):.1f}) |",
        f"| **env / raw MuJoCo** (env time per step over {r['substeps_per_step']} raw `mj_step` "
        f"of the same repeat), median of {len(raw_ratios)} runs | **{r['env_over_raw_mujoco']:.2f}** "
        f"(range {min(raw_ratios):.2f}-{max(raw_ratios):.2f}) |",
        f"| faster than real time | {r['real_time_factor']:.0f}x |",
        *(f"| render fps 640x480, camera `{c}` | {fps:.1f} |" for c, fps in render.items()),
        f"| IK per handover | {r['ik_ms_per_handover']:.2f} ms ({r['ik_solves_per_handover']:.1f} "
        f"solves of {r['ik_ms_per_solve']:.2f} ms) |",
        f"| ruckig per handover | {r['ruckig_us_per_handover']:.0f} us "
        f"({r['ruckig_plans_per_handover']:.1f} plans of {r['ruckig_us_per_plan']:.1f} us) |",
        f"| oracle (5 s lead): surgeon idle per request | {r['oracle_surgeon_idle_s_per_request']:.2f} s |",
        f"| oracle: request start to instrument in hand | {r['oracle_handover_s_per_request']:.2f} s |",
        "",
    ])
    (args.out / "env_speed.md").write_text(md)
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
