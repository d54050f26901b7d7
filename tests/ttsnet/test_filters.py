"""Filter bank, chi-square ranking and selection (paper VI.B, Table 2)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ttsnet.filters import (FILTERS, KERNELS, FeatureSpec, apply_filter, extract, feature_table,
                            rank_features, select_features)


def test_there_are_six_filters_in_paper_order():
    assert FILTERS == ("identity", "sobel", "canny", "log", "gabor_1", "gabor_2")


def test_identity_returns_the_signal():
    x = np.arange(10.0)
    assert np.array_equal(apply_filter(x, "identity"), x)


def test_sobel_of_a_ramp_is_its_slope_away_from_the_edges():
    x = 3.0 * np.arange(20.0)
    assert apply_filter(x, "sobel")[2:-2] == pytest.approx(np.full(16, 3.0))


def test_log_of_a_parabola_is_its_second_derivative():
    t = np.arange(40.0)
    assert apply_filter(0.5 * 2.0 * t ** 2, "log")[8:-8] == pytest.approx(np.full(24, 2.0))


@pytest.mark.parametrize("name", ["sobel", "log", "gabor_1", "gabor_2", "canny"])
def test_derivative_like_filters_ignore_a_constant(name):
    assert np.allclose(apply_filter(np.full(30, 7.0), name), 0.0)


def test_canny_marks_one_frame_at_a_step():
    x = np.r_[np.zeros(20), np.ones(20)]
    y = apply_filter(x, "canny")
    assert np.count_nonzero(y) == 1 and abs(np.flatnonzero(y)[0] - 19.5) <= 1


def test_gabor_1_responds_more_to_1_hz_than_gabor_2():
    t = np.arange(200) / 20.0
    slow = np.sin(2 * np.pi * 1.0 * t)
    assert np.abs(apply_filter(slow, "gabor_1")).mean() > np.abs(apply_filter(slow, "gabor_2")).mean()


def test_filters_keep_shape_and_work_per_channel():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(30, 4))
    for name in FILTERS:
        y = apply_filter(x, name)
        assert y.shape == x.shape
        assert np.allclose(y[:, 2], apply_filter(x[:, 2], name))


def test_nan_input_and_unknown_filter_are_value_errors():
    with pytest.raises(ValueError, match="NaN"):
        apply_filter(np.array([1.0, np.nan]), "sobel")
    with pytest.raises(ValueError, match="unknown filter"):
        apply_filter(np.zeros(3), "median")


def _toy(seed=0, n=120):
    """Channel 1 carries a ramp in 'give' events only; channels 0 and 2 are noise."""
    rng = np.random.default_rng(seed)
    segs, labels = [], []
    for i in range(n):
        y = i % 2
        x = rng.normal(size=(rng.integers(20, 40), 3))
        if y:
            x[:, 1] += np.linspace(0, 4, x.shape[0])
        segs.append(x)
        labels.append(y)
    return segs, np.array(labels)


def test_ranking_puts_the_informative_channel_first():
    segs, y = _toy()
    ranked = rank_features(segs, y, ["a", "b", "c"])
    assert len(ranked) == 3 * 6
    assert ranked[0][0].channel == 1
    assert ranked[0][1] > 5 * max(v for s, v in ranked if s.channel != 1)
    assert [v for _, v in ranked] == sorted((v for _, v in ranked), reverse=True)


def test_shuffled_labels_give_low_scores():
    segs, y = _toy()
    real = rank_features(segs, y, ["a", "b", "c"])[0][1]
    shuffled = rank_features(segs, np.random.default_rng(1).permutation(y), ["a", "b", "c"])[0][1]
    assert shuffled < real / 5


def test_select_returns_top_m_and_extract_applies_them():
    segs, y = _toy()
    specs = select_features(segs, y, ["a", "b", "c"], m=4)
    assert len(specs) == 4 and all(isinstance(s, FeatureSpec) for s in specs)
    out = extract(segs[0], specs)
    assert out.shape == (segs[0].shape[0], 4)
    assert np.allclose(out[:, 0], apply_filter(segs[0][:, specs[0].channel], specs[0].filter))


def test_table_lists_rank_feature_name_and_chi2_like_table_2():
    ranked = [(FeatureSpec(1, "log"), 12.345), (FeatureSpec(0, "identity"), 3.0)]
    table = feature_table(ranked, ["Epoc.gyro_x", "Epoc.gyro_y"])
    lines = table.splitlines()
    assert lines[0].split() == ["Rank", "Feature", "Chi2"]
    assert lines[1].split() == ["1", "Epoc.gyro_y", "(LoG)", "12.35"]
    assert FeatureSpec(0, "gabor_2").name(["x"]) == "x (Gabor 2)"


def test_rank_rejects_mismatched_labels_and_channels():
    segs, y = _toy(n=10)
    with pytest.raises(ValueError, match="labels must be"):
        rank_features(segs, y[:5], ["a", "b", "c"])
    with pytest.raises(ValueError, match="expected \\(L, 2\\)"):
        rank_features(segs, y, ["a", "b"])
    with pytest.raises(ValueError, match="two classes"):
        rank_features(segs, np.zeros(10, dtype=int), ["a", "b", "c"])


@pytest.mark.parametrize("name", FILTERS)
def test_a_causal_filter_reads_no_frame_after_the_one_it_reports(name):
    rng = np.random.default_rng(4)
    x = rng.normal(size=(60, 2))
    changed = x.copy()
    changed[25:] = rng.normal(size=(35, 2))
    assert np.array_equal(apply_filter(x, name, causal=True)[:25],
                          apply_filter(changed, name, causal=True)[:25])


def test_a_causal_filter_is_the_centred_one_delayed_by_its_radius():
    x = np.random.default_rng(5).normal(size=80)
    r = KERNELS["gabor_2"].size // 2  # sigma 2.5 frames, radius ceil(3 sigma) = 8
    assert r == 8
    assert apply_filter(x, "gabor_2", causal=True)[2 * r:] == pytest.approx(
        apply_filter(x, "gabor_2")[r:-r])


def test_selection_can_rank_on_prefixes_and_keep_one_filter_per_channel():
    rng = np.random.default_rng(6)
    segs, labels = [], []
    for k in range(60):
        x = rng.normal(size=(20, 3))
        if k % 2:
            x[:4, 1] += 3.0  # channel 1 tells the classes apart in the first frames only
            x[10:, 2] += 3.0  # channel 2 only late
        segs.append(x)
        labels.append(k % 2)
    early = select_features(segs, np.array(labels), ["a", "b", "c"], m=2, one_per_channel=True,
                            causal=True, prefix_taus=(0.1, 0.2))
    assert early[0].channel == 1 and len({s.channel for s in early}) == 2


@settings(max_examples=100, deadline=None)
@given(st.integers(1, 40), st.integers(1, 4), st.integers(0, 2 ** 31 - 1), st.booleans())
def test_quantiles_of_repeated_rows_equal_numpys_quantiles_of_the_repeated_array(n, m, seed, ties):
    from ttsnet.filters import _repeated_quantiles

    rng = np.random.default_rng(seed)
    x = rng.integers(0, 4, (n, m)).astype(float) if ties else rng.normal(size=(n, m))
    count = rng.integers(1, 6, n)
    probs = np.linspace(0, 1, 9)[1:-1]
    want = np.quantile(np.repeat(x, count, axis=0), probs, axis=0)
    assert np.array_equal(_repeated_quantiles(x, count, probs), want)
