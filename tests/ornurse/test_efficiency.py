"""The efficiency experiment's metrics, threshold choice, cache and report, on hand-made inputs."""

import json

import numpy as np
import pytest

from ornurse.experiments import efficiency as eff
from ornurse.experiments.efficiency import (ANCHORS, EfficiencyConfig, Episode, format_table,
                                            lowest_threshold, summarise)


def request(start, end, started, delivered, idle, wrong=0):
    return {"instrument": "scalpel", "start": start, "end": end, "started_step": started,
            "delivered_step": delivered, "surgeon_idle_s": idle, "wrong_deliveries": wrong,
            "idle_from_start_s": None if delivered is None else (delivered - started + 1) / 20.0}


def episode(policy, requests, labels, phases, false_starts=0, contacts=0, speed=0.1):
    return Episode(policy, "S01", 1, requests, len(labels) / 20.0, false_starts, 0.0,
                   {"label": labels, "phase": phases}, contacts, speed, 2, speed + 0.1)


def test_metrics_follow_their_definitions():
    # request frames [10, 20) shown from step 10; taken at step 29: 10 frames after its end
    reqs = [request(10, 20, 10, 29, 0.5)]
    labels = ["operating"] * 10 + ["request"] * 10 + ["wait"] * 10 + ["operating"] * 10
    phases = ["idle"] * 20 + ["to_slot"] * 10 + ["ready"] * 3 + ["staged"] * 2 + ["home"] * 5
    m = episode("reactive", reqs, labels, phases, contacts=1, speed=0.2).metrics()
    assert m["functional_delay_s_mean"] == pytest.approx(10 / 20)
    assert m["idle_from_start_s_mean"] == pytest.approx(20 / 20)
    assert m["robot_idle_s"] == pytest.approx(25 / 20)  # idle, ready and staged count as idle
    assert m["concurrent_activity"] == pytest.approx(5 / 40)  # surgeon working while arm moves
    assert m["procedure_s"] == pytest.approx(2.0)
    assert (m["robot_contacts"], m["max_tool_speed_near_hand_m_s"], m["questions"]) == (1, 0.2, 2)


def test_an_early_delivery_has_a_negative_functional_delay():
    m = episode("proactive", [request(10, 20, 10, 14, 0.0)], ["operating"] * 30, ["idle"] * 30).metrics()
    assert m["functional_delay_s_mean"] == pytest.approx(-5 / 20)


def test_summary_pools_requests_and_compares_with_reactive():
    eps = [episode("reactive", [request(0, 5, 0, 20, 1.0), request(30, 35, 40, 60, 3.0)], ["operating"] * 60,
                   ["idle"] * 60, speed=0.2),
           episode("proactive", [request(0, 5, 0, 4, 0.0), request(30, 35, 40, 44, 1.0, wrong=1)], ["operating"] * 60,
                   ["idle"] * 60, false_starts=2, contacts=3, speed=0.24)]
    s = summarise(eps)
    assert s["reactive"]["surgeon_idle_s_per_request"] == pytest.approx(2.0)
    assert s["proactive"]["idle_reduction_vs_reactive"] == pytest.approx(0.75)
    assert s["proactive"]["wrong_delivery_rate"] == pytest.approx(0.5)
    assert s["proactive"]["false_starts_per_procedure"] == 2.0
    assert s["proactive"]["robot_contacts"] == 3
    assert s["proactive"]["max_tool_speed_near_hand_m_s"] == pytest.approx(0.24)
    table = format_table({"policies": s, "anchors_s": ANCHORS})
    assert "| proactive | 1 | 0.50 |" in table and "1.30 s" in table


def test_a_request_with_an_instrument_put_down_before_its_delivery_is_a_swap_and_the_idle_splits():
    from controllers.handover import Phase, PhaseChange

    reqs = [request(0, 5, 0, 20, 4.0), request(30, 35, 40, 60, 1.0), request(70, 75, 80, 90, 2.0)]
    log = [PhaseChange(0.5, Phase.PLACE, "x"), PhaseChange(3.2, Phase.PLACE, "y"),  # in the 1st, after the 2nd
           PhaseChange(3.5, Phase.RETURN, "z")]  # a return alone is not yet a put-down
    assert eff.swaps(reqs, log, 0.05) == [True, False, False]
    e = episode("proactive", reqs, ["operating"] * 100, ["idle"] * 100)
    e.swapped = eff.swaps(reqs, log, 0.05)
    row = summarise([e])["proactive"]
    assert row["swap_share"] == pytest.approx(1 / 3)
    assert (row["swap_idle_s"], row["no_swap_idle_s"]) == (pytest.approx(4.0), pytest.approx(1.5))
    assert row["idle_from_swaps_s"] == pytest.approx(4.0 / 3)
    assert "| proactive | 33.3% | 4.00 | 1.50 | 1.33 |" in format_table(
        {"policies": {"proactive": row}, "anchors_s": ANCHORS})


