"""The efficiency experiment's metrics, on hand-made episodes."""

import pytest

from ornurse.experiments.efficiency import ANCHORS, EfficiencyConfig, Episode, format_table, summarise


def request(start, end, started, delivered, idle, wrong=0):
    return {"instrument": "scalpel", "start": start, "end": end, "started_step": started,
            "delivered_step": delivered, "surgeon_idle_s": idle, "wrong_deliveries": wrong}


def episode(policy, requests, labels, phases, false_starts=0):
    return Episode(policy, "S01", 1, requests, len(labels) / 20.0, false_starts, 0.0,
                   {"label": labels, "phase": phases})


def test_metrics_follow_their_definitions():
    # request frames [10, 20) shown from step 10; taken at step 29: 10 frames after its end
    reqs = [request(10, 20, 10, 29, 0.5)]
    labels = ["operating"] * 10 + ["request"] * 10 + ["wait"] * 10 + ["operating"] * 10
    phases = ["idle"] * 20 + ["to_slot"] * 10 + ["ready"] * 5 + ["home"] * 5
    m = episode("reactive", reqs, labels, phases).metrics()
    assert m["functional_delay_s_mean"] == pytest.approx(10 / 20)
    assert m["robot_idle_s"] == pytest.approx(25 / 20)  # idle and ready both count as idle
    assert m["concurrent_activity"] == pytest.approx(5 / 40)  # surgeon working while arm moves
    assert m["procedure_s"] == pytest.approx(2.0)


def test_an_early_delivery_has_a_negative_functional_delay():
    m = episode("proactive", [request(10, 20, 10, 14, 0.0)], ["operating"] * 30, ["idle"] * 30).metrics()
    assert m["functional_delay_s_mean"] == pytest.approx(-5 / 20)


def test_summary_pools_requests_and_compares_with_reactive():
    eps = [episode("reactive", [request(0, 5, 0, 20, 1.0), request(30, 35, 40, 60, 3.0)], ["operating"] * 60, ["idle"] * 60),
           episode("proactive", [request(0, 5, 0, 4, 0.0), request(30, 35, 40, 44, 1.0, wrong=1)], ["operating"] * 60,
                   ["idle"] * 60, false_starts=2)]
    s = summarise(eps)
    assert s["reactive"]["surgeon_idle_s_per_request"] == pytest.approx(2.0)
    assert s["proactive"]["idle_reduction_vs_reactive"] == pytest.approx(0.75)
    assert s["proactive"]["wrong_delivery_rate"] == pytest.approx(0.5)
    assert s["proactive"]["false_starts_per_procedure"] == 2.0
    table = format_table({"policies": s, "anchors_s": ANCHORS})
    assert "| proactive | 1 | 0.50 |" in table and "1.30 s" in table


def test_unknown_policies_are_rejected():
    with pytest.raises(ValueError, match="unknown"):
        EfficiencyConfig(policies=("psychic",))
