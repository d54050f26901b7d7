"""The procedure model: a stochastic request grammar for a mock abdominal incision and closure.

The surgeon asks for one of six instruments (``or_env.channels.INSTRUMENTS``, ids 1..6) about
14 times a trial (issue 3; paper section VI.A: 846 requests in 12 subjects x 5 trials). The grammar
has five phases; each probability below is the population value, and every subject perturbs it
with a preference drawn once per subject (:func:`sample_preferences`):

1. Incision: ``scalpel``; with ``p_scalpel_repeat`` a second ``scalpel`` after the exposure
   phase (deepening the cut).
2. Exposure: ``forceps`` and ``retractor``, forceps first with the subject's ``p_forceps_first``
   (population mean 0.5; subjects differ in their habit).
3. Dissection: ``scissors``; then ``forceps`` with ``p_dissection_forceps``; then ``scissors``
   again with ``p_dissection_scissors``.
4. Hemostasis: k ``hemostat`` requests, k in 2..5 with ``hemostat_probs`` (the paper's
   hemostat/needle confusion: a run of hemostats always precedes the first needle).
5. Closure: 2 layers (fascia, skin), a third (peritoneum) with ``p_third_layer``; each layer is
   ``needle``, then ``forceps`` with ``p_layer_forceps``, then ``scissors`` (cutting the suture)
   with ``p_layer_scissors``.

Expected requests per trial: 1.25 + 2 + 1.65 + 3.55 + 2.3 x 2.5 = 14.2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ttsnet.checks import config_numbers, is_int
from ttsnet.errors import ConfigError


@dataclass(frozen=True)
class ProcedureGrammar:
    """Population probabilities of the request grammar (see the module docstring)."""

    p_scalpel_repeat: float = 0.25
    p_forceps_first: float = 0.5
    p_dissection_forceps: float = 0.35
    p_dissection_scissors: float = 0.30
    hemostat_counts: tuple[int, ...] = (2, 3, 4, 5)
    hemostat_probs: tuple[float, ...] = (0.15, 0.35, 0.30, 0.20)
    p_third_layer: float = 0.30
    p_layer_forceps: float = 0.70
    p_layer_scissors: float = 0.80
    # How strongly a subject's habits depart from the population: Beta/Dirichlet concentration
    # (larger = subjects closer to the population values).
    preference_concentration: float = 12.0

    def __post_init__(self) -> None:
        config_numbers(self, ranges=False)  # NaN and inf failed deep in the sampler
        if not all(is_int(n, 1, 1000) for n in self.hemostat_counts):
            raise ConfigError(f"ProcedureGrammar.hemostat_counts must be integers in 1..1000, got "
                              f"{self.hemostat_counts!r}")
        if len(self.hemostat_counts) != len(self.hemostat_probs) or not self.hemostat_counts:
            raise ConfigError("ProcedureGrammar: hemostat_counts and hemostat_probs differ in length")
        if abs(sum(self.hemostat_probs) - 1.0) > 1e-9 or min(self.hemostat_probs) < 0:
            raise ConfigError("ProcedureGrammar: hemostat_probs must be a probability vector")
        if self.preference_concentration <= 0:
            raise ConfigError("ProcedureGrammar: preference_concentration must be > 0")


@dataclass(frozen=True)
class ProcedurePreferences:
    """One subject's habits: the grammar's probabilities as this surgeon realises them."""

    p_scalpel_repeat: float
    p_forceps_first: float
    p_dissection_forceps: float
    p_dissection_scissors: float
    hemostat_probs: tuple[float, ...]
    p_third_layer: float
    p_layer_forceps: float
    p_layer_scissors: float


def _beta_around(rng: np.random.Generator, p: float, concentration: float) -> float:
    if p in (0.0, 1.0):
        return p
    return float(rng.beta(p * concentration, (1.0 - p) * concentration))


def sample_preferences(rng: np.random.Generator,
                       grammar: ProcedureGrammar = ProcedureGrammar()) -> ProcedurePreferences:
    """Draw one subject's preferences: each probability ~ Beta with the population mean."""
    c = grammar.preference_concentration
    hem = rng.dirichlet(np.asarray(grammar.hemostat_probs) * c + 1e-9)
    return ProcedurePreferences(
        p_scalpel_repeat=_beta_around(rng, grammar.p_scalpel_repeat, c),
        p_forceps_first=_beta_around(rng, grammar.p_forceps_first, c / 4),  # habits differ most here
        p_dissection_forceps=_beta_around(rng, grammar.p_dissection_forceps, c),
        p_dissection_scissors=_beta_around(rng, grammar.p_dissection_scissors, c),
        hemostat_probs=tuple(float(v) for v in hem),
        p_third_layer=_beta_around(rng, grammar.p_third_layer, c),
        p_layer_forceps=_beta_around(rng, grammar.p_layer_forceps, c),
        p_layer_scissors=_beta_around(rng, grammar.p_layer_scissors, c),
    )


def sample_requests(rng: np.random.Generator, prefs: ProcedurePreferences,
                    grammar: ProcedureGrammar = ProcedureGrammar()) -> list[str]:
    """One trial's requested instruments in order (names of ``or_env.channels.INSTRUMENTS``)."""
    seq = ["scalpel"]
    exposure = ["forceps", "retractor"]
    if rng.random() >= prefs.p_forceps_first:
        exposure.reverse()
    seq += exposure
    if rng.random() < prefs.p_scalpel_repeat:
        seq.append("scalpel")
    seq.append("scissors")
    if rng.random() < prefs.p_dissection_forceps:
        seq.append("forceps")
    if rng.random() < prefs.p_dissection_scissors:
        seq.append("scissors")
    k = int(rng.choice(np.asarray(grammar.hemostat_counts), p=np.asarray(prefs.hemostat_probs)))
    seq += ["hemostat"] * k
    n_layers = 2 + int(rng.random() < prefs.p_third_layer)
    for _ in range(n_layers):
        seq.append("needle")
        if rng.random() < prefs.p_layer_forceps:
            seq.append("forceps")
        if rng.random() < prefs.p_layer_scissors:
            seq.append("scissors")
    return seq
