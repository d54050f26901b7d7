"""The efficiency experiment: every policy on the same procedures, physics and motion included.

Each subject is held out in turn: the streaming TTSNet and the next-instrument HMM are trained on
the other subjects' recordings only, then every policy runs the held-out subject's procedure in
``ornurse/ScrubNurse-v0``. Measured per policy (issue: policies, section 3): surgeon idle time per
request (mean and spread), total procedure time, wrong deliveries, false starts, robot idle time,
and Hoffman's fluency measures:

- concurrent activity: the fraction of the procedure in which the surgeon works (operates or
  requests, not waiting) while the robot moves (any phase but idle or ready);
- functional delay: per request, the time from the end of the request to the instrument in the
  surgeon's hand (negative when the robot was early); the surgeon's idle time is its positive part.

The ground truth in ``info["oracle"]`` is read here for measuring and by the oracle policy only.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import Callable, Sequence

import numpy as np

from controllers.policies import OraclePolicy, ProactiveConfig, ProactivePolicy, ReactivePolicy
from or_env.channels import RATE_HZ
from or_env.env import EnvConfig, ScrubNurseEnv
from or_env.surgeon import SurgeonConfig, SyntheticSurgeon
from ttsnet.corpus import Corpus
from ttsnet.next_instrument import NextInstrumentPredictor
from ttsnet.streaming import StreamingConfig, StreamingPredictor
from ttsnet.errors import ConfigError

POLICIES = ("reactive", "proactive", "when-only", "what-only", "oracle")
# Anchors printed beside the results (shared/notes/robot-anchors.md).
ANCHORS = {
    "human scrub technician, mean surgeon wait per exchange (time study, laparoscopic cases)": 1.30,
    "Gestonurse (gesture-driven robotic nurse): slower than a human nurse by": 0.83,
}


@dataclass(frozen=True)
class EfficiencyConfig:
    """What the experiment runs. Model sizes default to the paper's TTSNet (section V)."""

    subjects: tuple[str, ...] | None = None  # held out in turn; None: every subject
    trial: int = 1  # the held-out subject's trial each policy performs
    max_requests: int | None = None  # stop a procedure after this many requests (None: all)
    n_presentations: int = 3600  # STDP presentations per network of the streaming TTSNet
    n_features: int = 10
    # The streaming TTSNet's head: a random forest (pilot on S02: window AUC 0.70 vs 0.62 for the
    # SVM), since it is trained for the streaming use, not the paper's event protocol.
    classifier: str = "random_forest"
    policies: tuple[str, ...] = POLICIES
    surgeon: SurgeonConfig = field(default_factory=SurgeonConfig)
    streaming: StreamingConfig = field(default_factory=StreamingConfig)
    proactive: ProactiveConfig = field(default_factory=ProactiveConfig)
    recognition_latency_s: float = 0.5
    oracle_lead_s: float = 5.0
    seed: int = 0

    def __post_init__(self):
        unknown = set(self.policies) - set(POLICIES)
        if unknown:
            raise ConfigError(f"policies: unknown {sorted(unknown)}; known: {POLICIES}")
        if self.max_requests is not None and self.max_requests < 1:
            raise ConfigError(f"max_requests must be >= 1 or None, got {self.max_requests}")


def subset(corpus: Corpus, subjects: Sequence[str]) -> Corpus:
    """The recordings and events of ``subjects`` only."""
    keep = set(subjects)
    return Corpus(corpus.rate_hz, corpus.channels, corpus.instruments,
                  [e for e in corpus.events if e.subject in keep],
                  {k: r for k, r in corpus.recordings.items() if k[0] in keep})


def train_models(corpus: Corpus, held_out: str, config: EfficiencyConfig):
    """Streaming TTSNet and next-instrument HMM from every subject but ``held_out``."""
    others = [s for s in corpus.subjects if s != held_out]
    turn = StreamingPredictor.fit(corpus, others, config.streaming, n_presentations=config.n_presentations,
                                  n_features=config.n_features, classifier=config.classifier,
                                  random_state=config.seed)
    what = NextInstrumentPredictor.from_corpus(subset(corpus, others), random_state=config.seed)
    return turn, what


