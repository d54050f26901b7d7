"""What the cues could tell: the same learner on the sensors and on the behaviour behind them.

The synthetic surgeon's streams are sensor views of a per-frame behaviour (head turn, arm
extension, hand open, hand work, speech, ...: :class:`or_env.surgeon.behaviour.Latents`), with
subject styles, noise, drift and dropouts on top. This experiment runs one learner, ``rf-stats``
(:mod:`ttsnet.baselines.rf_stats`), in the evaluation's protocol (leave-one-subject-out, the same
preprocessing, prefix training, inner-fold thresholds) twice: on the 50 sensor channels, and on
the noise-free latents of the same trials and events, leaving out the ``request`` latent (it is
the label itself; only a weak EEG change shows it). The latent run is an estimate of how much
the behaviour tells about give against keep at each tau before any sensor loses some of it:
not a bound (a better learner could do more), but a yardstick for targets. Synthetic corpus
only. Writes ``ceiling.{json,md}``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import numpy as np

from ornurse.experiments.corpora import machine, write_json_and_markdown

LEFT_OUT = ("request",)  # the label itself (see the module docstring)


@dataclass(frozen=True)
class CeilingConfig:
    seed: int = field(default=0, metadata={"help": "seed of the synthetic corpus and the forests", "min": 0})
    difficulty: str = field(default="default", metadata={"help": "the surgeon's difficulty preset"})


CONFIG = CeilingConfig


def latent_corpus(surgeon):
    """The corpus of ``surgeon`` with each recording replaced by its latents (minus
    :data:`LEFT_OUT`), the same events."""
    from or_env.channels import RATE_HZ
    from or_env.surgeon.behaviour import Latents
    from ttsnet.corpus import Corpus, Recording

    names = [f.name for f in fields(Latents) if f.name not in LEFT_OUT]
    events, recordings = [], {}
    for s in surgeon.subject_ids:
        for t in range(1, surgeon.config.n_trials + 1):
            lat, evs = surgeon.latents(s, t)
            recordings[(s, t)] = Recording(s, t, np.stack([getattr(lat, n) for n in names], axis=1))
            events.extend(evs)
    return Corpus(RATE_HZ, names, surgeon.instruments, events, recordings)


def run_ceiling(config: CeilingConfig = CeilingConfig()) -> dict:
    from or_env.surgeon import SurgeonConfig, SyntheticSurgeon
    from ttsnet.evaluate import EvalConfig, evaluate

    surgeon = SyntheticSurgeon(SurgeonConfig(seed=config.seed, difficulty=config.difficulty))
    eval_config = EvalConfig(methods=("rf-stats",), seed=config.seed)
    views = {"sensors": surgeon.corpus(), "latents": latent_corpus(surgeon)}
    results = {name: evaluate(corpus, eval_config)["methods"]["rf-stats"]
               for name, corpus in views.items()}
    return {"config": asdict(config), "channels": {k: v.channels for k, v in views.items()},
            "events": len(views["sensors"].events), "views": results, "machine": machine()}


def markdown(results: dict) -> str:
    from ttsnet.report import f1_table, ranking_table

    labels = {"sensors": "rf-stats on the 50 sensor channels",
              "latents": f"rf-stats on the {len(results['channels']['latents'])} behaviour "
                         "latents (noise-free)"}
    cfg = results["config"]
    lines = [f"`{results.get('command', '')}`", "",
             f"Synthetic corpus (SurgeonConfig(seed={cfg['seed']}, difficulty="
             f"{cfg['difficulty']!r}): {results['events']} events), "
             f"{len(results['views']['sensors']['folds'])} leave-one-subject-out folds, the "
             f"evaluation's protocol; the same learner on the sensors and on the "
             f"behaviour behind them (latents: {', '.join(results['channels']['latents'])}; "
             f"left out: {', '.join(LEFT_OUT)}, the label itself). F1 of give, mean over folds:",
             "", f1_table(results["views"], labels, paper=None), "",
             "ROC AUC and fraction predicted give:", "",
             ranking_table(results["views"], labels, taus=("0.1", "0.5", "1.0")), "",
             "The latent row estimates what the behaviour tells before any sensor loses some of "
             "it: a yardstick, not a bound (a better learner could do more)."]
    return "\n".join(lines) + "\n"


def write_ceiling(results: dict, directory: Path) -> list[Path]:
    return write_json_and_markdown(results, directory, "ceiling", markdown)
