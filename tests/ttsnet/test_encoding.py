"""Quantisation (eq. (6)), neuron mapping (section V.A) and NHNF (eq. (8))."""

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from ttsnet.encoding import EventTooLongWarning, encode, level_neurons, prefix_length
from ttsnet.nhnf import nhnf
from ttsnet.quantize import PercentileQuantizer, quantize
from ttsnet.snn import SpikeBatch


def test_quantize_maps_training_range_onto_levels_and_clips_outside():
    low, high = np.array([0.0]), np.array([40.0])
    x = np.array([[-5.0], [0.0], [0.99], [1.0], [20.5], [39.9], [40.0], [100.0]])
    assert quantize(x, low, high, 40).ravel().tolist() == [0, 0, 0, 1, 20, 39, 39, 39]


def test_constant_feature_maps_to_middle_level_without_dividing_by_zero():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        levels = quantize(np.array([[3.0], [3.0], [7.0]]), np.array([3.0]), np.array([3.0]), 40)
    assert levels.ravel().tolist() == [20, 20, 20]


def test_quantizer_fits_percentiles_1_and_99_of_training_frames():
    events = [np.arange(0, 50, dtype=float)[:, None], np.arange(50, 101, dtype=float)[:, None]]
    q = PercentileQuantizer().fit(events)
    assert q.low_[0] == pytest.approx(1.0) and q.high_[0] == pytest.approx(99.0)
    assert [lv.dtype for lv in q.transform(events)] == [np.int16, np.int16]


def test_quantizer_rejects_wrong_width_and_nan():
    q = PercentileQuantizer().fit([np.zeros((5, 2)) + np.arange(5)[:, None]])
    with pytest.raises(ValueError, match="item 0 has 3 channels, fitted with 2"):
        q.transform([np.zeros((4, 3))])
    with pytest.raises(ValueError, match="item 0 contains NaN"):
        q.transform([np.full((4, 2), np.nan)])


@settings(max_examples=50, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(1, 30), st.integers(1, 4)),
              elements=st.floats(-1e6, 1e6)))
def test_quantized_levels_always_lie_in_range(x):
    levels = PercentileQuantizer(n_levels=40).fit([x]).transform(x)
    assert levels.min() >= 0 and levels.max() <= 39


def test_level_groups_are_disjoint_excitatory_neurons_covering_all_200():
    groups = level_neurons(40, 5, 200, seed=3)
    assert groups.shape == (40, 5)
    assert sorted(groups.ravel().tolist()) == list(range(200))
    assert np.array_equal(groups, level_neurons(40, 5, 200, seed=3))
    assert not np.array_equal(groups, level_neurons(40, 5, 200, seed=4))


def test_frame_t_stimulates_its_level_neurons_at_ms_5t_to_5t_plus_4():
    groups = np.arange(40 * 5, dtype=np.int32).reshape(40, 5)
    stim = encode(np.array([2, 7]), groups, t_ms=250)
    assert stim.tolist() == [[0, 10], [1, 11], [2, 12], [3, 13], [4, 14],
                             [5, 35], [6, 36], [7, 37], [8, 38], [9, 39]]


def test_event_longer_than_window_is_resampled_with_a_warning():
    groups = np.arange(200, dtype=np.int32).reshape(40, 5)
    levels = np.arange(60) % 40
    with pytest.warns(EventTooLongWarning, match="longer than the 50 frames that fit"):
        stim = encode(levels, groups, t_ms=250)
    assert stim.shape == (250, 2) and stim[:, 0].max() == 249
    assert stim[0, 1] == groups[levels[0], 0] and stim[-1, 1] == groups[levels[-1], 4]


def test_events_of_many_lengths_too_long_warn_once_under_the_default_filter():
    groups = np.arange(200, dtype=np.int32).reshape(40, 5)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("default")
        for n in range(51, 71):
            encode(np.arange(n) % 40, groups, t_ms=250)
    assert [w.category for w in caught] == [EventTooLongWarning]


def test_encode_rejects_levels_outside_range():
    with pytest.raises(ValueError, match=r"levels must lie in \[0, 40\)"):
        encode(np.array([40]), np.zeros((40, 5), np.int32), 250)


@pytest.mark.parametrize("n,tau,expected", [(20, 0.1, 2), (20, 1.0, 20), (7, 0.1, 1), (7, 0.5, 4), (1, 0.01, 1)])
def test_prefix_length_is_ceil_tau_times_length_at_least_one(n, tau, expected):
    assert prefix_length(n, tau) == expected


@pytest.mark.parametrize("tau", [0.0, -0.1, 1.01, float("nan"), None, "0.5", True])
def test_prefix_length_rejects_tau_outside_unit_interval_or_not_a_number(tau):
    assert prefix_length(10, np.array(0.5)) == 5  # a numpy scalar array is a number
    with pytest.raises(ValueError, match="tau must lie in"):
        prefix_length(10, tau)


def batch(offsets, times, neurons):
    return SpikeBatch(np.array(offsets), np.array(times, np.int32), np.array(neurons, np.int32),
                      n_neurons=250, t_ms=250)


# input 0: spikes (ms, neuron) (0, 3), (10, 130), (130, 249), (249, 3); input 1: silent
SPIKES = batch([0, 4, 4], [0, 10, 130, 249], [3, 130, 249, 3])


def test_nhnf_over_time_bins_spikes_and_normalises_to_one():
    assert nhnf(SPIKES, 250, n_bins=2, axis="time").tolist() == [[0.5, 0.5], [0.0, 0.0]]


