"""The experiments behind the README's tables and figures.

Each module is one experiment with a ``Config`` dataclass (its command line, through
:mod:`ornurse.experiments.options`), ``run_<name>(config) -> dict`` (the measurement: a JSON-able
dictionary) and ``write_<name>(results, directory) -> list[Path]`` (tables, JSON and figures).
``ornurse bench NAME`` and ``benchmarks/NAME.py`` are thin front ends over them; the registry
below names, for each experiment, its module and those three attributes.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from types import ModuleType
from typing import Callable


@dataclass(frozen=True)
class Experiment:
    """Where an experiment lives: ``module`` holds ``config`` (class), ``run`` and ``write``."""

    name: str
    module: str
    summary: str

    def load(self) -> ModuleType:
        return importlib.import_module(self.module)

    @property
    def config(self) -> type:
        return getattr(self.load(), "CONFIG")

    @property
    def run(self) -> Callable[..., dict]:
        return getattr(self.load(), f"run_{self.name}")

    @property
    def write(self) -> Callable[..., list]:
        return getattr(self.load(), f"write_{self.name}")


EXPERIMENTS: dict[str, Experiment] = {e.name: e for e in (
    Experiment("figure14", "ornurse.experiments.figure14",
               "TTSNet against the baselines (paper Fig. 14), leave-one-subject-out F1(tau)"),
    Experiment("figures", "ornurse.experiments.figures",
               "TTSNet experiments: Figs. 12, 13, 15, 16, NHNF bins, partial-observation modes"),
    Experiment("calibration", "ornurse.experiments.calibration",
               "synthetic surgeon difficulty, calibrated with simple baselines only"),
    Experiment("streaming", "ornurse.experiments.streaming",
               "streaming TTSNet: per-frame latency, memory, detection"),
    Experiment("ceiling", "ornurse.experiments.ceiling",
               "what the cues could tell: rf-stats on the sensors and on the behaviour behind them"),
    Experiment("learning_curve", "ornurse.experiments.learning_curve",
               "the same held-out subjects, more training subjects: does a gap or a target close?"),
    Experiment("eval_scaling", "ornurse.experiments.eval_scaling",
               "turn-taking evaluation time against corpus size"),
    Experiment("objects_scaling", "ornurse.experiments.objects_scaling",
               "next-instrument evaluation time against trial length"),
    Experiment("table3", "ornurse.experiments.table3",
               "next-instrument prediction: Table 3, the robot's model, the Bayes limit"),
)}
