"""The efficiency experiment: every policy on the same procedures, physics and motion included.

Each subject is held out in turn (:func:`ttsnet.loso.run_folds`, folds in parallel with
``n_jobs``): the streaming TTSNet and the next-instrument model are trained on the other
subjects' recordings only (cached on disk, keyed by the corpus and the model settings, so a
rerun trains nothing), the proactive policy's thresholds are chosen on inner folds of those
training subjects (:func:`tune_thresholds`), then every policy runs the held-out subject's
procedure in ``ornurse/ScrubNurse-v0``. Measured per policy (issue: policies, section 3; issue
13): surgeon idle time per request from the request's end (mean, sd, median) and from its start,
total procedure time, wrong deliveries, false starts, questions asked, robot idle time, robot
contacts with the room, surgeon or patient, the peak tool speed within 10 cm of the surgeon's
hand, and Hoffman's fluency measures:

- concurrent activity: the fraction of the procedure in which the surgeon works (operates or
  requests, not waiting) while the robot moves (any phase but idle, ready or staged);
- functional delay: per request, the time from the end of the request to the instrument in the
  surgeon's hand (negative when the robot was early); the surgeon's idle time is its positive part.

The ground truth in ``info["oracle"]`` is read here for measuring and by the oracle policy only.
Entry points: :func:`run_efficiency` (config -> results dict) and :func:`write_efficiency`
(results -> efficiency.{json,md,png}); ``benchmarks/efficiency.py`` and ``ornurse bench
efficiency`` are front ends over them.
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import importlib.metadata
import inspect
import json
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from controllers.handover import PHASE_NAMES, WAITING_PHASES, Phase
from controllers.policies import (
    OraclePolicy,
    ProactiveConfig,
    ProactivePolicy,
    ProactiveV0Config,
    ProactiveV0Policy,
    ReactivePolicy,
)
from controllers.turn import LazyTurn
from or_env.channels import RATE_HZ
from or_env.env import EnvConfig, ScrubNurseEnv
from or_env.surgeon import SurgeonConfig, SyntheticSurgeon
from ornurse.experiments.corpora import fingerprint, subset
from ttsnet.corpus import Corpus
from ttsnet.errors import ConfigError
from ttsnet.loso import run_folds, split_subjects
from ttsnet.next_instrument import NextInstrumentPredictor
from ttsnet.streaming import StreamingConfig, StreamingPredictor

POLICIES = ("reactive", "reactive-home", "proactive", "stage-only", "proactive-park", "what-only",
            "when-only", "proactive-v0", "oracle")
# Anchors printed beside the results (shared/notes/robot-anchors.md).
ANCHORS = {
    "human scrub technician, mean surgeon wait per exchange (time study, laparoscopic cases)": 1.30,
    "Gestonurse (gesture-driven robotic nurse): slower than a human nurse by": 0.83,
}
_WAITING = tuple(PHASE_NAMES[p] for p in WAITING_PHASES)
# The code the cached fold models depend on: the ttsnet package (the models) and this module's
# training functions (listed in code_fingerprint); their source is part of the key, so a cache
# trained by other code is never read back. The motion and the policies are not: they only run
# the models, so changing them re-runs the episodes without retraining.
_MODEL_PACKAGES = ("ttsnet",)
# the libraries whose numbers the cached models hold (another version: another fit)
_MODEL_LIBRARIES = ("numpy", "scipy", "scikit-learn", "hmmlearn", "numba")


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
    head: str = "paper"  # TTSNetClassifier's head: "paper" (the classifier above, Platt-scaled p)
    policies: tuple[str, ...] = POLICIES
    surgeon: SurgeonConfig = field(default_factory=SurgeonConfig)
    streaming: StreamingConfig = field(default_factory=StreamingConfig)
    proactive: ProactiveConfig = field(default_factory=ProactiveConfig)
    proactive_v0: ProactiveV0Config = field(default_factory=ProactiveV0Config)
    # Wrong deliveries the early presentations may cost, per request, on the inner folds (the
    # issue's target is <= 3 % in all): presenting at once, and on TTSNet's signal.
    wrong_budget_now: float = 0.01
    wrong_budget_when: float = 0.02
    oracle_lead_s: float = 1.0
    # ``proactive-park``: the runner-up is parked beside the hand when at least this likely (a
    # design value, not fitted on any subject: a swap to it is then likelier than one in five)
    park_min: float = 0.2
    n_jobs: int = 1  # held-out subjects run in parallel (joblib's convention)
    cache_dir: str | None = "out/cache/efficiency"  # trained fold models; None: no cache
    seed: int = 0

    def __post_init__(self):
        unknown = set(self.policies) - set(POLICIES)
        if unknown:
            raise ConfigError(f"policies: unknown {sorted(unknown)}; known: {POLICIES}")
        if self.max_requests is not None and self.max_requests < 1:
            raise ConfigError(f"max_requests must be >= 1 or None, got {self.max_requests}")
        if not 0.0 <= self.wrong_budget_now <= self.wrong_budget_when <= 1.0:
            raise ConfigError("0 <= wrong_budget_now <= wrong_budget_when <= 1 is required, got "
                              f"{self.wrong_budget_now}, {self.wrong_budget_when}")


@functools.lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """A digest of the source of :data:`_MODEL_PACKAGES`, of the functions that train and tune a
    fold's models (and the training subset they are given) and of the versions of
    :data:`_MODEL_LIBRARIES`, for cache keys."""
    h = hashlib.sha256()
    for library in _MODEL_LIBRARIES:
        h.update(f"{library}=={importlib.metadata.version(library)}".encode())
    for package in _MODEL_PACKAGES:
        root = Path(importlib.import_module(package).__file__).parent
        for path in sorted(root.rglob("*.py")):
            h.update(str(path.relative_to(root)).encode())
            h.update(path.read_bytes())
    for function in (_fit_models, tune_thresholds, _inner_guesses, lowest_threshold, subset):
        h.update(inspect.getsource(function).encode())
    return h.hexdigest()[:16]


def _fit_models(corpus: Corpus, held_out: str, config: EfficiencyConfig):
    others = [s for s in corpus.subjects if s != held_out]
    turn = StreamingPredictor.fit(corpus, others, config.streaming, n_presentations=config.n_presentations,
                                  n_features=config.n_features, classifier=config.classifier,
                                  head=config.head, random_state=config.seed)
    what = NextInstrumentPredictor.from_corpus(subset(corpus, others), random_state=config.seed)
    return turn, what, tune_thresholds(corpus, held_out, config)


def fold_models(corpus: Corpus, held_out: str, config: EfficiencyConfig):
    """``(turn, what, tuning)`` for held-out subject ``held_out``: the streaming TTSNet, the
    next-instrument model (:func:`train_models`) and the proactive thresholds
    (:func:`tune_thresholds`), read from ``config.cache_dir`` when trained before."""
    if config.cache_dir is None:
        return _fit_models(corpus, held_out, config)
    import joblib

    settings = [code_fingerprint(), fingerprint(corpus), held_out, config.n_presentations, config.n_features,
                config.classifier, config.head, asdict(config.streaming), config.wrong_budget_now,
                config.wrong_budget_when, config.seed]
    key = hashlib.sha256(json.dumps(settings, sort_keys=True).encode()).hexdigest()[:16]
    path = Path(config.cache_dir) / f"{held_out}-{key}.joblib"
    if path.is_file():
        models = _cached(path)
        if models is not None:
            return models
    models = _fit_models(corpus, held_out, config)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    joblib.dump(models, tmp)
    tmp.replace(path)  # whole files only, also with folds in parallel
    return models


def _cached(path: Path):
    """The ``(turn, what, tuning)`` stored at ``path``, or None (with a note on stderr) when the
    file is damaged or holds something else: the caller trains again and replaces it. A cache is
    this project's own file in a folder the user chose; a truncated one raised pickle's
    ``struct.error`` and one holding other objects was returned as the models."""
    import joblib

    try:
        models = joblib.load(path)
    except Exception as err:  # noqa: BLE001 - unpickling a damaged file can raise anything
        why = f"unreadable ({type(err).__name__}: {err})"
    else:
        if isinstance(models, tuple) and len(models) == 3 and isinstance(models[0], StreamingPredictor) \
                and isinstance(models[1], NextInstrumentPredictor) and isinstance(models[2], dict):
            return models
        why = "not the (turn model, next-instrument model, thresholds) this cache holds"
    print(f"note: model cache {path}: {why}; training again", file=sys.stderr)
    return None


def train_models(corpus: Corpus, held_out: str, config: EfficiencyConfig):
    """Streaming TTSNet and next-instrument model from every subject but ``held_out`` (cached
    under ``config.cache_dir``)."""
    turn, what, _ = fold_models(corpus, held_out, config)
    return turn, what


def tune_thresholds(corpus: Corpus, held_out: str, config: EfficiencyConfig) -> dict:
    """The proactive policy's ``present_now`` and ``present_when``, from the training subjects.

    Inner leave-one-subject-out over the subjects other than ``held_out``: the next-instrument
    model is fitted without the inner subject and scores every request of its trials (top-1 and
    its probability, from every instrument handed so far in the trial, as the policy sees them). Each
    threshold is the lowest at which presenting every top-1 guess at least that likely would have
    been wrong on at most ``wrong_budget_now`` (``wrong_budget_when``) of all requests.
    """
    train, _ = split_subjects(corpus.subjects, held_out)
    inner = run_folds(_inner_guesses, subset(corpus, train), train, config.seed)
    top_p = [p for fold_p, _ in inner for p in fold_p]
    hit = [h for _, fold_hit in inner for h in fold_hit]
    top_p, hit = np.array(top_p), np.array(hit, dtype=bool)
    now = lowest_threshold(top_p, hit, config.wrong_budget_now)
    when = lowest_threshold(top_p, hit, config.wrong_budget_when)
    return {"present_now": now, "present_when": min(when, now), "inner_requests": int(top_p.size),
            "inner_top1": float(hit.mean()) if hit.size else 0.0,
            "inner_coverage_now": float(np.mean(top_p >= now)) if top_p.size else 0.0,
            "inner_coverage_when": float(np.mean(top_p >= min(when, now))) if top_p.size else 0.0}


def _inner_guesses(corpus: Corpus, inner: str, seed: int) -> tuple[list[float], list[bool]]:
    """The next-instrument model fitted without ``inner``: for each of its requests, the top-1
    guess's probability and whether it was right."""
    others, _ = split_subjects(corpus.subjects, inner)
    model = NextInstrumentPredictor.from_corpus(subset(corpus, others), random_state=seed)
    instruments, top_p, hit = list(corpus.instruments), [], []
    for (subject, _), names in sorted(corpus.instrument_sequences().items()):
        if subject != inner:
            continue
        for n, name in enumerate(names):
            p = np.asarray(model.probability_vector(names[:n]), dtype=float)
            top_p.append(float(p.max()))
            hit.append(instruments[int(np.argmax(p))] == name)
    return top_p, hit


