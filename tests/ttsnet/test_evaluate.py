"""Leave-one-subject-out evaluation and the ``ttsnet eval`` command."""

import argparse
import json

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from or_env.surgeon import SurgeonConfig, SyntheticSurgeon
from ornurse.cli import main
from ornurse.commands.eval import tau_heads as tau_heads_option
from ttsnet.corpus import Corpus, Recording, save_corpus
from ttsnet.errors import ConfigError
from ttsnet.evaluate import (
    DEFAULT_TAUS,
    EvalConfig,
    auc,
    evaluate,
    summarise,
    tau_key,
    with_history,
)
from ttsnet.heads import HEADS
from ttsnet.model import TTSNetClassifier


@pytest.fixture(scope="module")
def small_corpus():
    return SyntheticSurgeon(SurgeonConfig(n_subjects=3, n_trials=1, seed=1)).corpus()


TINY = dict(n_presentations=30, n_features=2, taus=(0.1, 0.5, 1.0), max_folds=2)


def test_auc_of_a_constant_curve_is_that_constant_and_of_a_ramp_its_mean():
    assert auc(DEFAULT_TAUS, [0.7] * 10) == pytest.approx(0.7)
    assert auc([0.0, 1.0], [0.0, 1.0]) == pytest.approx(0.5)
    assert auc([0.5], [0.3]) == pytest.approx(0.3)


def test_summary_gives_mean_median_and_mad_per_tau():
    folds = [{"subject": s, "f1": {"0.5": v}} for s, v in zip("abc", (0.2, 0.4, 0.9))]
    s = summarise(folds, (0.5,))
    assert s["f1"]["0.5"] == pytest.approx(0.5)
    assert s["f1_median"]["0.5"] == pytest.approx(0.4)
    assert s["f1_mad"]["0.5"] == pytest.approx(0.2)


def test_results_follow_the_documented_schema(small_corpus):
    results = evaluate(small_corpus, EvalConfig(**dict(TINY, methods=("ttsnet", "no-snn"))))
    assert set(results) == {"corpus", "config", "methods", "runtime_s"}
    ttsnet = results["methods"]["ttsnet"]
    assert list(ttsnet["f1"]) == ["0.1", "0.5", "1.0"]
    assert [f["subject"] for f in ttsnet["folds"]] == small_corpus.subjects[:2]
    for name in ("ttsnet", "no-snn"):
        method = results["methods"][name]
        for key in ("f1", "roc_auc", "give_rate"):
            assert list(method[key]) == ["0.1", "0.5", "1.0"]
            assert all(0.0 <= v <= 1.0 for v in method[key].values())
            assert all(list(fold[key]) == ["0.1", "0.5", "1.0"] for fold in method["folds"])
        assert 0 <= method["single_class_folds"] <= 2
    assert results["corpus"]["give"] + results["corpus"]["keep"] == results["corpus"]["events"]


def test_taus_off_the_tenths_keep_a_column_each(small_corpus):
    taus = (0.05, 0.1, 0.15, 0.33, 1.0)
    results = evaluate(small_corpus, EvalConfig(methods=("hmm",), taus=taus, max_folds=1))
    keys = ["0.05", "0.1", "0.15", "0.33", "1.0"]
    hmm = results["methods"]["hmm"]
    assert [tau_key(t) for t in taus] == keys
    assert list(hmm["f1"]) == keys and list(hmm["folds"][0]["roc_auc"]) == keys
    assert hmm["auc"] == pytest.approx(auc(taus, [hmm["f1"][k] for k in keys]))


def test_a_held_out_subject_without_give_events_is_named_in_a_warning_and_the_results(
        small_corpus):
    keeper = small_corpus.subjects[-1]
    events = [e for e in small_corpus.events if e.subject != keeper or e.label == "keep"]
    corpus = Corpus(small_corpus.rate_hz, small_corpus.channels, small_corpus.instruments, events,
                    small_corpus.recordings)
    with pytest.warns(UserWarning, match=rf"held-out subjects \['{keeper}'\] have no give event"):
        results = evaluate(corpus, EvalConfig(methods=("hmm",), taus=(0.5, 1.0)))
    assert results["corpus"]["subjects_without_give_events"] == [keeper]
    assert results["methods"]["hmm"]["folds"][-1]["f1"] == {"0.5": 0.0, "1.0": 0.0}


def test_a_subject_with_signals_but_no_events_is_never_held_out_and_is_reported(small_corpus):
    signals = next(iter(small_corpus.recordings.values())).signals
    silent = Recording("ZZ", 1, signals)
    corpus = Corpus(small_corpus.rate_hz, small_corpus.channels, small_corpus.instruments,
                    small_corpus.events, {**small_corpus.recordings, ("ZZ", 1): silent})
    results = evaluate(corpus, EvalConfig(methods=("hmm",), taus=(0.5, 1.0)))
    assert [f["subject"] for f in results["methods"]["hmm"]["folds"]] == small_corpus.subjects
    assert results["corpus"]["subjects_without_events"] == ["ZZ"]
    two_silent = Corpus(corpus.rate_hz, corpus.channels, corpus.instruments,
                        [e for e in corpus.events if e.subject == corpus.subjects[0]],
                        corpus.recordings)
    with pytest.raises(ValueError, match="two subjects with events.*with signals but no events"):
        evaluate(two_silent, EvalConfig(methods=("hmm",)))


