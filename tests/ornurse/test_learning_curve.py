"""The learning-curve experiment: the same held-out subjects in every corpus size."""

import pytest

from ornurse.experiments.corpora import fingerprint, subset
from ornurse.experiments.learning_curve import LearningCurveConfig, markdown, run_learning_curve
from or_env.surgeon import SurgeonConfig, SyntheticSurgeon
from ttsnet.errors import ConfigError


def test_a_larger_corpus_holds_the_smaller_ones_subjects_unchanged():
    small = SyntheticSurgeon(SurgeonConfig(n_subjects=3, n_trials=1, seed=2)).corpus()
    large = SyntheticSurgeon(SurgeonConfig(n_subjects=5, n_trials=1, seed=2)).corpus()
    held = ["S01", "S02"]
    assert fingerprint(subset(small, held)) == fingerprint(subset(large, held))
    assert len(subset(large, held).events) == sum(e.subject in held for e in small.events)
    assert fingerprint(subset(small, ["S01"])) != fingerprint(subset(large, ["S02"]))


@pytest.mark.parametrize("subjects,folds", [((12, 24), 13), ((4, 8), 1)])
def test_corpus_sizes_must_hold_the_held_out_subjects(subjects, folds):
    with pytest.raises(ConfigError, match="learning_curve"):
        run_learning_curve(LearningCurveConfig(subjects=subjects, folds=folds))


def test_the_report_has_a_row_per_method_and_corpus_size():
    f1 = {"0.1": 0.5, "0.5": 0.6, "1.0": 0.7}
    folds = [{"subject": s, "f1": f1, "roc_auc": {"0.1": 0.6}} for s in ("S01", "S02")]
    curve = {"f1": f1, "auc": 0.6, "roc_auc": {"0.1": 0.6, "0.5": 0.7, "1.0": 0.8}, "folds": folds}
    rows = [{"subjects": n, "training_subjects": n - 1, "seconds": 1.0,
             "methods": {"ttsnet": curve, "rf-stats": curve}} for n in (12, 24)]
    results = {"config": {"seed": 0, "quick": False, "jobs": 2, "methods": ["ttsnet", "rf-stats"]},
               "machine": {"cores": 2}, "held_out": ["S01", "S02"], "rows": rows}
    text = markdown(results)
    assert text.count("| TTSNet |") == 2 and "| TTSNet | 23 | 0.500 | 0.600 | 0.700 | 0.600 |" in text
    assert "S01..S02" in text and "24 subjects 1 s" in text
    # one paired table per size: the same per-fold scores differ by nothing
    assert text.count("training subjects:") == 2
    assert "| random forest on per-channel statistics | +0.000 | 0 of 2 | 1.000 |" in text
