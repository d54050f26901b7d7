"""The streaming benchmark's report: what it reads beside its own results."""

from __future__ import annotations

import json

import pytest

from ornurse.experiments.streaming import _offline_f1


@pytest.mark.parametrize("text", ['{"curves": ', "{}", '{"curves": {"svm": [1]}}',
                                  '{"curves": {"svm": {"f1": {"0.1": "x"}}}}'])
def test_an_unreadable_fig12_result_leaves_out_the_comparison_and_says_so(tmp_path, capsys, text):
    # before: JSONDecodeError, KeyError or AttributeError after the whole benchmark had run,
    # before streaming.json was written
    (tmp_path / "fig12.json").write_text(text)
    assert _offline_f1(tmp_path / "fig12.json") is None
    assert "fig12.json: no offline SVM F1 to compare with" in capsys.readouterr().err


def test_a_fig12_result_gives_the_svm_curve_and_none_is_no_comparison(tmp_path):
    (tmp_path / "fig12.json").write_text(json.dumps({"curves": {"svm": {"f1": {"0.1": 0.5}}}}))
    assert _offline_f1(tmp_path / "fig12.json") == {"0.1": 0.5}
    assert _offline_f1(tmp_path / "absent.json") is None