def test_the_mean_roc_auc_skips_folds_without_a_score():
    folds = [{"subject": s, "f1": {"0.5": 0.5}, "roc_auc": {"0.5": v}, "give_rate": {"0.5": g}}
             for s, v, g in zip("abc", (0.6, None, 0.8), (0.4, 1.0, 0.5))]
    s = summarise(folds, (0.5,))
    assert s["roc_auc"]["0.5"] == pytest.approx(0.7)
    assert s["give_rate"]["0.5"] == pytest.approx(1.9 / 3)
    assert s["single_class_folds"] == 1


def test_events_with_history_repeat_the_first_frame_before_the_recording():
    stream = np.arange(10.0)[:, None]
    assert with_history(stream, 5, 8, 3)[:, 0].tolist() == [2, 3, 4, 5, 6, 7]
    assert with_history(stream, 1, 3, 3)[:, 0].tolist() == [0, 0, 0, 1, 2]


def test_the_paper_reading_is_this_projects_earlier_configuration():
    params = EvalConfig.paper_config().ttsnet_params()
    assert params["head"] == "paper" and params["kernels"] == ("RS", "FS")
    assert params["filter_mode"] == "centred" and params["train_taus"] is None
    assert EvalConfig.paper_config().lead_in == 0
    default = EvalConfig().ttsnet_params()
    assert default["kernels"] == ("RS", "LTS") and default["lead_in"] > 0


def test_the_stimulus_current_reaches_the_default_reading_and_the_paper_reading_keeps_20():
    assert EvalConfig(i_stim=45.0).ttsnet_params()["i_stim"] == 45.0
    assert "i_stim" not in EvalConfig.paper_config().ttsnet_params()
    assert TTSNetClassifier().i_stim == 20.0  # section IV.B
    with pytest.raises(ConfigError, match="i_stim"):
        EvalConfig(i_stim=0.0)
    with pytest.raises(ConfigError, match="paper reading"):
        EvalConfig.paper_config(i_stim=45.0)


def test_tau_heads_reach_the_default_reading_only_and_unknown_ones_are_rejected():
    assert EvalConfig().ttsnet_params()["tau_heads"] == ("trees",)
    assert EvalConfig(tau_heads=()).ttsnet_params()["tau_heads"] == ()
    assert "tau_heads" not in EvalConfig.paper_config().ttsnet_params()
    assert TTSNetClassifier().tau_heads is None
    with pytest.raises(ConfigError, match="tau_heads: unknown heads \\['forest'\\]"):
        EvalConfig(tau_heads=("forest",))
    for bad in ("trees", None):
        with pytest.raises(ConfigError, match="tau_heads must be a tuple of head names"):
            EvalConfig(tau_heads=bad)
    with pytest.raises(ConfigError, match="each head once"):
        EvalConfig(tau_heads=("trees", "trees"))
    with pytest.raises(ConfigError, match="tau_heads applies to the default reading"):
        EvalConfig.paper_config(tau_heads=("linear",))


@given(st.lists(st.sampled_from(HEADS), min_size=1, max_size=4, unique=True))
def test_the_tau_heads_option_reads_comma_separated_heads_or_none(names):
    assert tau_heads_option(",".join(names)) == tuple(names)
    assert tau_heads_option(" , ".join(names)) == tuple(names)
    assert tau_heads_option("none") == ()
    with pytest.raises(argparse.ArgumentTypeError, match="expected 'none' or comma-separated heads"):
        tau_heads_option(",".join(names) + ",forest")


def test_the_old_configuration_runs_on_the_same_folds_as_the_paper_reading_alone(small_corpus):
    config = EvalConfig(**dict(TINY, max_folds=1, methods=("ttsnet-paper",)))
    fold = evaluate(small_corpus, config)["methods"]["ttsnet-paper"]["folds"][0]
    assert "classifier_params" in fold["fit"] and len(fold["fit"]["features"]) == 10
    paper = EvalConfig.paper_config(**dict(TINY, max_folds=1, n_features=10))
    alone = evaluate(small_corpus, paper)["methods"]["ttsnet"]["folds"][0]
    assert fold["f1"] == alone["f1"] and fold["roc_auc"] == alone["roc_auc"]


def test_the_same_seed_gives_the_same_results(small_corpus):
    config = EvalConfig(**dict(TINY, max_folds=1))
    a, b = evaluate(small_corpus, config), evaluate(small_corpus, config)
    assert a["methods"] == b["methods"]


