"""The Fig. 14 report's fold-by-fold comparison of TTSNet against the other methods."""

import pytest

from ornurse.experiments.figure14 import paired_table


def method(f1_by_subject, roc_by_subject):
    return {"folds": [{"subject": s, "f1": {"0.1": f, "1.0": f}, "roc_auc": {"0.1": r}}
                      for s, f, r in zip("abcdef", f1_by_subject, roc_by_subject)]}


def test_paired_table_gives_the_mean_difference_the_folds_ahead_and_a_wilcoxon_p():
    methods = {"ttsnet": method([0.75, 0.75, 0.75, 0.25, 0.75, 0.75], [0.7] * 6),
               "rf-stats": method([0.5] * 6, [0.7] * 6)}
    row = paired_table(methods).splitlines()[-1].split(" | ")
    # F1 curves are flat, so each fold's AUC is its F1: differences +0.25 x 5 and -0.25 once
    assert row[1] == "+0.167" and row[2] == "5 of 6"
    assert float(row[3]) == pytest.approx(0.219, abs=1e-3)
    assert row[4:6] == ["+0.000", "0 of 6"] and row[6].startswith("1.000")


def test_paired_table_skips_a_ranking_the_method_does_not_have():
    methods = {"ttsnet": method([0.6] * 6, [0.7] * 6),
               "hmm": {"folds": [{"subject": s, "f1": {"0.1": 0.5}, "roc_auc": {"0.1": None}}
                                 for s in "abcdef"]}}
    row = paired_table(methods).splitlines()[-1]
    assert row.endswith("| - | - | - |")
