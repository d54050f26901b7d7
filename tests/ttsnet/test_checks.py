"""ttsnet.checks: the integer and real-number tests every boundary check shares."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from hypothesis import given, strategies as st

from ttsnet.checks import config_numbers, finite_array, first_difference, is_int, is_real
from ttsnet.errors import ConfigError, InputError
from ttsnet.filters import select_features
from ttsnet.nhnf import nhnf
from ttsnet.snn import SNNConfig, SpikeBatch, STDPConfig
from ttsnet.streaming import StreamingConfig


@given(st.integers(), st.sampled_from([int, np.int8, np.int64, np.uint16]))
def test_is_int_accepts_python_and_numpy_integers_within_the_bounds(value, kind):
    info = np.iinfo(kind) if kind is not int else None
    if info is not None:
        value = int(np.clip(value, info.min, info.max))
    x = kind(value)
    assert is_int(x)
    assert is_int(x, low=value, high=value)
    assert not is_int(x, low=value + 1)
    assert not is_int(x, high=value - 1)


@pytest.mark.parametrize("value", [True, False, np.True_, 1.0, np.float64(2.0), "3", None,
                                   np.array(3), [1], 1 + 0j])
def test_is_int_refuses_bools_floats_text_and_arrays(value):
    assert not is_int(value)


@given(st.floats(allow_nan=False, allow_infinity=False, width=32), st.integers())
def test_is_real_accepts_finite_floats_numpy_floats_and_integers(value, whole):
    assert is_real(value) and is_real(np.float64(value)) and is_real(np.float32(value))
    assert is_real(whole) and is_real(np.int64(whole % 2**62))


@pytest.mark.parametrize("value", [float("nan"), float("inf"), -np.inf, True, np.True_, "1.5",
                                   None, 1j, np.array(0.5), 10 ** 400])
def test_is_real_refuses_non_finite_bools_text_complex_arrays_and_ints_no_float_holds(value):
    assert not is_real(value)


@given(st.lists(st.floats(allow_nan=False, allow_infinity=False), min_size=1, max_size=5),
       st.sampled_from([list, np.array, tuple]))
def test_finite_array_returns_finite_numbers_of_the_shape_as_float64(values, kind):
    arr = finite_array(kind(values), (len(values),))
    assert arr.dtype == np.float64 and arr.tolist() == [float(v) for v in values]
    assert finite_array(kind(values), (len(values) + 1,)) is None


@pytest.mark.parametrize("value", [[1.0, np.nan, 2.0], [np.inf, 0.0, 0.0], ["a", "b", "c"],
                                   [1, [2], 3], [True, False, True], [1 + 2j, 0, 0], None,
                                   [1.0, None, 2.0], "xyz"])
def test_finite_array_refuses_non_finite_text_ragged_bool_complex_and_missing_values(value):
    assert finite_array(value, (3,)) is None


def test_a_bool_is_no_count_where_the_checks_once_let_it_through():
    batch = SpikeBatch(np.array([0, 1]), np.array([0], np.int32), np.array([0], np.int32),
                       n_neurons=4, t_ms=10)
    with pytest.raises(InputError, match="n_bins must be a positive integer, got True"):
        nhnf(batch, 10, n_bins=True)
    with pytest.raises(InputError, match="time_bins must be a positive integer, got True"):
        nhnf(batch, 10, n_bins=2, time_bins=True)
    with pytest.raises(ConfigError, match="StreamingConfig.window must be a positive integer"):
        StreamingConfig(window=True)
    with pytest.raises(InputError, match="m must be a positive integer, got True"):
        select_features([], [], [], m=True)
    with pytest.raises(InputError, match="input index True outside"):
        batch.spikes(True)


@given(st.lists(st.sampled_from("abc"), max_size=5), st.lists(st.sampled_from("abc"), max_size=5))
def test_first_difference_is_the_first_index_where_the_lists_disagree(a, b):
    j = first_difference(a, b)
    if a == b:
        assert j is None
    else:
        assert a[:j] == b[:j]
        assert j == min(len(a), len(b)) or a[j] != b[j]


def test_configs_refuse_bools_and_hold_numpy_numbers_as_plain_ones_that_json_can_write():
    from controllers.policies import ProactiveConfig  # the layers above use the same checks
    from or_env.surgeon import SurgeonConfig

    with pytest.raises(ConfigError, match="SurgeonConfig.n_subjects must be an integer >= 1"):
        SurgeonConfig(n_subjects=True)
    with pytest.raises(ConfigError, match="ProactiveConfig.confirm_frames"):
        ProactiveConfig(confirm_frames=True)
    with pytest.raises(ConfigError, match="SNNConfig.w_exc"):
        SNNConfig(w_exc=True)
    config = SNNConfig(w_exc=np.float32(5), n_exc=np.int64(200),
                       stdp=STDPConfig(a_plus=np.float32(0.5)))
    assert json.loads(json.dumps(config.to_dict()))["n_exc"] == 200
    assert SurgeonConfig(n_subjects=np.int64(3)).n_subjects == 3
    assert type(ProactiveConfig(confirm_frames=np.int64(3)).confirm_frames) is int


@dataclasses.dataclass(frozen=True)
class _Noise:
    noise_rho: float = 0.5
    flicker_prob: float = 0.1
    hand_noise: float = 0.0
    gain: float = 1.0


@given(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from(["noise_rho", "flicker_prob",
                                                                        "hand_noise", "gain"]))
def test_config_numbers_reads_a_field_s_range_from_its_name(value, name):
    config = _Noise(**{name: value})
    allowed = {"noise_rho": lambda v: -1.0 < v < 1.0, "flicker_prob": lambda v: 0.0 <= v <= 1.0,
               "hand_noise": lambda v: v >= 0.0, "gain": lambda v: v > 0.0}[name]
    ok = np.isfinite(value) and allowed(value)
    if ok:
        config_numbers(config, positive=("gain",))
    else:
        with pytest.raises(ConfigError, match=f"_Noise.{name} must"):
            config_numbers(config, positive=("gain",))


def test_config_numbers_refuses_a_bound_on_a_field_the_config_lacks():
    with pytest.raises(ValueError, match=r"_Noise has no fields \['gian'\]"):
        config_numbers(_Noise(), positive=("gian",))