def make_policies(turn, what, config: EfficiencyConfig) -> dict:
    p = config.proactive
    makers = {
        "reactive": lambda: ReactivePolicy(config.recognition_latency_s, RATE_HZ),
        "proactive": lambda: ProactivePolicy(turn, what, p),
        "when-only": lambda: ProactivePolicy(turn, None, p),
        "what-only": lambda: ProactivePolicy(None, what, p),
        "oracle": lambda: OraclePolicy(config.oracle_lead_s, RATE_HZ),
    }
    return {name: makers[name]() for name in config.policies}


@dataclass
class Episode:
    """One policy's run of one procedure, with a per-step log for the timeline plot."""

    policy: str
    subject: str
    trial: int
    requests: list[dict]
    time_s: float
    false_starts: int
    wall_s: float
    log: dict[str, list] = field(default_factory=dict)

    def metrics(self) -> dict:
        served = [r for r in self.requests if r["delivered_step"] is not None]
        idle = [r["surgeon_idle_s"] for r in self.requests]
        delay = [(r["delivered_step"] - (r["started_step"] + r["end"] - r["start"]) + 1) / RATE_HZ
                 for r in served]
        label, phase = np.array(self.log["label"]), np.array(self.log["phase"])
        robot_active = ~np.isin(phase, ("idle", "ready"))
        return {
            "requests": len(self.requests),
            "served": len(served),
            "surgeon_idle_s_mean": float(np.mean(idle)) if idle else 0.0,
            "surgeon_idle_s_total": float(np.sum(idle)),
            "wrong_deliveries": int(sum(r["wrong_deliveries"] for r in self.requests)),
            "false_starts": self.false_starts,
            "robot_idle_s": float(np.sum(~robot_active) / RATE_HZ),
            "procedure_s": self.time_s,
            "concurrent_activity": float(np.mean((label != "wait") & robot_active)) if label.size else 0.0,
            "functional_delay_s_mean": float(np.mean(delay)) if delay else 0.0,
            "per_request_idle_s": idle,
        }


def run_episode(env: ScrubNurseEnv, policy, subject: str, trial: int, max_requests: int | None = None,
                seed: int = 0, on_step: Callable | None = None) -> Episode:
    """Run ``policy`` through one procedure; ``on_step(env, obs, info, policy)`` sees each step."""
    start = time.perf_counter()
    obs, info = env.reset(seed=seed, options={"subject": subject, "trial": trial})
    policy.reset(env.unwrapped.instruments, obs["cues"].shape[1])
    log = {k: [] for k in ("label", "phase", "p_give", "waiting", "predicted", "requested")}
    while True:
        obs, _, terminated, truncated, info = env.step(policy.act(obs, info))
        log["label"].append(info["oracle"]["label"])
        log["phase"].append(info["phase_name"])
        log["p_give"].append(float(getattr(policy, "p_give", np.nan)))
        log["waiting"].append(bool(info["oracle"]["waiting"]))
        log["predicted"].append(getattr(policy, "predicted", ""))
        log["requested"].append(info["oracle"]["requested"])
        if on_step is not None:
            on_step(env, obs, info, policy)
        done = max_requests is not None and info["requests_done"] >= max_requests
        if terminated or truncated or done:
            break
    requests = env.unwrapped.request_log()
    if max_requests is not None:
        requests = requests[:max_requests]
    return Episode(policy.name, subject, trial, requests, info["time_s"], policy.false_starts,
                   time.perf_counter() - start, log)