def test_the_threshold_is_the_lowest_within_the_wrong_delivery_budget():
    top_p = np.array([0.95, 0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3, 0.2, 0.1])
    hit = np.array([True, True, False, True, True, False, True, False, False, True])
    assert lowest_threshold(top_p, hit, 0.0) == pytest.approx(0.9)  # 0.8 is the first miss
    assert lowest_threshold(top_p, hit, 0.1) == pytest.approx(0.6)  # one miss of ten allowed
    assert lowest_threshold(top_p, hit, 0.2) == pytest.approx(0.4)
    assert lowest_threshold(top_p[2:3], hit[2:3], 0.0) == float("inf")  # never sure enough


def fake_fit(calls):
    """A stand-in for training: empty models of the right types, and a note of each call."""
    from ttsnet.next_instrument import NextInstrumentPredictor
    from ttsnet.streaming import StreamingPredictor

    def fit(corpus, held_out, config):
        calls.append(held_out)
        return object.__new__(StreamingPredictor), object.__new__(NextInstrumentPredictor), {"t": 1}
    return fit


def test_fold_models_are_trained_once_and_then_read_from_the_cache(tmp_path, monkeypatch):
    from or_env.surgeon import SurgeonConfig, SyntheticSurgeon

    corpus = SyntheticSurgeon(SurgeonConfig(n_subjects=2, n_trials=1)).corpus()
    calls = []
    monkeypatch.setattr(eff, "_fit_models", fake_fit(calls))
    config = EfficiencyConfig(cache_dir=str(tmp_path))
    eff.train_models(corpus, "S01", config)
    assert eff.fold_models(corpus, "S01", config)[2] == {"t": 1}
    assert calls == ["S01"]
    eff.train_models(corpus, "S01", EfficiencyConfig(cache_dir=str(tmp_path), n_presentations=10))
    assert calls == ["S01", "S01"]  # other settings, another entry


def test_a_damaged_model_cache_is_trained_again_and_replaced(tmp_path, monkeypatch, capsys):
    import joblib
    from or_env.surgeon import SurgeonConfig, SyntheticSurgeon

    corpus = SyntheticSurgeon(SurgeonConfig(n_subjects=2, n_trials=1)).corpus()
    calls = []
    monkeypatch.setattr(eff, "_fit_models", fake_fit(calls))
    config = EfficiencyConfig(cache_dir=str(tmp_path))
    eff.train_models(corpus, "S01", config)
    (entry,) = tmp_path.glob("S01-*.joblib")
    for damage in (lambda: entry.write_bytes(entry.read_bytes()[:20]),  # before: struct.error
                   lambda: entry.write_bytes(b""),  # before: pickle's EOFError
                   lambda: joblib.dump(("a", "b", "c"), entry)):  # before: returned as the models
        damage()
        eff.train_models(corpus, "S01", config)
        assert "model cache" in capsys.readouterr().err
    assert calls == ["S01"] * 4
    eff.train_models(corpus, "S01", config)  # the last retraining replaced the file
    assert calls == ["S01"] * 4


def test_the_report_names_its_command_and_the_json_round_trips(tmp_path):
    eps = [episode("reactive", [request(0, 5, 0, 20, 1.0)], ["operating"] * 30, ["idle"] * 30)]
    results = {"config": {"trial": 1, "max_requests": None, "n_features": 10, "n_presentations": 3600},
               "policies": summarise(eps), "anchors_s": ANCHORS, "runtime_s": 1.0,
               "episodes": [{"policy": e.policy, "subject": e.subject, **e.metrics()} for e in eps]}
    text = eff.write_efficiency(results, tmp_path, "python benchmarks/efficiency.py --quick")
    assert "`python benchmarks/efficiency.py --quick`" in text
    assert json.loads((tmp_path / "efficiency.json").read_text())["policies"]["reactive"]["requests"] == 1
    assert (tmp_path / "efficiency.png").stat().st_size > 0


def test_unknown_policies_and_bad_budgets_are_rejected():
    with pytest.raises(ValueError, match="unknown"):
        EfficiencyConfig(policies=("psychic",))
    with pytest.raises(ValueError, match="wrong_budget"):
        EfficiencyConfig(wrong_budget_now=0.1, wrong_budget_when=0.05)


def test_the_model_cache_key_changes_with_a_library_version(monkeypatch):
    import importlib.metadata

    eff.code_fingerprint.cache_clear()
    today = eff.code_fingerprint()
    real = importlib.metadata.version
    monkeypatch.setattr(importlib.metadata, "version",
                        lambda name: "0.0" if name == "scikit-learn" else real(name))
    eff.code_fingerprint.cache_clear()
    other = eff.code_fingerprint()  # before: the same key, so an old library's models were served
    eff.code_fingerprint.cache_clear()
    assert other != today
