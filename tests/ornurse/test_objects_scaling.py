"""The next-instrument scaling experiment: corpora of growing trial length from one grammar."""

from dataclasses import replace

import pytest

from ornurse.experiments.objects_scaling import (
    ObjectsScalingConfig,
    markdown,
    markov_sequences,
    run_objects_scaling,
)
from ttsnet.errors import ConfigError

SMALL = ObjectsScalingConfig(lengths=(6, 12), subjects=3, trials=2, instruments=4, seed=5,
                             online=0)


def test_every_trial_has_the_length_asked_for_and_a_seed_gives_the_same_sequences():
    sequences, names = markov_sequences(SMALL, 12)
    assert len(sequences) == 6 and {len(s) for s in sequences.values()} == {12}
    assert set().union(*map(set, sequences.values())) <= set(names) and len(names) == 4
    assert markov_sequences(SMALL, 12) == (sequences, names)
    assert markov_sequences(ObjectsScalingConfig(subjects=3, trials=2, instruments=4, seed=6),
                            12)[0] != sequences


def test_the_report_has_a_row_per_length_with_each_methods_cost_and_scores():
    results = run_objects_scaling(SMALL)
    assert [r["length"] for r in results["rows"]] == [6, 12]
    assert [r["requests"] for r in results["rows"]] == [36, 72]
    for row in results["rows"]:
        assert set(row["methods"]) == {"counts", "robot"}
        assert all(0.0 <= m["top1"] <= 1.0 and m["cpu_s"] >= 0.0 for m in row["methods"].values())
    assert set(results["growth_exponent"]) == {"counts", "robot"}
    assert "| 12 | 72 |" in markdown(results)
    assert results["online"] is None and "during a trial" not in markdown(results)


def test_the_robot_asked_during_a_trial_is_timed_against_recounting_with_the_same_answers():
    results = run_objects_scaling(replace(SMALL, methods=("robot",), online=250))
    online = results["online"]
    assert online["requests"] == 250 and "chosen" in online
    for name, timed in online.items():
        if name == "requests":
            continue
        assert timed["same_probabilities"] is True
        assert set(timed["carried_ms"]) == set(timed["recounted_ms"]) == {"first", "middle",
                                                                          "last"}
        assert all(v > 0 for v in timed["carried_ms"].values())
    if online["chosen"]["model"]["feature_C"] is None:  # then the mixture is timed beside it
        assert online["mixture"]["model"]["ngram_weight"] == 0.7
    assert "| 75-174 |" in markdown(results)  # the middle 100 of 250 requests
    with pytest.raises(ConfigError, match="online must be >= 0"):
        run_objects_scaling(replace(SMALL, online=-1))


def test_a_corpus_that_leave_one_subject_out_cannot_split_is_a_config_error():
    with pytest.raises(ConfigError, match="subjects >= 2"):
        markov_sequences(ObjectsScalingConfig(subjects=1), 10)


def test_the_growth_exponent_is_the_log_log_slope_and_none_for_times_too_short_to_measure():
    from ornurse.experiments.corpora import growth_exponent

    assert growth_exponent([100, 200, 400], [1.0, 2.0, 4.0]) == pytest.approx(1.0)
    assert growth_exponent([100, 200, 400], [1.0, 4.0, 16.0]) == pytest.approx(2.0)
    assert growth_exponent([100, 200], [0.0, 0.3]) is None  # 0.0: below the timer's resolution
    assert growth_exponent([100], [1.0]) is None