def test_folds_run_on_a_dask_local_cluster_with_the_same_numbers(small_corpus):
    pytest.importorskip("dask.distributed")
    config = EvalConfig(**TINY)
    local = evaluate(small_corpus, config)
    dask = evaluate(small_corpus, config, backend="dask")
    for d, l in zip(dask["methods"]["ttsnet"]["folds"], local["methods"]["ttsnet"]["folds"]):
        assert {k: d[k] for k in ("subject", "f1", "roc_auc", "give_rate")} == \
            {k: l[k] for k in ("subject", "f1", "roc_auc", "give_rate")}
        # the inner-fold thresholds may differ in the last digits between processes (BLAS
        # results are not bit-reproducible across them); the scores above are identical
        assert d["fit"]["thresholds"] == pytest.approx(l["fit"]["thresholds"], rel=1e-6, abs=1e-9)
        assert d["fit"]["view"] == l["fit"]["view"] and d["fit"]["features"] == l["fit"]["features"]


def test_fewer_than_two_subjects_is_a_clear_error(small_corpus):
    one = Corpus(small_corpus.rate_hz, small_corpus.channels, small_corpus.instruments,
                 [e for e in small_corpus.events if e.subject == small_corpus.subjects[0]],
                 {k: r for k, r in small_corpus.recordings.items() if k[0] == small_corpus.subjects[0]})
    with pytest.raises(ValueError, match="at least two subjects"):
        evaluate(one, EvalConfig(**TINY))


@pytest.mark.parametrize("bad,message", [
    (dict(methods=("nope",)), "unknown"),
    (dict(taus=(0.0,)), "tau must lie in"),
    (dict(taus=()), "at least one tau"),
    (dict(taus=(0.5, 0.5)), "each tau once"),
    (dict(taus=(0.1, 0.1000000001)), "each tau once"),
    (dict(taus=0.5), "a tuple of at least one tau"),
    (dict(max_folds=1.5), "max_folds must be an integer >= 1 or None, got 1.5"),
    (dict(max_folds=True), "max_folds must be an integer"),
    (dict(bin_counts=(0,)), r"bin_counts must be positive integers \(or None\), got \[0\]"),
    (dict(time_bin_counts=(2.5,)), "time_bin_counts must be positive integers"),
    (dict(bin_counts=8), "bin_counts must be a sequence of positive integers"),
])
def test_bad_configuration_is_rejected(bad, message):
    with pytest.raises(ValueError, match=message):
        EvalConfig(**bad)


def test_eval_command_writes_results_json(small_corpus, tmp_path, capsys):
    save_corpus(small_corpus, tmp_path / "c")
    code = main(["eval", str(tmp_path / "c"), "--out", str(tmp_path / "r.json"), "--quick",
                 "--taus", "0.2,1.0", "--i-stim", "30", "--tau-heads", "none"])
    assert code == 0
    results = json.loads((tmp_path / "r.json").read_text())
    assert list(results["methods"]["ttsnet"]["f1"]) == ["0.2", "1.0"]
    assert results["config"]["quick"] is True and results["config"]["i_stim"] == 30.0
    assert results["config"]["tau_heads"] == []  # "none": no per-tau challengers
    assert all(f["fit"]["tau_heads"] == {} for f in results["methods"]["ttsnet"]["folds"])
    out = capsys.readouterr().out
    assert "| ttsnet |" in out and "ROC@0.2" in out


def test_the_eval_command_offers_the_heads_the_model_has():
    from ornurse.commands import eval as eval_command
    assert eval_command.HEADS == HEADS


def test_eval_command_runs_the_paper_configuration(small_corpus, tmp_path):
    save_corpus(small_corpus, tmp_path / "c")
    code = main(["eval", str(tmp_path / "c"), "--out", str(tmp_path / "r.json"), "--quick",
                 "--taus", "1.0", "--config", "paper"])
    assert code == 0
    results = json.loads((tmp_path / "r.json").read_text())
    assert results["config"]["reading"] == "paper" and results["config"]["kernels"] == ["RS", "FS"]


def test_eval_command_reports_a_missing_corpus_in_one_line(tmp_path, capsys):
    code = main(["eval", str(tmp_path / "none"), "--out", str(tmp_path / "r.json")])
    assert code == 2
    err = capsys.readouterr().err
    assert "error" in err and "Traceback" not in err


def test_the_f1_curve_area_needs_one_f1_per_distinct_tau():
    with pytest.raises(ValueError, match="one F1 per tau, got 2 taus"):
        auc([0.1, 0.5], [0.3])
    with pytest.raises(ValueError, match="distinct taus"):
        auc([0.5, 0.5], [0.3, 0.4])
    assert auc([0.1, 0.5], [0.2, 0.4]) == pytest.approx(0.3)
