"""``make demo``: the main job. A robot nurse that moves before it is asked, against one that waits.

    ornurse demo [--out out/demo] [--requests N | --full] [--presentations 300] [--quick] [--publish]

1. Takes the default synthetic corpus (12 surgeons x 5 trials, seed 0).
2. Holds out surgeon S01 and trains, on the other eleven only, the streaming TTSNet (``--networks``
   networks of ``--presentations`` STDP presentations each: a small configuration, the paper's is
   10 x 3600) and the next-instrument model. The trained models are cached in ``--out``/models,
   keyed by their configuration, so a second run starts at once.
3. Runs the first ``--requests`` requests of S01's first procedure (``--full``: all of it) with the
   proactive and the reactive policy in the MuJoCo operating room, and writes into ``--out``:
   ``proactive.mp4`` and ``reactive.mp4`` (overview camera, 5 frames/s, with p(give), the
   predicted instrument and the surgeon's wait drawn on each frame), ``timeline.png`` (cues,
   p(give), request windows, robot motion phases, waits), ``still.png`` and ``summary.md``,
   and prints the summary table.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from ornurse.commands import refuse_beside_quick
from ornurse.experiments.efficiency import EfficiencyConfig, Episode, fold_models, make_policies, \
    run_episode, summarise
from or_env.env import EnvConfig, ScrubNurseEnv
from or_env.surgeon import SurgeonConfig, default_corpus
from or_env.video import VideoWriter
from ttsnet.errors import ConfigError, InputError
from ttsnet.progress import progress_bar
from ttsnet.streaming import StreamingConfig

CUES_SHOWN = ("kinect.head_yaw", "kinect.handRight_state", "kinect.audioConfidence", "myo.emg_1")


def overlay(frame: np.ndarray, lines: list[str]) -> np.ndarray:
    """Draw ``lines`` of text in a dark box at the top left of an RGB frame."""
    from PIL import Image, ImageDraw

    image = Image.fromarray(frame)
    draw = ImageDraw.Draw(image)
    height = 14 * len(lines) + 8
    draw.rectangle([0, 0, 300, height], fill=(20, 20, 20))
    for k, line in enumerate(lines):
        draw.text((6, 4 + 14 * k), line, fill=(255, 255, 255))
    return np.asarray(image)


VIDEO_EVERY = 4  # env steps per video frame: at the 20 Hz cue clock, 5 frames/s


class Recorder:
    """Writes every ``every``-th frame with the overlay to ``video``, keeps the cue channels
    shown, and keeps as the still the first frame in which the arm presents an instrument (the
    last frame if it never does)."""

    def __init__(self, channels: list[str], video: VideoWriter, every: int = VIDEO_EVERY):
        self.video, self.every, self.step = video, every, 0
        self.index = [channels.index(c) for c in CUES_SHOWN]
        self.cues: list[np.ndarray] = []
        self.still: np.ndarray | None = None
        self._still_is_handover = False

    def __call__(self, env, obs, info, policy) -> None:
        self.cues.append(np.where(obs["dropout"][-1, self.index], np.nan, obs["cues"][-1, self.index]))
        self.step += 1
        if self.step % self.every:
            return
        wait = sum(r["surgeon_idle_s"] for r in env.unwrapped.request_log())
        p = getattr(policy, "p_give", None)
        lines = [f"{policy.name}   t = {info['time_s']:.1f} s",
                 f"p(give) = {p:.2f}" if p is not None else "p(give): not used",
                 f"predicted: {getattr(policy, 'predicted', '') or '-'}",
                 f"arm: {info['phase_name']}",
                 f"surgeon waiting: {'YES' if info['oracle']['waiting'] else 'no'}   total wait {wait:.1f} s"]
        frame = overlay(env.render(), lines)
        self.video.append(frame)
        if not self._still_is_handover:
            self.still, self._still_is_handover = frame, info["phase_name"] == "present"


def timeline_plot(episodes: list[Episode], cues: dict[str, np.ndarray], path: Path, dt: float) -> None:
    """Cues, p(give), requests and the robot's phases of each run; ``dt`` is the env step (s)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    phases = sorted({p for e in episodes for p in e.log["phase"]})
    colours = dict(zip(phases, plt.cm.tab20(np.linspace(0, 1, len(phases)))))
    fig, axes = plt.subplots(2 + len(episodes), 1, figsize=(13, 2.2 * (2 + len(episodes))), sharex=False)
    ref = episodes[0]
    t = np.arange(len(ref.log["label"])) * dt
    for k, name in enumerate(CUES_SHOWN):
        x = cues[ref.policy][:, k]
        span = np.nanmax(x) - np.nanmin(x) or 1.0
        axes[0].plot(t, (x - np.nanmin(x)) / span + 1.1 * k, lw=0.8, label=name)
    axes[0].set_title(f"cues ({ref.policy} run), each scaled to [0, 1]")
    axes[0].legend(fontsize=7, loc="upper right", ncol=4)
    for e in episodes:
        p = np.array(e.log["p_give"])
        if np.isfinite(p).any():
            axes[1].plot(np.arange(p.size) * dt, p, lw=0.9, label=f"p(give), {e.policy}")
    axes[1].set_ylim(0, 1)
    axes[1].set_title("streaming TTSNet p(give); shaded: requests (green), surgeon waiting (red)")
    for ax, e in zip(axes[2:], episodes):
        tt = np.arange(len(e.log["phase"])) * dt
        for phase in phases:
            on = np.array(e.log["phase"]) == phase
            ax.fill_between(tt, 0, 1, where=on, color=colours[phase], step="post", lw=0, label=phase)
        ax.set_yticks([])
        ax.set_title(f"{e.policy}: robot phases; surgeon idle {sum(r['surgeon_idle_s'] for r in e.requests):.1f} s")
    for ax, e in [(axes[1], ref), *zip(axes[2:], episodes)]:
        tt = np.arange(len(e.log["label"])) * dt
        label = np.array(e.log["label"])
        ax.fill_between(tt, 0, 1, where=label == "request", color="green", alpha=0.2, step="post", lw=0,
                        transform=ax.get_xaxis_transform())
        ax.fill_between(tt, 0, 1, where=label == "wait", color="red", alpha=0.3, step="post", lw=0,
                        transform=ax.get_xaxis_transform())
    axes[1].legend(fontsize=7, loc="upper right")
    axes[-1].legend(fontsize=6, ncol=8, loc="lower center", bbox_to_anchor=(0.5, -0.9))
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