def test_nhnf_over_neurons_bins_by_neuron_index():
    assert nhnf(SPIKES, 250, n_bins=2, axis="neuron").tolist() == [[0.5, 0.5], [0.0, 0.0]]
    assert nhnf(SPIKES, 250, n_bins=5, axis="neuron")[0].tolist() == [0.5, 0.0, 0.25, 0.0, 0.25]


def test_nhnf_prefix_window_ignores_later_spikes():
    h = nhnf(batch([0, 4], [0, 10, 130, 249], [3, 130, 249, 3]), np.array([20]), n_bins=4, axis="time")
    assert h.tolist() == [[0.5, 0.0, 0.5, 0.0]]
    h = nhnf(batch([0, 4], [0, 10, 130, 249], [3, 130, 249, 3]), np.array([20]), n_bins=2, axis="neuron")
    assert h.tolist() == [[0.5, 0.5]]


def test_nhnf_time_spans_bin_the_neurons_of_each_span_separately_so_order_shows():
    # spikes (0, 3) and (10, 130) fall in the first half of the 250 ms window, (130, 249) and
    # (249, 3) in the second: per span, two neuron bins
    assert nhnf(SPIKES, 250, n_bins=2, time_bins=2).tolist() == [
        [0.25, 0.25, 0.25, 0.25], [0.0, 0.0, 0.0, 0.0]]
    early_low = batch([0, 2], [0, 200], [3, 249])  # a low neuron early, a high one late
    early_high = batch([0, 2], [0, 200], [249, 3])
    assert nhnf(early_low, 250, n_bins=2).tolist() == nhnf(early_high, 250, n_bins=2).tolist()
    assert nhnf(early_low, 250, n_bins=2, time_bins=2).tolist() == [[0.5, 0.0, 0.0, 0.5]]
    assert nhnf(early_high, 250, n_bins=2, time_bins=2).tolist() == [[0.0, 0.5, 0.5, 0.0]]


def test_nhnf_time_spans_with_window_norm_give_spikes_per_ms_of_each_span():
    assert nhnf(SPIKES, 250, n_bins=2, norm="window", time_bins=2).tolist() == [
        [1 / 125, 1 / 125, 1 / 125, 1 / 125], [0.0, 0.0, 0.0, 0.0]]


@pytest.mark.parametrize("kwargs,message", [(dict(n_bins=0), "n_bins must be a positive integer"),
                                            (dict(n_bins=2, axis="space"), "axis must be one of"),
                                            (dict(n_bins=2, time_bins=0), "time_bins must be a positive"),
                                            (dict(n_bins=2, axis="time", time_bins=2),
                                             "time_bins > 1 needs axis='neuron'")])
def test_nhnf_rejects_bad_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        nhnf(SPIKES, 250, **kwargs)


def test_contiguous_mapping_gives_each_level_a_block_of_neighbouring_neurons():
    groups = level_neurons(40, 5, 200, seed=3, mapping="contiguous")
    assert groups[0].tolist() == [0, 1, 2, 3, 4] and groups[39].tolist() == [195, 196, 197, 198, 199]


def test_nhnf_window_norm_divides_counts_by_the_window_length_in_ms():
    assert nhnf(SPIKES, 250, n_bins=2, axis="neuron", norm="window").tolist() == [
        [2 / 250, 2 / 250], [0.0, 0.0]]


def test_a_window_shorter_than_a_level_group_is_a_config_error_not_an_empty_stimulus():
    groups = level_neurons(4, 5, 20, 0, "contiguous")
    with pytest.raises(ValueError, match=r"t_ms = 4 ms window holds no frame of 5 ms"):
        encode(np.array([1, 2, 3]), groups, 4)


@pytest.mark.parametrize("levels, message", [
    (np.array([0.0, 1.5]), "levels must be integers"), (np.array([True, False]), "levels must be integers")])
def test_levels_that_are_not_integers_are_a_clear_error(levels, message):
    with pytest.raises(ValueError, match=message):
        encode(levels, level_neurons(4, 5, 20, 0), 250)


@pytest.mark.parametrize("args, field", [((-1, 5, 20, 0), "n_levels"), ((4, 0, 20, 0), "neurons_per_level"),
                                         ((4.0, 5, 20, 0), "n_levels"), ((4, 5, True, 0), "n_exc")])
def test_level_groups_need_positive_integer_sizes(args, field):
    with pytest.raises(ValueError, match=f"{field} must be an integer >= 1"):
        level_neurons(*args)


@pytest.mark.parametrize("t_end, message", [
    ([10, 20, 30], r"one per input \(2\)"), (float("nan"), "whole ms"), (1e30, "whole ms"),
    (2.7, "whole ms")])
def test_nhnf_window_lengths_must_be_whole_ms_one_or_one_per_input(t_end, message):
    batch = SpikeBatch(np.array([0, 1, 2]), np.array([1, 3], np.int32), np.array([0, 1], np.int32),
                       n_neurons=4, t_ms=10)
    with pytest.raises(ValueError, match=message):
        nhnf(batch, t_end, 2)


def test_the_quantiser_refuses_more_levels_than_int16_holds_and_nan_values():
    x = np.linspace(0.0, 1.0, 50)[:, None]
    with pytest.raises(ValueError, match="n_levels"):
        PercentileQuantizer(n_levels=40000).fit(x)
    with pytest.raises(ValueError, match="must be finite"):
        quantize(np.array([[np.nan]]), np.array([0.0]), np.array([1.0]), 10)
    assert quantize(np.array([[0.55]]), np.array([0.0]), np.array([1.0]), 10).tolist() == [[5]]
