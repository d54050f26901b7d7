"""The engine against Brian2 (numpy target) running the same scheme at the same precision.

Scheme in both: 1 ms steps, ``v`` integrated in two 0.5 ms half-steps then ``u``, float32 state,
spike at ``v >= 30``. Delay semantics in both: a spike registered at step t through a synapse
of delay d (Brian2 ``on_pre`` delay d - 1 ms, integration in the ``end`` slot) is integrated by
its target at step t + d - 1. See :mod:`ttsnet.snn_brian2` for the Brian2 twin.
"""

from __future__ import annotations

import numpy as np
import pytest

from ttsnet.snn import SNNConfig, SpikingNetwork

b2 = pytest.importorskip("brian2")
from ttsnet import snn_brian2  # noqa: E402

# brian2 2.9 still calls pyparsing's camelCase API
pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


@pytest.fixture(autouse=True)
def numpy_target():
    previous = b2.prefs.codegen.target
    b2.prefs.codegen.target = "numpy"
    b2.start_scope()
    yield
    b2.prefs.codegen.target = previous


def isis(times: np.ndarray) -> np.ndarray:
    return np.diff(times)


@pytest.mark.parametrize("kernels", [("RS", "FS"), ("IB", "LTS"), ("CH", "FS")])
def test_single_neuron_kernels_fire_at_brian2_spike_times(kernels):
    t_ms, current = 1000, 10.0
    cfg = SNNConfig(n_exc=1, n_inh=1, n_synapses=0, kernels=kernels, i_stim=current)
    net = SpikingNetwork.build(cfg, seed=0)
    times = np.repeat(np.arange(t_ms), 2)
    neurons = np.tile([0, 1], t_ms)
    ours = net.simulate([np.stack([times, neurons], 1)], t_ms=t_ms).spikes(0)
    model = snn_brian2.build(net, times, neurons)
    model.run(t_ms)
    theirs = model.spike_trains()
    np.testing.assert_array_equal(ours[0], theirs[0])
    np.testing.assert_array_equal(ours[1], theirs[1])

    # and the firing patterns are the kernels' (Izhikevich 2003) under this 1 ms scheme
    for index, name in enumerate(kernels):
        spikes = ours[0][ours[1] == index]
        gaps = isis(spikes)
        assert len(spikes) >= 10, name
        if name == "RS":  # tonic, adapting, no bursts
            assert gaps.min() > 5 and gaps[0] < 0.75 * np.median(gaps[-5:])
        elif name == "IB":  # an initial burst, then tonic spiking
            assert gaps[0] <= 5 and (gaps[1:] > 20).all()
        elif name == "CH":  # repeated bursts
            assert (gaps <= 5).sum() >= 10 and (gaps >= 30).sum() >= 5
        elif name == "FS":  # fast: several times the RS rate of the same current
            assert len(spikes) >= 50
        elif name == "LTS":  # high initial frequency, then adapting
            assert gaps[0] < 0.5 * np.median(gaps[-5:])


def test_frozen_network_matches_brian2_spike_trains_and_rate():
    """Full 250-neuron network, same connectivity and stimulation (2 random neurons per ms)
    for 10 s: identical spike trains over the first 500 ms (the issue's bar) and over the
    whole run as it happens, population rate within 2 %."""
    t_ms = 10_000
    net = SpikingNetwork.build(SNNConfig(), seed=3)
    rng = np.random.default_rng(5)
    times = np.repeat(np.arange(t_ms), 2)
    neurons = rng.integers(0, net.n_neurons, times.size)
    ours_t, ours_n = net.simulate([np.stack([times, neurons], 1)], t_ms=t_ms).spikes(0)
    model = snn_brian2.build(net, times, neurons)
    model.run(t_ms)
    theirs_t, theirs_n = model.spike_trains()

    first = ours_t < 500
    assert first.sum() > 100  # the network is active
    np.testing.assert_array_equal(ours_t[first], theirs_t[theirs_t < 500])
    np.testing.assert_array_equal(ours_n[first], theirs_n[theirs_t < 500])
    rate_ours = len(ours_t) / net.n_neurons / (t_ms / 1000)
    rate_theirs = len(theirs_t) / net.n_neurons / (t_ms / 1000)
    assert rate_ours > 1.0
    assert abs(rate_ours - rate_theirs) <= 0.02 * rate_theirs
    np.testing.assert_array_equal(ours_t, theirs_t)
    np.testing.assert_array_equal(ours_n, theirs_n)


def test_plastic_network_matches_brian2_pair_stdp():
    """Pair STDP in a full network for 2 s against Brian2's event-driven traces with the
    postsynaptic pathway first: the same spikes and the same weights up to float rounding."""
    t_ms = 2000
    net = SpikingNetwork.build(SNNConfig(t_ms=t_ms), seed=3)
    rng = np.random.default_rng(6)
    times = np.repeat(np.arange(t_ms), 2)
    neurons = rng.integers(0, net.n_neurons, times.size)
    model = snn_brian2.build(net, times, neurons, plastic=True)
    model.run(t_ms)
    theirs_t, theirs_n = model.spike_trains()
    log = net.train([np.stack([times, neurons], 1)], n_presentations=1, record_spikes=True)
    ours_t, ours_n = log.spikes.spikes(0)
    np.testing.assert_array_equal(ours_t, theirs_t)
    np.testing.assert_array_equal(ours_n, theirs_n)
    changed = np.abs(net.weights[:200] - 6.0)
    assert changed.mean() > 0.02  # STDP did act
    np.testing.assert_allclose(net.weights[:200], model.exc_weights(), atol=1e-5)