DEFAULT_REQUESTS = 4
DEFAULT_PRESENTATIONS = 300
DEFAULT_NETWORKS = 6


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The demo's options (shared by ``python -m ornurse.demo`` and ``ornurse demo``)."""
    from ornurse.commands import positive_int, writable_dir

    parser.add_argument("--out", type=writable_dir, default=Path("out/demo"),
                        help="directory for the videos, plot, summary and cached models "
                             "(default out/demo, relative to the current directory)")
    # the options --quick sets are None when absent, so that one given beside it is an error
    length = parser.add_mutually_exclusive_group()
    length.add_argument("--requests", type=positive_int, default=None,
                        help=f"stop after this many requests (default {DEFAULT_REQUESTS})")
    length.add_argument("--full", action="store_true", help="run the whole procedure")
    parser.add_argument("--presentations", type=positive_int, default=None,
                        help=f"STDP presentations per network (default {DEFAULT_PRESENTATIONS})")
    parser.add_argument("--networks", type=positive_int, default=None,
                        help=f"networks of the streaming TTSNet (default {DEFAULT_NETWORKS})")
    parser.add_argument("--subject", default="S01",
                        help="the held-out surgeon the two policies serve (default S01)")
    parser.add_argument("--quick", action="store_true",
                        help="3 requests, 150 presentations, 4 networks (a smoke run)")
    parser.add_argument("--publish", action="store_true",
                        help="also overwrite docs/img/demo_still.png, docs/img/demo_timeline.png "
                             "and benchmarks/results/demo.md (what the README shows) with the still, "
                             "the timeline and the summary, in the source tree the ornurse "
                             "package is imported from (not the current directory)")
    parser.set_defaults(func=run)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m ornurse.demo", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    add_arguments(parser)
    return run(parser.parse_args(argv))


def command_line(args: argparse.Namespace) -> str:
    """The ``ornurse demo`` command that reproduces ``args`` (defaults left out)."""
    parts = ["ornurse demo"]
    if args.quick:
        parts.append("--quick")
    else:
        if args.full:
            parts.append("--full")
        elif args.requests not in (None, DEFAULT_REQUESTS):
            parts.append(f"--requests {args.requests}")
        if args.presentations not in (None, DEFAULT_PRESENTATIONS):
            parts.append(f"--presentations {args.presentations}")
        if args.networks not in (None, DEFAULT_NETWORKS):
            parts.append(f"--networks {args.networks}")
    if args.subject != "S01":
        parts.append(f"--subject {args.subject}")
    if args.publish:
        parts.append("--publish")
    return " ".join(parts)


def publish_root() -> Path:
    """The source checkout ``--publish`` writes into: the one this package is imported from (an
    installed wheel has no docs/img or benchmarks/results beside it)."""
    root = Path(__file__).resolve().parent.parent
    missing = [d for d in ("docs/img", "benchmarks/results") if not (root / d).is_dir()]
    if missing:
        raise ConfigError(f"--publish writes into the source checkout the ornurse package is "
                          f"imported from, and {root} has no {' or '.join(missing)} (not an "
                          f"editable install of a checkout?)")
    return root


