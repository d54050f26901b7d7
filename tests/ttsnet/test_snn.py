"""The spiking-network engine (paper IV.B, V.B.1): delays, STDP, determinism, validation, I/O.

Delay semantics under test: a spike registered at step t reaches its target through a synapse
of delay d at step t + d - 1 and is integrated in that step, so a target driven over threshold
by that arrival is registered at step t + d.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ttsnet.errors import InputError
from ttsnet.snn import (
    FORMAT_VERSION,
    KERNELS,
    SNNConfig,
    SpikeBatch,
    SpikingNetwork,
    STDPConfig,
    presentation_order,
    validate_stimulus,
)


def random_stimulus(rng: np.random.Generator, n_neurons: int, t_ms: int, per_ms: int) -> np.ndarray:
    times = np.repeat(np.arange(t_ms), per_ms)
    return np.stack([times, rng.integers(0, n_neurons, times.size)], 1).astype(np.int32)


def pair_network(delay_01: int, delay_10: int, stdp: STDPConfig = STDPConfig(), t_ms: int = 100,
                 w: float = 5.0) -> SpikingNetwork:
    """Two excitatory neurons, 0 -> 1 and 1 -> 0, with a strong stimulus (one step of
    I = 100 from rest makes a neuron spike at the next step)."""
    cfg = SNNConfig(n_exc=2, n_inh=0, n_synapses=1, max_delay_ms=20, w_exc=w, i_stim=100.0,
                    t_ms=t_ms, stdp=stdp)
    return SpikingNetwork(cfg, post=[[1], [0]], delays=[[delay_01], [delay_10]],
                          weights=[[w], [w]], seed=0)


# --- connectivity and configuration -----------------------------------------------------

def test_build_draws_paper_connectivity():
    net = SpikingNetwork.build(SNNConfig(), seed=0)
    n, s = 250, 25
    assert net.post.shape == (n, s) and net.delays.shape == (n, s) and net.weights.shape == (n, s)
    assert net.post.dtype == np.int32 and net.weights.dtype == np.float32
    assert not (net.post == np.arange(n)[:, None]).any()
    assert all(len(set(row)) == s for row in net.post.tolist())
    assert (net.post[200:] < 200).all()  # inhibitory -> excitatory only
    assert net.delays.min() == 1 and net.delays.max() == 20
    assert (net.weights[:200] == 6.0).all() and (net.weights[200:] == -5.0).all()
    # excitatory targets cover both populations roughly in proportion (uniform draw)
    frac_inh = (net.post[:200] >= 200).mean()
    assert 0.15 < frac_inh < 0.25


def test_kernel_table_matches_paper_table_1():
    assert KERNELS == {"RS": (0.02, 0.2, -65.0, 8.0), "IB": (0.02, 0.2, -55.0, 4.0),
                       "CH": (0.02, 0.2, -50.0, 2.0), "FS": (0.1, 0.2, -65.0, 2.0),
                       "LTS": (0.02, 0.25, -65.0, 2.0)}


def test_config_defaults_are_the_paper_values():
    cfg = SNNConfig()
    assert (cfg.n_exc, cfg.n_inh, cfg.n_synapses, cfg.max_delay_ms) == (200, 50, 25, 20)
    assert (cfg.w_exc, cfg.w_inh, cfg.w_max, cfg.i_stim, cfg.t_ms) == (6.0, -5.0, 10.0, 20.0, 250)
    assert cfg.n_presentations * cfg.t_ms == 900_000 and cfg.kernels == ("RS", "FS")
    assert (cfg.stdp.a_plus, cfg.stdp.a_minus, cfg.stdp.tau_plus_ms, cfg.stdp.tau_minus_ms,
            cfg.stdp.rule) == (0.1, 0.12, 20.0, 20.0, "pair")


@pytest.mark.parametrize("kwargs, field", [
    ({"kernels": ("RS", "XX")}, "kernels"),
    ({"kernels": ("FS", "RS")}, "kernels"),
    ({"n_exc": -1}, "n_exc"),
    ({"n_synapses": 300}, "n_synapses"),
    ({"n_exc": 20, "n_synapses": 25}, "n_synapses"),
    ({"max_delay_ms": 0}, "max_delay_ms"),
    ({"w_exc": 11.0}, "w_exc"),
    ({"w_inh": 1.0}, "w_inh"),
    ({"t_ms": 2.5}, "t_ms"),
    ({"i_stim": float("nan")}, "i_stim"),
    ({"i_stim": -5.0}, "i_stim must be > 0"),
    ({"i_stim": 1e39}, "i_stim must be a finite number \\(within float32"),
    ({"w_max": 1e39}, "w_max"),
    ({"v_peak": -100.0}, r"v_peak must be above the kernels' reset potential c \(-65 mV\)"),
    ({"kernels": ("CH", "FS"), "v_peak": -52.0}, r"v_peak must be above .* \(-50 mV\)"),
])
def test_bad_config_value_raises_naming_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        SNNConfig(**kwargs)


@pytest.mark.parametrize("kwargs, field", [
    ({"rule": "triplet"}, "rule"), ({"tau_plus_ms": 0.0}, "tau_plus_ms"),
    ({"a_minus": -0.1}, "a_minus"), ({"ref_sd_decay": 1.5}, "ref_sd_decay"),
    ({"a_plus": 1e39}, "a_plus must be a finite number >= 0 \\(within float32"),
])
def test_bad_stdp_value_raises_naming_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        STDPConfig(**kwargs)


# --- stimulus validation --------------------------------------------------------------------

@pytest.mark.parametrize("stim, why", [
    (np.array([[0, 250]]), "neuron 250 outside"),
    (np.array([[0, -1]]), "neuron -1 outside"),
    (np.array([[-1, 3]]), "time -1 ms outside"),
    (np.array([[250, 3]]), "time 250 ms outside"),
    (np.array([[1.5, 3.0]]), "non-integer"),
    (np.array([[np.nan, 3.0]]), "not finite"),
    (np.array([[1.0, 3.0]]), "integer dtype"),
    (np.array([1, 2, 3]), "shape"),
])
def test_bad_stimulus_raises_value_error_saying_why(stim, why):
    net = SpikingNetwork.build(SNNConfig(), seed=0)
    with pytest.raises(ValueError, match=why):
        net.simulate([np.zeros((0, 2), np.int32), stim])
    with pytest.raises(ValueError, match=r"stimuli\[1\]"):
        net.simulate([np.zeros((0, 2), np.int32), stim])


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.integers(-5, 60), st.integers(-5, 15)), max_size=30))
def test_validate_stimulus_accepts_exactly_the_in_range_pairs(pairs):
    arr = np.array(pairs, np.int64).reshape(-1, 2)
    valid = all(0 <= t < 50 and 0 <= n < 10 for t, n in pairs)
    if valid:
        out = validate_stimulus(arr, n_neurons=10, t_ms=50)
        assert out.dtype == np.int32 and (np.diff(out[:, 0]) >= 0).all()
        assert sorted(map(tuple, out.tolist())) == sorted(pairs)
    else:
        with pytest.raises(ValueError, match="outside"):
            validate_stimulus(arr, n_neurons=10, t_ms=50)


# --- dynamics ---------------------------------------------------------------------------------

@pytest.mark.parametrize("delay", [1, 2, 7, 20])
def test_spike_with_delay_d_drives_its_target_into_spiking_at_t_plus_d(delay):
    cfg = SNNConfig(n_exc=2, n_inh=0, n_synapses=1, w_exc=100.0, w_max=100.0, i_stim=100.0)
    net = SpikingNetwork(cfg, post=[[1], [0]], delays=[[delay], [20]], weights=[[100.0], [0.0]])
    batch = net.simulate([np.array([[5, 0]], np.int32)], t_ms=60)
    times, neurons = batch.spikes(0)
    t_pre = times[neurons == 0]
    t_post = times[neurons == 1]
    assert t_pre.tolist() == [6]  # stimulated at step 5, registered at step 6
    # arrival integrated at 6 + delay - 1, so the target is registered at 6 + delay
    assert t_post.tolist() == [6 + delay]


def test_row_order_and_repeats_of_a_stimulus_do_not_matter():
    net = SpikingNetwork.build(SNNConfig(), seed=1)
    rng = np.random.default_rng(2)
    stim = random_stimulus(rng, 250, 250, 3)
    shuffled = np.concatenate([stim, stim[:100]])[rng.permutation(len(stim) + 100)]
    batch = net.simulate([stim, shuffled, stim.astype(np.int64)])
    assert batch.counts()[0] > 0
    for i in (1, 2):
        np.testing.assert_array_equal(np.stack(batch.spikes(i)), np.stack(batch.spikes(0)))


def test_firing_maps_mark_exactly_the_spikes():
    net = SpikingNetwork.build(SNNConfig(), seed=1)
    rng = np.random.default_rng(0)
    batch = net.simulate([random_stimulus(rng, 250, 250, 2) for _ in range(3)])
    maps = batch.firing_maps()
    assert maps.shape == (3, 250, 250) and maps.dtype == bool
    for i in range(3):
        times, neurons = batch.spikes(i)
        assert len(times) > 0
        np.testing.assert_array_equal(maps[i], batch.firing_map(i))
        assert maps[i].sum() == len(times) and maps[i][neurons, times].all()
        np.testing.assert_array_equal(batch.counts_per_ms(i), maps[i].sum(axis=0))
    assert len(batch) == 3 and batch.counts().tolist() == [maps[i].sum() for i in range(3)]


def test_batched_inputs_each_start_from_the_same_state():
    net = SpikingNetwork.build(SNNConfig(), seed=2)
    rng = np.random.default_rng(3)
    a, b = random_stimulus(rng, 250, 250, 2), random_stimulus(rng, 250, 250, 2)
    batch = net.simulate([a, b, a] + [b] * 20)
    alone = net.simulate([a])
    for i in (0, 2):
        np.testing.assert_array_equal(np.stack(batch.spikes(i)), np.stack(alone.spikes(0)))
    assert not np.array_equal(batch.firing_map(0), batch.firing_map(1))


# --- STDP -------------------------------------------------------------------------------------

@pytest.mark.parametrize("dt", [-15, -6, -1, 0, 1, 2, 5, 12])
def test_pair_stdp_change_is_a_exp_minus_abs_dt_over_tau(dt):
    """dt = t_post - t_arrival; t_arrival = t_pre + delay - 1. dt >= 1 potentiates by
    A+ exp(-dt/tau+), dt <= 0 depresses by A- exp(dt/tau-)."""
    d01, d10 = 3, 8
    t_pre = 30
    t_post = t_pre + d01 - 1 + dt
    net = pair_network(d01, d10)
    stim = np.array([[t_pre - 1, 0], [t_post - 1, 1]], np.int32)
    log = net.train([stim], n_presentations=1, snapshot_every=1, record_spikes=True)
    times, neurons = log.spikes.spikes(0)
    assert times[neurons == 0].tolist() == [t_pre] and times[neurons == 1].tolist() == [t_post]
    assert log.n_spikes == 2

    def expected(dt_syn: int) -> float:
        if dt_syn >= 1:
            return 0.1 * math.exp(-dt_syn / 20.0)
        return -0.12 * math.exp(dt_syn / 20.0)

    dt_10 = t_pre - (t_post + d10 - 1)  # the reverse synapse sees the mirrored pair
    np.testing.assert_allclose(net.weights[:, 0] - 5.0, [expected(dt), expected(dt_10)],
                               rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(log.weight_change_norm[0],
                               math.hypot(expected(dt), expected(dt_10)), rtol=1e-5)


def test_reference_stdp_accumulates_and_applies_once_a_second_with_drift():
    stdp = STDPConfig(rule="reference")
    d01, dt = 4, 3  # pre-before-post on 0 -> 1
    t_pre = 30
    t_post = t_pre + d01 - 1 + dt
    stim = np.array([[t_pre - 1, 0], [t_post - 1, 1]], np.int32)
    delta = 0.1 * math.exp(-dt / 20.0)
    one = pair_network(d01, 20, stdp=stdp, t_ms=1000)
    one.train([stim], n_presentations=1)
    assert one.weights[0, 0] == pytest.approx(5.0 + 0.01 + delta, rel=1e-6)
    two = pair_network(d01, 20, stdp=stdp, t_ms=1000)
    two.train([stim], n_presentations=2)
    # second second: sd = 0.9 * delta carried over + delta again
    assert two.weights[0, 0] == pytest.approx(5.0 + 0.02 + delta + 1.9 * delta, rel=1e-6)


def test_plasticity_touches_excitatory_synapses_only_and_respects_bounds():
    net = SpikingNetwork.build(SNNConfig(), seed=4)
    rng = np.random.default_rng(4)
    before = net.weights.copy()
    log = net.train([random_stimulus(rng, 250, 250, 3) for _ in range(4)], n_presentations=40,
                    snapshot_every=8)
    np.testing.assert_array_equal(net.weights[200:], before[200:])
    assert (net.weights[:200] != before[:200]).mean() > 0.5
    assert net.weights[:200].min() >= 0.0 and net.weights[:200].max() <= 10.0
    np.testing.assert_allclose(log.times_s, [2.0, 4.0, 6.0, 8.0, 10.0])
    assert log.weight_change_norm.shape == (5,) and (log.weight_change_norm > 0).all()


def test_weight_change_norm_is_the_norm_between_snapshots():
    net = SpikingNetwork.build(SNNConfig(), seed=5)
    stim = [random_stimulus(np.random.default_rng(5), 250, 250, 3)]
    before = net.weights.astype(np.float64)
    log = net.train(stim, n_presentations=3, snapshot_every=3)
    assert log.weight_change_norm[0] == pytest.approx(np.linalg.norm(net.weights - before))


def test_presentation_order_repeats_every_input_equally_often():
    order = presentation_order(7, 100, np.random.default_rng(0))
    counts = np.bincount(order, minlength=7)
    assert order.shape == (100,) and counts.max() - counts.min() <= 1
    assert sorted(order[:7].tolist()) == list(range(7))
    assert not np.array_equal(order[:7], order[7:14])


# --- determinism and persistence --------------------------------------------------------------

def _run(seed: int):
    net = SpikingNetwork.build(SNNConfig(), seed=seed)
    rng = np.random.default_rng(7)
    stims = [random_stimulus(rng, 250, 250, 2) for _ in range(3)]
    wiring = (net.post.copy(), net.delays.copy())
    net.train(stims, n_presentations=12)
    return wiring, net.weights.copy(), net.simulate(stims)


def test_same_seed_same_network_spikes_and_weights_other_seed_differs():
    (post_a, delay_a), w_a, sb_a = _run(0)
    (post_b, delay_b), w_b, sb_b = _run(0)
    (post_c, delay_c), w_c, sb_c = _run(1)
    np.testing.assert_array_equal(post_a, post_b)
    np.testing.assert_array_equal(delay_a, delay_b)
    np.testing.assert_array_equal(w_a, w_b)
    np.testing.assert_array_equal(sb_a.offsets, sb_b.offsets)
    np.testing.assert_array_equal(sb_a.times, sb_b.times)
    np.testing.assert_array_equal(sb_a.neurons, sb_b.neurons)
    assert not np.array_equal(post_a, post_c)
    assert not np.array_equal(w_a, w_c)
    assert not np.array_equal(sb_a.firing_maps(), sb_c.firing_maps())


def test_save_load_round_trip_keeps_everything(tmp_path):
    cfg = SNNConfig(kernels=("CH", "LTS"), stdp=STDPConfig(rule="reference", ref_drift=0.02))
    net = SpikingNetwork.build(cfg, seed=9)
    net.weights[:200] = np.random.default_rng(0).uniform(0, 10, (200, 25)).astype(np.float32)
    path = net.save(tmp_path / "net.npz")
    back = SpikingNetwork.load(path)
    assert back.config == cfg and back.seed == 9
    np.testing.assert_array_equal(back.post, net.post)
    np.testing.assert_array_equal(back.delays, net.delays)
    np.testing.assert_array_equal(back.weights, net.weights)
    stim = [random_stimulus(np.random.default_rng(1), 250, 250, 2)]
    np.testing.assert_array_equal(back.simulate(stim).times, net.simulate(stim).times)


def test_load_rejects_a_tampered_file(tmp_path):
    net = SpikingNetwork.build(SNNConfig(), seed=0)
    path = net.save(tmp_path / "net.npz")
    with np.load(path) as data:
        arrays = dict(data)
    arrays["post"][3, 0] = 3  # a self-synapse
    np.savez(tmp_path / "bad.npz", **arrays)
    with pytest.raises(ValueError, match="self-synapses"):
        SpikingNetwork.load(tmp_path / "bad.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="junk.npz"):
        SpikingNetwork.load(tmp_path / "junk.npz")


@pytest.mark.parametrize("meta, message", [
    ("[1, 2]", "meta must be a JSON object, got list"),
    ('{"format": "ttsnet.SpikingNetwork", "version": %d, "config": {}, "seed": "x"}',
     "meta seed must be an integer >= 0"),
])
def test_load_rejects_meta_that_is_not_an_object_or_a_seed_that_is_not_an_integer(
        tmp_path, meta, message):
    # before: AttributeError on a list; a string seed loaded and failed only in train()
    path = SpikingNetwork.build(SNNConfig(), seed=0).save(tmp_path / "net.npz")
    with np.load(path) as data:
        arrays = dict(data)
    arrays["meta"] = np.array(meta.replace("%d", str(FORMAT_VERSION)))
    np.savez(tmp_path / "bad.npz", **arrays)
    with pytest.raises(InputError, match="bad.npz: " + message):
        SpikingNetwork.load(tmp_path / "bad.npz")


def test_spike_batch_rejects_bad_index():
    batch = SpikeBatch(np.array([0, 0]), np.zeros(0, np.int32), np.zeros(0, np.int32), 3, 5)
    assert batch.firing_map(0).shape == (3, 5)
    with pytest.raises(ValueError, match="input index 1"):
        batch.spikes(1)


def test_a_network_copies_the_weights_it_is_given_so_training_changes_no_other_network():
    cfg = SNNConfig(n_exc=40, n_inh=10, n_synapses=10, max_delay_ms=5, t_ms=100, i_stim=60.0)
    net = SpikingNetwork.build(cfg, seed=1)
    stim = [np.array([[t, t % 40] for t in range(100)], dtype=np.int32)]
    given = net.weights.copy()
    clone = SpikingNetwork(net.config, net.post, net.delays, given)
    before = net.simulate(stim).counts().tolist()
    clone.train(stim, 40)
    assert not np.shares_memory(clone.weights, given) and np.array_equal(given, net.weights)
    assert net.simulate(stim).counts().tolist() == before
    assert not np.array_equal(clone.weights, net.weights)  # training did change the clone


@pytest.mark.parametrize("field", ["post", "delays"])
def test_indices_beyond_int32_are_rejected_not_wrapped_into_valid_ones(field):
    net = SpikingNetwork.build(SNNConfig(n_exc=8, n_inh=2, n_synapses=3, max_delay_ms=5, t_ms=50),
                               seed=1)
    arrays = {"post": net.post, "delays": net.delays}
    arrays[field] = arrays[field].astype(np.int64) + 2**32
    with pytest.raises(ValueError, match=f"SpikingNetwork.{field}"):
        SpikingNetwork(net.config, arrays["post"], arrays["delays"], net.weights)


def test_a_negative_seed_is_a_clear_error_when_building_and_training():
    with pytest.raises(ValueError, match="build: seed must be an integer >= 0, got -1"):
        SpikingNetwork.build(SNNConfig(n_exc=8, n_inh=2, n_synapses=3, t_ms=20), seed=-1)
    net = SpikingNetwork.build(SNNConfig(n_exc=8, n_inh=2, n_synapses=3, t_ms=20), seed=0)
    with pytest.raises(ValueError, match="train: seed must be an integer >= 0"):
        net.train([np.array([[0, 1]], dtype=np.int32)], 2, seed=-1)
