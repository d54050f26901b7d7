"""The turn-taking evaluation time against corpus size: what it ran is what it reports."""

import pytest

from ornurse.experiments.eval_scaling import EvalScalingConfig, markdown, run_eval_scaling


def test_a_corpus_with_fewer_subjects_than_folds_reports_the_folds_it_ran():
    results = run_eval_scaling(EvalScalingConfig(subjects=(3,), methods=("rf-stats",), folds=5))
    row = results["rows"][0]
    assert row["folds"] == 3  # it reported the 5 asked for
    assert row["seconds_per_fold"] == pytest.approx(row["seconds"] / 3, abs=0.01)
    assert f"| 3 | {row['events']} | 3 |" in markdown(results)
