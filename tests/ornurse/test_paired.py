"""Fold-by-fold comparison of two methods."""

import pytest

from ornurse.experiments.paired import paired


def test_paired_compares_only_the_subjects_both_were_scored_on():
    a = {"S01": 0.75, "S02": 0.75, "S03": 0.25, "S04": 0.5}
    b = {"S01": 0.5, "S02": 0.5, "S03": 0.5, "S05": 0.9}
    result = paired(a, b)
    assert (result.n, result.ahead) == (3, 2)
    assert result.mean == pytest.approx(0.25 / 3)
    assert result.cells()[:2] == ["+0.083", "2 of 3"]


def test_identical_scores_give_p_one_and_too_few_subjects_give_none():
    assert paired({"a": 0.5, "b": 0.6}, {"a": 0.5, "b": 0.6}).p == 1.0
    assert paired({"a": 0.5}, {"a": 0.4, "b": 0.6}) is None