def run(args: argparse.Namespace) -> int:
    """Train, run both policies, write the videos, the plot and the summary into ``args.out``."""
    given = [flag for flag, value in (("--requests", args.requests), ("--full", args.full or None),
             ("--presentations", args.presentations), ("--networks", args.networks))
             if value is not None]
    if args.quick:
        refuse_beside_quick(given)
    if args.publish:
        publish_root()  # before any work
    if args.quick:
        args.requests, args.presentations, args.networks, args.full = 3, 150, 4, False
    args.requests = DEFAULT_REQUESTS if args.requests is None else args.requests
    args.presentations = args.presentations or DEFAULT_PRESENTATIONS
    args.networks = args.networks or DEFAULT_NETWORKS
    requests = None if args.full else args.requests
    start = time.perf_counter()
    surgeon = SurgeonConfig()
    corpus = default_corpus(surgeon.seed)
    if args.subject not in corpus.subjects:  # before the training, not after it
        raise InputError(f"--subject {args.subject!r} is not a surgeon of the synthetic corpus; "
                         f"expected one of {corpus.subjects}")
    args.out.mkdir(parents=True, exist_ok=True)
    config = EfficiencyConfig(subjects=(args.subject,), max_requests=requests,
                              n_presentations=args.presentations, n_features=args.networks,
                              policies=("proactive", "reactive"), surgeon=surgeon,
                              streaming=StreamingConfig(max_windows=800),
                              cache_dir=str(args.out / "models"))
    def cache_files() -> set[Path]:
        return set((args.out / "models").glob("*.joblib"))

    before = cache_files()
    print(f"training on every surgeon but {args.subject}: streaming TTSNet "
          f"({config.n_features} networks x {args.presentations} presentations) and the "
          "next-instrument model...", flush=True)
    turn, what, tuning = fold_models(corpus, args.subject, config)
    from_cache = cache_files() == before  # nothing new written: the models came from the cache
    print(f"models {'loaded from the cache' if from_cache else 'trained'} "
          f"({time.perf_counter() - start:.0f} s)", flush=True)
    env = ScrubNurseEnv(render_mode="rgb_array", config=EnvConfig(surgeon=surgeon), width=400, height=300)
    episodes, cues = [], {}
    for name, policy in make_policies(turn, what, config, tuning).items():
        with VideoWriter(args.out / f"{name}.mp4", fps=env.metadata["render_fps"] / VIDEO_EVERY) as video, \
                progress_bar(desc=f"{name} procedure", unit="frame") as bar:
            recorder = Recorder(list(corpus.channels), video)

            def on_step(env_, obs, info, pol, rec=recorder, bar=bar):
                rec(env_, obs, info, pol)
                bar.update()

            episode = run_episode(env, policy, args.subject, config.trial, requests, on_step=on_step)
        episodes.append(episode)
        cues[name] = np.array(recorder.cues)
        print(f"{name}: {len(episode.requests)} requests, {episode.time_s:.0f} s of surgery "
              f"({time.perf_counter() - start:.0f} s)", flush=True)
        if name == "proactive":
            from PIL import Image
            Image.fromarray(recorder.still).save(args.out / "still.png")
    env.close()
    timeline_plot(episodes, cues, args.out / "timeline.png", env.dt)
    summary = summarise(episodes)
    table = ["| policy | requests | surgeon idle / request (s) | procedure (s) | wrong deliveries | robot idle (s) |",
             "|---|---|---|---|---|---|"]
    for name, row in summary.items():
        table.append(f"| {name} | {row['requests']} | {row['surgeon_idle_s_per_request']:.2f} | "
                     f"{row['procedure_s']:.1f} | {row['wrong_delivery_rate']:.0%} | {row['robot_idle_s']:.1f} |")
    text = "\n".join(table)
    (args.out / "summary.md").write_text(
        f"Demo: surgeon {args.subject}, trial 1, "
        f"{'the whole procedure' if requests is None else f'first {requests} requests'}; "
        f"models trained on the other "
        f"surgeons ({config.n_features} networks x {args.presentations} STDP presentations).\n"
        f"Command: `{command_line(args)}`\n\n{text}\n")
    print(text)
    if args.publish:
        import shutil

        root = publish_root()
        shutil.copy(args.out / "still.png", root / "docs" / "img" / "demo_still.png")
        shutil.copy(args.out / "timeline.png", root / "docs" / "img" / "demo_timeline.png")
        (root / "benchmarks" / "results" / "demo.md").write_text((args.out / "summary.md").read_text())
    print(f"wrote {args.out}/proactive.mp4, reactive.mp4, timeline.png, still.png, summary.md "
          f"({time.perf_counter() - start:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