def lowest_threshold(top_p: np.ndarray, hit: np.ndarray, budget: float) -> float:
    """The lowest c such that guesses with probability >= c are wrong on at most ``budget`` of
    all ``top_p.size`` requests (inf when even the surest guesses exceed it)."""
    top_p, hit = np.asarray(top_p, dtype=float), np.asarray(hit, dtype=bool)
    for c in np.unique(top_p):
        if np.sum((top_p >= c) & ~hit) <= budget * top_p.size:
            return float(c)
    return float("inf")


def make_policies(turn, what, config: EfficiencyConfig, tuning: dict | None = None) -> dict:
    """The configured policies around one fold's models; ``tuning`` (:func:`tune_thresholds`)
    sets the proactive thresholds (without it: ``config.proactive`` as given)."""
    from dataclasses import replace

    p = config.proactive
    if tuning is not None:
        p = replace(p, present_now=tuning["present_now"], present_when=tuning["present_when"])
    lazy = (lambda: LazyTurn(turn)) if turn is not None else (lambda: None)
    makers = {
        "reactive": lambda: ReactivePolicy(wait_above_tray=True),
        "reactive-home": lambda: ReactivePolicy(wait_above_tray=False),
        "proactive": lambda: ProactivePolicy(lazy(), what, p, name="proactive"),
        "stage-only": lambda: ProactivePolicy(None, what, p, name="stage-only"),
        "proactive-park": lambda: ProactivePolicy(lazy(), what, replace(p, park_min=config.park_min),
                                                  name="proactive-park"),
        "what-only": lambda: ProactivePolicy(None, what, replace(p, present_now=float("inf"),
                                                                 present_when=float("inf")),
                                             name="what-only"),
        "when-only": lambda: ProactivePolicy(lazy(), None, p, name="when-only"),
        "proactive-v0": lambda: ProactiveV0Policy(lazy(), what, config.proactive_v0),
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
    robot_contacts: int = 0  # frames with the arm touching the room, surgeon or patient
    max_tool_speed_near_hand_m_s: float = 0.0  # the tool centre point
    questions: int = 0
    max_handle_speed_near_hand_m_s: float = 0.0  # a carried handle (also pushed by the hand)
    swapped: list[bool] = field(default_factory=list)  # per request: an instrument was put down for it

    def metrics(self) -> dict:
        served = [r for r in self.requests if r["delivered_step"] is not None]
        idle = [r["surgeon_idle_s"] for r in self.requests]
        from_start = [r.get("idle_from_start_s", r.get("handover_s")) for r in served]
        delay = [(r["delivered_step"] - (r["started_step"] + r["end"] - r["start"]) + 1) / RATE_HZ
                 for r in served]
        label, phase = np.array(self.log["label"]), np.array(self.log["phase"])
        robot_active = ~np.isin(phase, _WAITING)
        return {
            "requests": len(self.requests),
            "served": len(served),
            "surgeon_idle_s_mean": float(np.mean(idle)) if idle else 0.0,
            "surgeon_idle_s_total": float(np.sum(idle)),
            "idle_from_start_s_mean": float(np.mean(from_start)) if from_start else 0.0,
            "wrong_deliveries": int(sum(r["wrong_deliveries"] for r in self.requests)),
            "false_starts": self.false_starts,
            "questions": self.questions,
            "robot_idle_s": float(np.sum(~robot_active) / RATE_HZ),
            "procedure_s": self.time_s,
            "concurrent_activity": float(np.mean((label != "wait") & robot_active)) if label.size else 0.0,
            "functional_delay_s_mean": float(np.mean(delay)) if delay else 0.0,
            "robot_contacts": self.robot_contacts,
            "max_tool_speed_near_hand_m_s": self.max_tool_speed_near_hand_m_s,
            "max_handle_speed_near_hand_m_s": self.max_handle_speed_near_hand_m_s,
            "per_request_idle_s": idle,
            "per_request_swapped": list(self.swapped),
        }


def run_episode(env: ScrubNurseEnv, policy, subject: str, trial: int, max_requests: int | None = None,
                seed: int = 0, on_step: Callable | None = None) -> Episode:
    """Run ``policy`` through one procedure; ``on_step(env, obs, info, policy)`` sees each step."""
    start = time.perf_counter()
    obs, info = env.reset(seed=seed, options={"subject": subject, "trial": trial})
    policy.reset(env.unwrapped.instruments, env.unwrapped.channels)
    log = {k: [] for k in ("label", "phase", "p_give", "waiting", "predicted", "requested")}
    contacts = 0
    while True:
        obs, _, terminated, truncated, info = env.step(policy.act(obs, info))
        log["label"].append(info["oracle"]["label"])
        log["phase"].append(info["phase_name"])
        log["p_give"].append(float(getattr(policy, "p_give", np.nan)))
        log["waiting"].append(bool(info["oracle"]["waiting"]))
        log["predicted"].append(getattr(policy, "predicted", ""))
        log["requested"].append(info["oracle"]["requested"])
        contacts += int(info["robot_contacts"] > 0)
        if on_step is not None:
            on_step(env, obs, info, policy)
        done = max_requests is not None and info["requests_done"] >= max_requests
        if terminated or truncated or done:
            break
    requests = env.unwrapped.request_log()
    if max_requests is not None:
        requests = requests[:max_requests]
    return Episode(policy.name, subject, trial, requests, info["time_s"], policy.false_starts,
                   time.perf_counter() - start, log, contacts,
                   float(env.unwrapped.controller.max_speed_near_hand), int(info.get("questions", 0)),
                   float(env.unwrapped.controller.max_handle_speed_near_hand),
                   swaps(requests, env.unwrapped.controller.log, env.unwrapped.dt))


def swaps(requests: list[dict], phase_log: list, dt: float) -> list[bool]:
    """Per request: did the arm put an instrument down (``place``) between the request's start
    and its delivery? That is a swap: the staged or fetched instrument was the wrong one."""
    placed = np.array([p.time for p in phase_log if p.phase == Phase.PLACE])
    out = []
    for r in requests:
        if r["started_step"] is None:  # never shown: nothing was done for it
            out.append(False)
            continue
        end = r["delivered_step"] if r["delivered_step"] is not None else np.inf
        out.append(bool(np.any((placed >= r["started_step"] * dt) & (placed <= (end + 1) * dt))))
    return out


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
        n_served = sum(m["served"] for m in ms)
        row["idle_from_start_s_per_request"] = float(
            sum(m["idle_from_start_s_mean"] * m["served"] for m in ms) / n_served) if n_served else 0.0
        n_req = max(row["requests"], 1)
        row["wrong_delivery_rate"] = sum(m["wrong_deliveries"] for m in ms) / n_req
        row["false_starts_per_procedure"] = float(np.mean([m["false_starts"] for m in ms]))
        row["questions_per_procedure"] = float(np.mean([m.get("questions", 0) for m in ms]))
        row["robot_contacts"] = int(sum(m.get("robot_contacts", 0) for m in ms))
        for key in ("max_tool_speed_near_hand_m_s", "max_handle_speed_near_hand_m_s"):
            row[key] = float(max(m.get(key, 0.0) for m in ms))
        swapped = np.concatenate([np.asarray(m.get("per_request_swapped", []), bool) for m in ms])
        if swapped.size == idle.size:
            row["swap_share"] = float(swapped.mean()) if swapped.size else 0.0
            row["swap_idle_s"] = float(idle[swapped].mean()) if swapped.any() else 0.0
            row["no_swap_idle_s"] = float(idle[~swapped].mean()) if (~swapped).any() else 0.0
            # the swaps' part of the mean idle per request: what remains with every other
            # request served at no wait
            row["idle_from_swaps_s"] = float(idle[swapped].sum() / idle.size) if idle.size else 0.0
        out[name] = row
    if "reactive" in out:
        base = out["reactive"]["surgeon_idle_s_per_request"]
        for row in out.values():
            row["idle_reduction_vs_reactive"] = 1.0 - row["surgeon_idle_s_per_request"] / base if base else 0.0
    return out


def run_fold(corpus: Corpus, held_out: str, config: EfficiencyConfig) -> dict:
    """One held-out subject: its models (cached), thresholds, and every policy's episode."""
    start = time.perf_counter()
    turn, what, tuning = fold_models(corpus, held_out, config)
    trained = time.perf_counter() - start
    env = ScrubNurseEnv(config=EnvConfig(surgeon=config.surgeon))
    episodes = [run_episode(env, policy, held_out, config.trial, config.max_requests, seed=config.seed)
                for policy in make_policies(turn, what, config, tuning).values()]
    env.close()
    return {"subject": held_out, "tuning": tuning, "episodes": episodes, "models_s": trained,
            "fold_s": time.perf_counter() - start}


def run_efficiency(config: EfficiencyConfig = EfficiencyConfig(), corpus: Corpus | None = None,
                   progress: bool = False) -> dict:
    """Every held-out subject (in parallel with ``config.n_jobs``), every policy: the results."""
    start = time.perf_counter()
    corpus = SyntheticSurgeon(config.surgeon).corpus() if corpus is None else corpus
    subjects = list(config.subjects or corpus.subjects)
    # checked before any fold trains, not when the first episode resets
    for subject in subjects:
        if subject not in corpus.subjects:
            raise ConfigError(f"subjects: unknown subject {subject!r}; the corpus has "
                              f"{corpus.subjects}")
        if (subject, config.trial) not in corpus.recordings:
            raise ConfigError(f"trial: subject {subject!r} has no trial {config.trial}; it has "
                              f"{sorted(t for s, t in corpus.recordings if s == subject)}")
    folds = run_folds(run_fold, corpus, subjects, config, n_jobs=config.n_jobs, progress=progress,
                      desc="held-out subjects")
    episodes = [e for f in folds for e in f["episodes"]]
    return {"config": asdict(config), "policies": summarise(episodes), "anchors_s": ANCHORS,
            "tuning": {f["subject"]: f["tuning"] for f in folds},
            "episodes": [{"policy": e.policy, "subject": e.subject, "trial": e.trial, **e.metrics()}
                         for e in episodes],
            "fold_s": {f["subject"]: {"models": f["models_s"], "total": f["fold_s"]} for f in folds},
            "runtime_s": time.perf_counter() - start}


COLUMNS = [("surgeon idle / request (s)", "surgeon_idle_s_per_request", "{:.2f}"),
           ("sd", "surgeon_idle_s_per_request_sd", "{:.2f}"),
           ("idle cut vs reactive", "idle_reduction_vs_reactive", "{:.0%}"),
           ("idle from request start (s)", "idle_from_start_s_per_request", "{:.2f}"),
           ("procedure (s)", "procedure_s", "{:.1f}"),
           ("wrong deliveries", "wrong_delivery_rate", "{:.1%}"),
           ("false starts / proc.", "false_starts_per_procedure", "{:.1f}"),
           ("questions / proc.", "questions_per_procedure", "{:.1f}"),
           ("robot idle (s)", "robot_idle_s", "{:.1f}"),
           ("concurrent activity", "concurrent_activity", "{:.1%}"),
           ("functional delay (s)", "functional_delay_s_mean", "{:+.2f}"),
           ("peak tool speed near hand (m/s)", "max_tool_speed_near_hand_m_s", "{:.3f}"),
           ("peak handle speed near hand (m/s)", "max_handle_speed_near_hand_m_s", "{:.3f}"),
           ("robot contacts", "robot_contacts", "{:d}")]


def format_table(results: dict) -> str:
    """Markdown: one row per policy, with the anchors underneath, then where the idle goes."""
    lines = ["| policy | procedures | " + " | ".join(c[0] for c in COLUMNS) + " |",
             "|---|---|" + "---|" * len(COLUMNS)]
    for name, row in results["policies"].items():
        cells = [c[2].format(row[c[1]]) if c[1] in row else "" for c in COLUMNS]
        lines.append(f"| {name} | {row['procedures']} | " + " | ".join(cells) + " |")
    lines.append("")
    lines += [f"- anchor: {k}: {v:.2f} s" for k, v in results["anchors_s"].items()]
    rows = [(n, r) for n, r in results["policies"].items() if "swap_share" in r]
    if rows:
        lines += ["", "Where the idle goes: a request is a swap when the arm put an instrument down "
                  "between its start and the delivery (the staged or fetched one was wrong); the "
                  "last column is the swaps' part of the mean idle per request, what would remain "
                  "if every other request were served with no wait.", "",
                  "| policy | requests with a swap | idle of a swap (s) | idle of the others (s) | "
                  "swaps' part of the mean (s) |", "|---|---|---|---|---|"]
        lines += [f"| {n} | {r['swap_share']:.1%} | {r['swap_idle_s']:.2f} | {r['no_swap_idle_s']:.2f} "
                  f"| {r['idle_from_swaps_s']:.2f} |" for n, r in rows]
    return "\n".join(lines)


def plot(results: dict, path: Path) -> None:
    """Box plot of the surgeon's idle time per request, per policy, with the human anchor."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(results["policies"])
    idle = [[e["per_request_idle_s"] for e in results["episodes"] if e["policy"] == n] for n in names]
    idle = [np.concatenate(x) if x else np.zeros(0) for x in idle]
    fig, ax = plt.subplots(figsize=(9, 4))
    ax.boxplot(idle, showmeans=True)
    ax.set_xticks(range(1, len(names) + 1), names, rotation=20)
    for label, value in results["anchors_s"].items():
        if "mean surgeon wait" in label:
            ax.axhline(value, color="grey", ls="--", lw=1, label=f"human scrub technician {value:.2f} s")
    ax.set_ylabel("surgeon idle time per request (s)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_efficiency(results: dict, directory: str | Path, command: str) -> str:
    """Write efficiency.json, efficiency.md (produced by ``command``) and efficiency.png into
    ``directory``; returns the markdown."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    (directory / "efficiency.json").write_text(json.dumps(results, indent=2))
    cfg = results["config"]
    subjects = sorted({e["subject"] for e in results["episodes"]})
    model_s = sum(f.get("models", 0.0) for f in results.get("fold_s", {}).values())
    cache = cfg.get("cache_dir")
    where = f"they are cached under {cache}" if cache else "not cached: --no-cache"
    text = (f"Produced by `{command}` in {results['runtime_s']:.0f} s ({model_s:.0f} s of it in "
            f"training or loading the fold models, summed over folds; {where}): {len(subjects)} held-out "
            f"subjects, trial {cfg['trial']}"
            + (f", first {cfg['max_requests']} requests" if cfg["max_requests"] else ", whole procedures")
            + f", streaming TTSNet {cfg['n_features']} networks x {cfg['n_presentations']} presentations "
              "and the next-instrument model trained without the held-out subject; proactive "
              "thresholds chosen on inner folds of the training subjects. Idle per request is "
              "from the request's end to the instrument in the hand (the human anchor's measure: "
              "the surgeon's wait per exchange); 'from request start' adds the request itself.\n\n"
            + format_table(results) + "\n")
    (directory / "efficiency.md").write_text(text)
    plot(results, directory / "efficiency.png")
    return text
