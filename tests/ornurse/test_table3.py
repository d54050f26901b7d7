"""The Table 3 experiment: both protocols, events-only corpora, the grammar's Bayes limit."""

from __future__ import annotations

import json

import numpy as np
import pytest

from or_env.channels import INSTRUMENTS
from or_env.procedure import ProcedureGrammar, sample_preferences, sample_requests
from ornurse.experiments.table3 import (
    Table3Config,
    bayes_limit,
    method_table,
    run_table3,
    write_table3,
)
from ttsnet.corpus import Corpus, Event, save_corpus


def grammar_corpus(n_subjects=3, n_trials=3, seed=0) -> Corpus:
    """Request sequences of the synthetic surgeon's grammar, as an events-only corpus."""
    rng = np.random.default_rng(seed)
    grammar = ProcedureGrammar()
    events = []
    for s in range(n_subjects):
        prefs = sample_preferences(rng, grammar)
        for t in range(1, n_trials + 1):
            for k, name in enumerate(sample_requests(rng, prefs, grammar)):
                events.append(Event(f"S{s}", t, 30 * k, 30 * k + 10, "give", name))
    return Corpus(20.0, [], list(INSTRUMENTS), events)


def test_the_bayes_limit_of_the_grammar_is_near_four_in_five_right():
    limit = bayes_limit(grammar_corpus(), n_trials=3000, seed=0)
    expected = limit["expected"]
    assert 0.76 < expected["top1"] < 0.83 and expected["top2"] > 0.95
    assert limit["corpus"]["folds"][0]["subject"] == "S0"
    first = limit["corpus"]["reliability"][-1]  # every trial opens with a certain scalpel
    assert first["n"] >= 9 and first["accuracy"] > 0.9


def test_close_calls_are_the_habit_branches_and_fresh_subjects_refit_the_robot_on_as_many():
    corpus = grammar_corpus()
    seqs = corpus.instrument_sequences()
    ids = {n: i + 1 for i, n in enumerate(corpus.instruments)}
    y = np.asarray([ids[n] for names in seqs.values() for n in names])
    oracle = np.eye(len(ids))[y - 1]  # one-hot of the truth, in the corpus's request order
    limit = bayes_limit(corpus, n_trials=3000, seed=0, held_out={"oracle": oracle},
                        fresh_draws=1)
    close = limit["close_calls"]
    # every trial's second request is the forceps-or-retractor habit (population 0.5 : 0.5)
    assert close["requests"] >= 9 and close["threshold"] == 0.6
    assert close["top1"]["oracle"] == 1.0 and close["top1"]["bayes"] <= 0.75
    fresh = limit["fresh_subjects"]
    assert (fresh["subjects"], fresh["trials_per_subject"], len(fresh["draws"])) == (2, 3, 1)
    assert 0.4 < fresh["top1"]["mean"] <= 1.0 and fresh["top1"]["sd"] == 0.0
    assert fresh["median"]["min"] == fresh["median"]["max"] == fresh["draws"][0]["median"]
    assert set(fresh["draws"][0]) == {"median", "f1_pooled", "top1", "log_loss", "close_calls_top1"}


@pytest.mark.parametrize("no_oversampling, stem", [(False, "table3"), (True, "next_instrument")])
def test_the_experiment_reads_an_events_only_corpus_and_names_its_protocol(tmp_path,
                                                                          no_oversampling, stem):
    save_corpus(grammar_corpus(), tmp_path / "corpus")
    config = Table3Config(corpus=tmp_path / "corpus", no_oversampling=no_oversampling,
                          methods=("naive_bayes", "counts", "robot"), jobs=1)
    results = run_table3(config)
    assert "bayes_limit" not in results  # only the synthetic default corpus has a grammar
    assert results["oversample"] is not no_oversampling
    paths = write_table3(results, tmp_path / "out")
    assert [p.name for p in paths] == [f"{stem}.json", f"{stem}.md", f"{stem}.png"]
    text = paths[1].read_text()
    assert results["protocol"] in text and "| Robot (calibrated model) |" in text
    assert json.loads(paths[0].read_text())["corpus"]["subjects"] == 3
    assert method_table(results).count("\n") == 2 + 3 - 1