def summarise(episodes: list[Episode]) -> dict:
    """Per policy: mean and spread over procedures of each metric, and the pooled idle times."""
    out = {}
    for name in dict.fromkeys(e.policy for e in episodes):
        ms = [e.metrics() for e in episodes if e.policy == name]
        idle = np.concatenate([m["per_request_idle_s"] for m in ms])
        row = {"procedures": len(ms), "requests": int(sum(m["requests"] for m in ms)),
               "surgeon_idle_s_per_request": float(idle.mean()),
               "surgeon_idle_s_per_request_sd": float(idle.std()),
               "surgeon_idle_s_per_request_median": float(np.median(idle))}
        for key in ("procedure_s", "robot_idle_s", "concurrent_activity", "functional_delay_s_mean"):
            row[key] = float(np.mean([m[key] for m in ms]))
        n_req = max(row["requests"], 1)
        row["wrong_delivery_rate"] = sum(m["wrong_deliveries"] for m in ms) / n_req
        row["false_starts_per_procedure"] = float(np.mean([m["false_starts"] for m in ms]))
        out[name] = row
    if "reactive" in out:
        base = out["reactive"]["surgeon_idle_s_per_request"]
        for row in out.values():
            row["idle_reduction_vs_reactive"] = 1.0 - row["surgeon_idle_s_per_request"] / base if base else 0.0
    return out


def run_efficiency(corpus: Corpus | None = None, config: EfficiencyConfig = EfficiencyConfig(),
                   progress: bool = False) -> tuple[dict, list[Episode]]:
    """Train per held-out subject, run every policy; returns (results JSON, episodes)."""
    from tqdm.auto import tqdm

    start = time.perf_counter()
    corpus = SyntheticSurgeon(config.surgeon).corpus() if corpus is None else corpus
    subjects = list(config.subjects or corpus.subjects)
    env = ScrubNurseEnv(config=EnvConfig(surgeon=config.surgeon))
    episodes = []
    for subject in tqdm(subjects, desc="held-out subjects", disable=not progress):
        turn, what = train_models(corpus, subject, config)
        for policy in make_policies(turn, what, config).values():
            episodes.append(run_episode(env, policy, subject, config.trial, config.max_requests,
                                        seed=config.seed))
    env.close()
    config_json = {k: v for k, v in asdict(config).items()}
    results = {"config": config_json, "policies": summarise(episodes), "anchors_s": ANCHORS,
               "episodes": [{"policy": e.policy, "subject": e.subject, "trial": e.trial,
                             **{k: v for k, v in e.metrics().items()}} for e in episodes],
               "runtime_s": time.perf_counter() - start}
    return results, episodes


def format_table(results: dict) -> str:
    """Markdown: one row per policy, with the anchors underneath."""
    cols = [("surgeon idle / request (s)", "surgeon_idle_s_per_request", "{:.2f}"),
            ("sd", "surgeon_idle_s_per_request_sd", "{:.2f}"),
            ("idle cut vs reactive", "idle_reduction_vs_reactive", "{:.0%}"),
            ("procedure (s)", "procedure_s", "{:.1f}"),
            ("wrong deliveries", "wrong_delivery_rate", "{:.1%}"),
            ("false starts / proc.", "false_starts_per_procedure", "{:.1f}"),
            ("robot idle (s)", "robot_idle_s", "{:.1f}"),
            ("concurrent activity", "concurrent_activity", "{:.1%}"),
            ("functional delay (s)", "functional_delay_s_mean", "{:+.2f}")]
    lines = ["| policy | procedures | " + " | ".join(c[0] for c in cols) + " |",
             "|---|---|" + "---|" * len(cols)]
    for name, row in results["policies"].items():
        cells = [c[2].format(row[c[1]]) if c[1] in row else "" for c in cols]
        lines.append(f"| {name} | {row['procedures']} | " + " | ".join(cells) + " |")
    lines.append("")
    lines += [f"- anchor: {k}: {v:.2f} s" for k, v in results["anchors_s"].items()]
    return "\n".join(lines)
