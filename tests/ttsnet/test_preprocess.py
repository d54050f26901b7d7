"""Preprocessing (paper VI.B): EWMA, causal dropout fill, z-normalisation, streaming."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from sklearn.base import clone
from sklearn.pipeline import Pipeline

from ttsnet.preprocess import (CausalPreprocessor, DropoutFiller, ZNormalizer,
                               ewma, fill_last, make_preprocessor, running_zscore)


def _recordings(seed=0, n=3, m=4):
    rng = np.random.default_rng(seed)
    recs = []
    for i in range(n):
        x = rng.normal(i, 1.0 + i, (50 + 10 * i, m))
        x[rng.random(x.shape) < 0.1] = np.nan
        recs.append(x)
    return recs


def test_ewma_weights_new_sample_by_0_2():
    y = ewma(np.array([1.0, 0.0, 0.0, 5.0]))
    assert y == pytest.approx([1.0, 0.8, 0.64, 0.2 * 5 + 0.8 * 0.64])


def test_ewma_output_at_t_is_unchanged_when_future_samples_change():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(40, 3))
    x2 = x.copy()
    x2[25:] = rng.normal(size=(15, 3)) * 100
    assert np.array_equal(ewma(x)[:25], ewma(x2)[:25])


def test_ewma_rejects_nan_input_with_a_hint_to_fill_first():
    with pytest.raises(ValueError, match="fill dropouts first"):
        ewma(np.array([1.0, np.nan]))


@pytest.mark.parametrize("alpha", [0.0, 1.5, -0.1])
def test_ewma_rejects_weights_outside_0_1(alpha):
    with pytest.raises(ValueError, match="alpha"):
        ewma(np.zeros(3), alpha)


def test_fill_uses_last_value_and_initial_before_any_value():
    x = np.array([np.nan, np.nan, 2.0, np.nan, 3.0, np.nan])
    assert fill_last(x, 7.0).tolist() == [7.0, 7.0, 2.0, 2.0, 3.0, 3.0]


@settings(max_examples=50, deadline=None)
@given(st.lists(st.one_of(st.none(), st.floats(-1e3, 1e3)), min_size=2, max_size=30),
       st.integers(0, 29))
def test_fill_never_looks_ahead(values, cut):
    x = np.array([np.nan if v is None else v for v in values])
    cut = min(cut, len(x) - 1)
    future_changed = x.copy()
    future_changed[cut + 1:] = 123.0
    assert np.array_equal(fill_last(x, 0.0)[:cut + 1], fill_last(future_changed, 0.0)[:cut + 1])
    assert not np.isnan(fill_last(x, 0.0)).any()


def test_filler_fill_value_is_training_mean_and_test_data_does_not_change_it():
    train = _recordings(0)
    f = DropoutFiller().fit(train)
    allx = np.concatenate(train)
    assert f.fill_value_ == pytest.approx(np.nanmean(allx, axis=0))
    test = [np.full((5, 4), np.nan)]
    assert np.allclose(f.transform(test)[0], f.fill_value_)


def test_znorm_global_uses_grand_mean_and_pooled_within_recording_variance():
    a = np.array([[0.0], [2.0]])  # mean 1, ss 2
    b = np.array([[10.0], [14.0], [12.0]])  # mean 12, ss 8
    z = ZNormalizer().fit([a, b])
    assert z.mean_ == pytest.approx([38.0 / 5])
    assert z.var_ == pytest.approx([(2.0 + 8.0) / (5 - 2)])
    out = z.transform([np.array([[38.0 / 5]])])[0]
    assert out.tolist() == [[0.0]]


def test_znorm_statistics_come_from_training_data_only():
    train, test = _recordings(0), _recordings(5)
    z = ZNormalizer().fit(train)
    mean_before = z.mean_.copy()
    z.transform(test)
    assert np.array_equal(z.mean_, mean_before)
    assert not np.allclose(ZNormalizer().fit(test).mean_, mean_before)


def test_znorm_recording_mode_gives_each_recording_zero_mean_unit_std():
    recs = [r for r in DropoutFiller().fit_transform(_recordings(0))]
    out = ZNormalizer(mode="recording").fit(recs).transform(recs)
    for o in out:
        assert np.abs(o.mean(axis=0)).max() < 1e-9
        assert o.std(axis=0) == pytest.approx(np.ones(4))


def test_znorm_causal_output_at_t_unchanged_when_future_changes():
    recs = DropoutFiller().fit_transform(_recordings(0))
    z = ZNormalizer(mode="causal").fit(recs)
    x = recs[0].copy()
    x2 = x.copy()
    x2[30:] += 50.0
    assert np.array_equal(z.transform(x)[:30], z.transform(x2)[:30])


def test_running_zscore_converges_to_recording_statistics():
    rng = np.random.default_rng(3)
    x = rng.normal(100.0, 5.0, (4000, 1))
    z = running_zscore(x, prior_mean=0.0, prior_var=1.0, prior_frames=20)
    assert abs(z[-500:].mean()) < 0.2 and z[-500:].std() == pytest.approx(1.0, abs=0.1)


def test_constant_channel_maps_to_zero_not_division_by_zero():
    x = np.ones((10, 2))
    out = ZNormalizer().fit([x]).transform([x])[0]
    assert np.array_equal(out, np.zeros((10, 2)))


@settings(max_examples=25, deadline=None)
@given(value=st.floats(-1e6, 1e6, allow_nan=False), mode=st.sampled_from(["global", "recording",
                                                                           "causal"]))
def test_a_constant_channel_maps_to_exactly_zero_whatever_its_value(value, mode):
    # the EWMA turns most constants into a constant plus round-off (1.5 -> 1.5000000000000002)
    recordings = [np.column_stack([x[:, 0], np.full(len(x), value)]) for x in
                  _recordings(0, m=1)]
    pipe = make_preprocessor(mode=mode).fit(recordings)
    assert pipe.named_steps["znorm"].constant_.tolist() == [False, True]
    out = pipe.transform(recordings)
    assert all(np.array_equal(z[:, 1], np.zeros(len(z))) for z in out)
    if mode != "recording":
        stream = CausalPreprocessor(pipe)
        assert all(stream.step(frame)[1] == 0.0 for frame in recordings[0])


def test_a_varying_channel_of_small_units_is_not_taken_for_a_constant():
    rng = np.random.default_rng(0)
    volts = [1e-5 * rng.normal(size=(40, 1)) + 0.5 for _ in range(3)]  # 10 uV on a 0.5 V offset
    z = make_preprocessor().fit(volts)
    assert z.named_steps["znorm"].constant_.tolist() == [False]
    assert np.std(z.transform(volts)[0]) > 0.1


def test_a_channel_no_training_frame_has_gets_fill_value_zero_with_a_warning_and_maps_to_zero():
    train = _recordings(0, m=2)
    for x in train:
        x[:, 1] = np.nan
    with pytest.warns(UserWarning, match=r"channels \[1\] have no valid training frame"):
        pipe = make_preprocessor().fit(train)
    assert pipe.named_steps["fill"].fill_value_[1] == 0.0
    test = _recordings(5, m=2)[0]  # the held-out subject did record it
    out = pipe.transform([test])[0]
    assert np.array_equal(out[:, 1], np.zeros(len(test))) and np.isfinite(out).all()


def test_pipeline_get_params_and_clone_work_like_sklearn():
    pipe = make_preprocessor(alpha=0.3, mode="causal")
    assert isinstance(pipe, Pipeline)
    params = pipe.get_params()
    assert params["ewma__alpha"] == 0.3 and params["znorm__mode"] == "causal"
    pipe.set_params(ewma__alpha=0.5)
    c = clone(pipe)
    assert c.get_params()["ewma__alpha"] == 0.5
    out = c.fit_transform(_recordings(0))
    assert len(out) == 3 and all(np.isfinite(o).all() for o in out)


def test_transform_before_fit_raises_not_fitted():
    from sklearn.exceptions import NotFittedError

    with pytest.raises(NotFittedError):
        ZNormalizer().transform([np.zeros((3, 2))])


def test_transform_rejects_wrong_channel_count_clearly():
    f = DropoutFiller().fit([np.zeros((3, 2))])
    with pytest.raises(ValueError, match="3 channels, fitted with 2"):
        f.transform([np.zeros((4, 3))])


def test_a_list_of_1d_events_is_an_error_that_says_how_to_pass_one_channel():
    f = DropoutFiller().fit([np.zeros((3, 1))])
    with pytest.raises(ValueError, match=r"list of 1-D arrays.*x\[:, None\] for one channel"):
        f.transform([np.zeros(10)])


def test_unknown_znorm_mode_is_a_value_error():
    with pytest.raises(ValueError, match="'mode' parameter of ZNormalizer must be a str among"):
        ZNormalizer(mode="median").fit([np.zeros((3, 1))])


@pytest.mark.parametrize("mode", ["global", "causal"])
def test_frame_by_frame_equals_batch(mode):
    train = _recordings(0)
    pipe = make_preprocessor(mode=mode).fit(train)
    stream = CausalPreprocessor(pipe)
    for rec in _recordings(9)[:2]:
        stream.reset()
        online = np.array([stream.step(frame) for frame in rec])
        assert np.allclose(online, pipe.transform([rec])[0], rtol=0, atol=1e-12)


def test_streaming_refuses_the_offline_recording_mode():
    pipe = make_preprocessor(mode="recording").fit(_recordings(0))
    with pytest.raises(ValueError, match="whole recording"):
        CausalPreprocessor(pipe)


def test_streaming_step_rejects_a_frame_of_the_wrong_size():
    stream = CausalPreprocessor(make_preprocessor().fit(_recordings(0)))
    with pytest.raises(ValueError, match=r"expected a \(4,\) frame"):
        stream.step(np.zeros(5))
    with pytest.raises(ValueError, match="complex values are not supported"):
        stream.step(np.full(4, 1 + 5j))  # a float cast dropped the imaginary part with a warning


@pytest.mark.parametrize("mode", ["global", "causal"])
def test_a_frame_too_large_to_normalise_is_refused_and_leaves_the_stream_as_it_was(mode):
    # channels of millimetre spread: 1e308 of them is beyond float64 once z-scored
    pipe = make_preprocessor(mode=mode).fit([r * 1e-3 for r in _recordings(0)])
    rec = np.nan_to_num(_recordings(9)[0]) * 1e-3
    stream, fresh = CausalPreprocessor(pipe), CausalPreprocessor(pipe)
    for frame in rec[:10]:
        stream.step(frame), fresh.step(frame)
    with pytest.raises(ValueError, match=r"channels \[0, 1, 2, 3\] of this frame are too large"):
        stream.step(np.full(4, 1e308))
    with pytest.raises(ValueError, match="expected a frame of numbers"):
        stream.step(["a"] * 4)
    np.testing.assert_array_equal([stream.step(f) for f in rec[10:20]],
                                  [fresh.step(f) for f in rec[10:20]])


@pytest.mark.parametrize("kwargs", [dict(prior_frames=float("nan")), dict(prior_frames=float("inf")),
                                    dict(min_var=float("nan")), dict(prior_mean=[0.0, 1.0, 2.0])])
def test_running_zscore_rejects_priors_it_cannot_pool(kwargs):
    args = dict(prior_mean=0.0, prior_var=1.0, prior_frames=20.0) | kwargs
    with pytest.raises(ValueError, match="running_zscore"):
        running_zscore(np.ones((3, 2)), **args)


def test_fill_last_initial_values_are_one_or_one_per_channel():
    with pytest.raises(ValueError, match=r"fill_last: initial: expected one value or one per "
                                         r"channel \(2\), got shape \(3,\)"):
        fill_last(np.ones((3, 2)), [0.0, 1.0, 2.0])
