"""TTSNetClassifier: the scikit-learn contract, early prediction modes, persistence, bad input."""

import json

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.metrics import f1_score
from sklearn.pipeline import Pipeline

from ttsnet.baselines.rf_stats import RFStatsClassifier
from ttsnet.errors import InputError
from ttsnet.filters import FeatureSpec
from ttsnet.model import PAPER_PARAMS, TTSNetClassifier
from ttsnet.preprocess import make_preprocessor

FAST = dict(n_features=2, n_presentations=40, n_bins=10, cv=3, random_state=0)


def toy_events(n=40, seed=0):
    """Give events: channel 0 ramps up; keep events: channel 0 stays low. Channel 1, 2: noise."""
    rng = np.random.default_rng(seed)
    events, labels = [], []
    for k in range(n):
        length = int(rng.integers(10, 30))
        x = rng.normal(0.0, 0.3, size=(length, 3))
        give = k % 2
        if give:
            x[:, 0] += np.linspace(0.0, 3.0, length)
        events.append(x)
        labels.append(give)
    return events, np.array(labels)


@pytest.fixture(scope="module")
def fitted():
    X, y = toy_events()
    return TTSNetClassifier(**FAST).fit(X, y), X, y


def test_learns_a_separable_toy_problem(fitted):
    model, _, _ = fitted
    X, y = toy_events(seed=1)
    assert f1_score(y, model.predict(X)) >= 0.9


def test_the_corpus_give_and_keep_strings_train_give_as_1_does(fitted):
    model, X, y = fitted
    named = TTSNetClassifier(**FAST).fit(X, np.where(y == 1, "give", "keep"))
    assert named.classes_.tolist() == ["give", "keep"]
    for tau in (0.3, 1.0):
        np.testing.assert_allclose(named.decision_at(X, [tau])[tau], model.decision_at(X, [tau])[tau])
        # scikit-learn's decision_function scores classes_[1], here keep
        np.testing.assert_allclose(named.decision_function(X, tau), -model.decision_function(X, tau))
        assert (named.predict(X, tau) == "give").tolist() == (model.predict(X, tau) == 1).tolist()


def test_predict_proba_rows_are_probabilities_for_the_paper_head():
    X, y = toy_events(20)
    model = TTSNetClassifier(**dict(FAST, **PAPER_PARAMS)).fit(X, y)
    p = model.predict_proba(X[:5])
    assert p.shape == (5, 2) and np.allclose(p.sum(axis=1), 1.0)


def test_predict_proba_columns_follow_classes_whatever_the_labels():
    X, y = toy_events(20)
    params = dict(FAST, **PAPER_PARAMS)
    numeric = TTSNetClassifier(**params).fit(X, y).predict_proba(X)
    named = TTSNetClassifier(**params).fit(X, np.where(y == 1, "give", "keep"))
    np.testing.assert_allclose(named.predict_proba(X), numeric[:, ::-1])  # give, keep
    assert named.classes_[named.predict_proba(X).argmax(axis=1)].tolist() == named.predict(X).tolist()


def test_a_thresholded_head_predicts_give_where_its_score_is_non_negative(fitted):
    model, X, _ = fitted
    scores = model.decision_function(X, tau=0.3)
    assert np.array_equal(model.predict(X, tau=0.3), model.classes_[(scores >= 0).astype(int)])
    assert not hasattr(model, "predict_proba")  # so scikit-learn never asks for it
    with pytest.raises(AttributeError, match="no attribute 'predict_proba'") as info:
        model.predict_proba(X)
    assert "head 'nystroem' gives no probabilities" in str(info.value.__cause__)


def test_inner_folds_choose_bins_and_networks_among_the_candidates():
    X, y = toy_events()
    groups = np.arange(len(X)) % 4
    model = TTSNetClassifier(**FAST, bin_counts=(5, 25), feature_counts=(1, 2)).fit(X, y, groups=groups)
    table = model.head_choice_.table
    assert {(r["n_bins"], r["n_networks"]) for r in table} == {(5, 1), (5, 2), (25, 1), (25, 2)}
    best = max(table, key=lambda r: r["inner_f1"])
    assert model.head_choice_.inner_f1 == best["inner_f1"]
    assert model.decision_function(X).shape == (len(X),)


def test_the_stimulus_current_drives_every_network_and_survives_save_and_load(tmp_path):
    X, y = toy_events()
    groups = np.arange(len(X)) % 4
    weak = TTSNetClassifier(**FAST).fit(X, y, groups=groups)
    strong = TTSNetClassifier(**FAST, i_stim=60.0).fit(X, y, groups=groups)
    assert {net.config.i_stim for net in strong.networks_} == {60.0}
    spikes = [sum(int(b.counts().sum()) for b in m.responses(X, 1.0)[0]) for m in (weak, strong)]
    assert spikes[1] > spikes[0]  # a stronger stimulus fires the stimulated neurons more often
    strong.save(tmp_path / "m")
    loaded = TTSNetClassifier.load(tmp_path / "m")
    assert loaded.i_stim == 60.0
    assert np.array_equal(loaded.decision_function(X, tau=0.5), strong.decision_function(X, tau=0.5))


def test_trees_answer_only_the_fractions_where_their_inner_f1_is_higher_and_survive_save_and_load(tmp_path):
    X, y = toy_events()
    groups = np.arange(len(X)) % 4
    model = TTSNetClassifier(**FAST, head="linear", tau_heads=("trees",)).fit(X, y, groups=groups)
    choice = model.head_choice_
    rows = [r for r in choice.table if r.get("head") == "trees"]
    taus = sorted({r["tau"] for r in rows})
    assert taus == sorted(choice.thresholds)  # the challenger was tried at every fraction
    assert 0 < len(choice.per_tau) < len(taus)  # on this toy problem it wins some, not all
    for tau in taus:
        # alone and blended with the chosen head; each row holds the best F1 before it
        won = [r["inner_f1_at_tau"] > r["best_f1_before"] for r in rows if r["tau"] == tau]
        assert (tau in choice.per_tau) == any(won)
        assert choice.per_tau.get(tau, {"head": "trees"})["head"] == "trees"
    assert model.fit_report()["tau_heads"] == {f"{t:.2f}": h for t, h in sorted(choice.per_tau.items())}
    model.save(tmp_path / "m")
    loaded = TTSNetClassifier.load(tmp_path / "m")
    assert loaded.tau_heads == ("trees",) and loaded.head_choice_.per_tau == choice.per_tau
    for tau in (0.1, 0.5, 1.0):
        assert np.array_equal(loaded.decision_function(X, tau=tau), model.decision_function(X, tau=tau))


def test_tau_heads_must_be_known_thresholded_heads():
    X, y = toy_events(10)
    with pytest.raises(ValueError, match="tau_heads: unknown heads \\['forest'\\]"):
        TTSNetClassifier(**FAST, tau_heads=("forest",)).fit(X, y)
    with pytest.raises(ValueError, match="'tau_heads' parameter of TTSNetClassifier must be an array-like"):
        TTSNetClassifier(**FAST, tau_heads="trees").fit(X, y)
    with pytest.raises(ValueError, match="each head once"):
        TTSNetClassifier(**FAST, tau_heads=("trees", "trees")).fit(X, y)
    with pytest.raises(ValueError, match="tau_heads needs one of the thresholded heads"):
        TTSNetClassifier(**dict(FAST, **PAPER_PARAMS), tau_heads=("trees",)).fit(X, y)


def test_inner_folds_choose_among_time_spans_and_the_head_reads_the_chosen_spans(tmp_path):
    X, y = toy_events()
    groups = np.arange(len(X)) % 4
    model = TTSNetClassifier(**FAST, time_bin_counts=(1, 3)).fit(X, y, groups=groups)
    assert {r["time_bins"] for r in model.head_choice_.table} == {1, 3}
    forced = TTSNetClassifier(**FAST, time_bin_counts=(3,)).fit(X, y, groups=groups)
    view = forced.head_choice_.view
    assert view["time_bins"] == 3
    assert forced.train_descriptors_.shape[1] == view["n_networks"] * view["n_bins"] * 3
    d = forced.descriptors(X, tau=1.0, n_bins=view["n_bins"], time_bins=3)
    n_train = len(X)  # the stored rows run tau by tau; tau 1.0 is the last block
    assert np.allclose(d[:, :forced.train_descriptors_.shape[1]], forced.train_descriptors_[-n_train:])
    forced.save(tmp_path / "m")
    loaded = TTSNetClassifier.load(tmp_path / "m")
    assert loaded.time_bin_counts == (3,)
    assert np.array_equal(forced.decision_function(X, tau=0.5), loaded.decision_function(X, tau=0.5))


def test_decision_fusion_scores_are_the_mean_of_one_head_per_network(tmp_path):
    X, y = toy_events()
    groups = np.arange(len(X)) % 4
    model = TTSNetClassifier(**FAST, fusion="decision").fit(X, y, groups=groups)
    assert model.head_choice_.view["fusion"] == "decision"
    d = model.descriptors(X, tau=0.5, n_bins=model.head_choice_.view["n_bins"])
    width = model.head_choice_.view["n_bins"]
    expected = np.zeros(len(X))
    for inner in model.classifier_.models:  # the inner folds' fused heads, averaged
        head = inner[min(inner, key=lambda t: abs(t - 0.5))]
        assert len(head.heads) == model.head_choice_.view["n_networks"]
        parts = [h.decision_function(d[:, b * width:(b + 1) * width]) for b, h in enumerate(head.heads)]
        expected += np.mean(parts, axis=0) / len(model.classifier_.models)
    threshold = model.head_choice_.thresholds[min(model.head_choice_.thresholds, key=lambda t: abs(t - 0.5))]
    assert np.allclose(model.decision_function(X, tau=0.5), expected - threshold)
    X2, y2 = toy_events(seed=1)
    assert f1_score(y2, model.predict(X2)) >= 0.9
    model.save(tmp_path / "m")
    loaded = TTSNetClassifier.load(tmp_path / "m")
    assert np.array_equal(loaded.decision_function(X2), model.decision_function(X2))


def test_decision_fusion_with_the_paper_head_is_rejected_before_any_training():
    X, y = toy_events(20)
    with pytest.raises(ValueError, match="fuses features only"):
        TTSNetClassifier(**dict(FAST, **PAPER_PARAMS), fusion="decision").fit(X, y)


def test_string_labels_are_returned_as_given():
    X, y = toy_events(20)
    labels = np.where(y == 1, "give", "keep")
    model = TTSNetClassifier(**FAST).fit(X, labels)
    assert set(model.predict(X)) <= {"give", "keep"}
    assert model.classes_.tolist() == ["give", "keep"]


def test_get_params_and_clone_round_trip():
    model = TTSNetClassifier(n_bins=7, classifier="random_forest")
    copy = clone(model)
    assert copy.get_params() == model.get_params()
    assert copy.set_params(n_bins=3).n_bins == 3


def test_sits_in_a_pipeline_with_the_preprocessing():
    X, y = toy_events()
    X = [x.copy() for x in X]
    X[0][3, 1] = np.nan  # a dropout, filled by the pipeline
    pipe = Pipeline([("pre", make_preprocessor()), ("ttsnet", TTSNetClassifier(**FAST))]).fit(X, y)
    assert f1_score(y, pipe.predict(X)) >= 0.9


def test_the_pipeline_takes_equal_length_events_as_one_3d_array_as_the_classifier_does():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(16, 12, 3)) + (np.arange(16) % 2)[:, None, None]
    y = np.arange(16) % 2
    pipe = Pipeline([("pre", make_preprocessor()), ("ttsnet", TTSNetClassifier(**FAST))])
    from_array = pipe.fit(X, y).decision_function(X)
    np.testing.assert_array_equal(from_array, pipe.fit(list(X), y).decision_function(list(X)))


def test_the_reference_stdp_rule_trains_the_networks_by_izhikevichs_scheme():
    X, y = toy_events(20)
    pair = TTSNetClassifier(**FAST).fit(X, y)
    ref = TTSNetClassifier(**FAST, stdp_rule="reference").fit(X, y)
    assert ref.networks_[0].config.stdp.rule == "reference"
    assert pair.networks_[0].config.stdp.rule == "pair"
    assert not np.array_equal(pair.networks_[0].weights, ref.networks_[0].weights)
    assert ref.get_params()["stdp_rule"] == "reference"


def test_same_seed_gives_same_predictions_and_weights():
    X, y = toy_events(20)
    a = TTSNetClassifier(**FAST).fit(X, y)
    b = TTSNetClassifier(**FAST).fit(X, y)
    assert np.array_equal(a.networks_[0].weights, b.networks_[0].weights)
    assert np.array_equal(a.decision_function(X), b.decision_function(X))
    c = TTSNetClassifier(**dict(FAST, random_state=1)).fit(X, y)
    assert not np.array_equal(a.networks_[0].weights, c.networks_[0].weights)


def test_a_loaded_model_rebuilds_the_inner_folds_of_integer_subject_ids(tmp_path):
    # twelve subjects of equal size: GroupKFold orders them by id, and "10" < "2" as text
    X, y = toy_events(48)
    groups = np.arange(48) % 12
    model = TTSNetClassifier(**FAST, tau_heads=("trees",)).fit(X, y, groups=groups)
    model.save(tmp_path / "m")
    loaded = TTSNetClassifier.load(tmp_path / "m")
    assert loaded.train_groups_.dtype.kind == "i"
    for tau in (0.2, 1.0):
        assert np.array_equal(loaded.decision_function(X, tau=tau), model.decision_function(X, tau=tau))


def test_save_and_load_give_identical_predictions(fitted, tmp_path):
    model, X, _ = fitted
    model.save(tmp_path / "m")
    loaded = TTSNetClassifier.load(tmp_path / "m")
    assert np.array_equal(model.decision_function(X, tau=0.3), loaded.decision_function(X, tau=0.3))
    assert not list((tmp_path / "m").glob("*.pkl"))



@pytest.mark.parametrize("labels", [(False, True), ("keep", "give")])
def test_a_model_fitted_on_bool_or_named_labels_loads_with_them(tmp_path, labels):
    X, y = toy_events()
    named = np.where(np.asarray(y) == 1, labels[1], labels[0])
    model = TTSNetClassifier(**FAST).fit(X, named)
    model.save(tmp_path / "m")
    loaded = TTSNetClassifier.load(tmp_path / "m")
    assert loaded.classes_.tolist() == sorted(labels)
    assert np.array_equal(loaded.predict(X), model.predict(X))


def test_a_model_with_numpy_number_parameters_saves_and_loads(tmp_path):
    X, y = toy_events()
    model = TTSNetClassifier(**{**FAST, "i_stim": np.float32(20.0), "n_bins": np.int64(10)}).fit(X, y)
    model.save(tmp_path / "m")  # before: TypeError, float32 is not JSON serializable
    loaded = TTSNetClassifier.load(tmp_path / "m")
    assert loaded.i_stim == 20.0 and np.array_equal(loaded.predict(X), model.predict(X))

def edit_meta(directory, change):
    path = directory / "model.json"
    meta = json.loads(path.read_text())
    change(meta)
    path.write_text(json.dumps(meta))


def edit_head(directory, change):
    with np.load(directory / "head.npz") as data:
        arrays = dict(data)
    change(arrays)
    np.savez(directory / "head.npz", **arrays)


def set_first(name, value):
    def change(arrays):
        arrays[name].flat[0] = value
    return change


@pytest.mark.parametrize("change, message", [
    pytest.param(lambda m: m["params"].update(foo=1),
                 r"model.json: params: .*unexpected keyword argument 'foo'", id="unknown param"),
    pytest.param(lambda m: m["params"].pop("nhnf_norm"),
                 r"model.json: params: missing \['nhnf_norm'\]", id="missing param"),
    pytest.param(lambda m: m["params"].update(kernels="RS"),
                 r"model.json: params: The 'kernels' parameter", id="kernels str"),
    pytest.param(lambda m: m["params"].update(train_taus=[0.5, "x"]),
                 r"model.json: params: train_taus must be a sequence of fractions of an event",
                 id="tau str"),
    pytest.param(lambda m: m.update(classes=[0, 1, 2]),
                 r"model.json: field 'classes' must be two distinct labels", id="three classes"),
    pytest.param(lambda m: m.update(feature_specs="ab"),
                 r"model.json: field 'feature_specs' must be a non-empty list of \[channel, "
                 r"filter\] pairs", id="specs str"),
    pytest.param(lambda m: m["feature_specs"].__setitem__(0, [7, "identity"]),
                 r"model.json: field 'feature_specs': .* names channel 7, the model reads 3",
                 id="spec channel"),
    pytest.param(lambda m: m.pop("head_choice"), r"model.json: missing field 'head_choice'",
                 id="no head choice"),
    pytest.param(lambda m: m["head_choice"].update(params={"foo": 1}),
                 r"model.json: head_choice: field 'params' must be the nystroem head's parameters "
                 r"\['C', 'g'\]", id="head params"),
    pytest.param(lambda m: m["head_choice"]["thresholds"][0].__setitem__(1, float("nan")),
                 r"model.json: head_choice: field 'thresholds' must be a list of \[tau, finite "
                 r"number\] pairs", id="threshold NaN"),
    pytest.param(lambda m: m["head_choice"]["thresholds"].pop(),
                 r"head_choice: the taus of field 'thresholds' must be the training fractions",
                 id="threshold missing"),
    pytest.param(lambda m: m["head_choice"]["view"].update(n_networks=5),
                 r"head_choice.view: field 'n_networks' must be an integer >= 1 and <= 2",
                 id="view networks"),
    pytest.param(lambda m: m["head_choice"]["view"].update(n_bins=7),
                 r"head.npz: descriptors must be a \(240x14\) array .* got shape \(240, 20\)",
                 id="view bins"),
    pytest.param(lambda m: m["params"].update(kernels=["XX", "YY"]),
                 r"model.json: params: SNNConfig.kernels\[0\]: unknown excitatory kernel 'XX'",
                 id="kernels"),
    pytest.param(lambda m: m["head_choice"].update(params={"C": 10 ** 400, "g": 0.3}),
                 r"model.json: head_choice: field 'params' must be the nystroem head's",
                 id="head C of 400 digits"),
    pytest.param(lambda m: m["head_choice"].update(per_tau=[[0.15, {"head": "trees",
                                                                     "min_samples_leaf": 5}]]),
                 r"head_choice: the taus of field 'per_tau' must be among the training fractions",
                 id="per-tau tau"),
    pytest.param(lambda m: m["head_choice"].update(per_tau=[[m["head_choice"]["thresholds"][0][0],
                                                             {"head": "trees", "min_samples_leaf": 5,
                                                              "blend": None}]]),
                 r"head_choice: per_tau .* blend must be two finite weights", id="blend null"),
    pytest.param(lambda m: m["params"].update(t_ms=100),
                 r"network_00.npz: \(kernels, t_ms, i_stim, stdp rule, n_presentations\) .* "
                 r"differ from the params in model.json", id="network t_ms"),
    # before: a view without its fusion read as "feature" whatever the params said
    pytest.param(lambda m: m["head_choice"]["view"].pop("fusion"),
                 r"head_choice.view: missing field 'fusion' \('feature', the params' fusion\)",
                 id="view fusion missing"),
    pytest.param(lambda m: m["head_choice"]["view"].update(fusion="decision"),
                 r"head_choice.view: field 'fusion' must be 'feature', the params' fusion",
                 id="view fusion other"),
    pytest.param(lambda m: m["head_choice"]["view"].pop("time_bins"),
                 r"head_choice.view: missing field 'time_bins'", id="view time bins missing"),
    pytest.param(lambda m: m.update(grouped=True),
                 r"head.npz: groups_of_events missing, but .*model.json says grouped=true",
                 id="grouped without groups"),
    pytest.param(lambda m: m.pop("grouped"), r"model.json: missing field 'grouped'", id="no grouped"),
])
def test_a_damaged_model_json_is_an_input_error_naming_the_file_and_field(fitted, tmp_path,
                                                                         change, message):
    # before: KeyError/TypeError/unpacking errors on load, scikit-learn's feature-count error
    # or NaN scores at predict time, or a model that silently used the wrong thresholds
    fitted[0].save(tmp_path / "m")
    edit_meta(tmp_path / "m", change)
    with pytest.raises(InputError, match=message):
        TTSNetClassifier.load(tmp_path / "m")


@pytest.mark.parametrize("change, message", [
    pytest.param(lambda a: a.pop("low"), r"head.npz: missing arrays \['low'\]", id="no low"),
    pytest.param(set_first("low", np.nan),
                 r"head.npz: low must be a \(2\) array of finite numbers, got nan at \[0\]",
                 id="low NaN"),
    pytest.param(set_first("groups", 9999),
                 r"head.npz: groups must be \(2 features x 40 levels x 5 neurons\) excitatory "
                 r"indices in \[0, 200\)", id="groups range"),
    pytest.param(set_first("descriptors", np.nan), r"head.npz: descriptors .* got nan at \[0, 0\]",
                 id="descriptor NaN"),
    pytest.param(lambda a: a.update(labels=a["labels"][:10]),
                 r"head.npz: labels must be 0 \(keep\) / 1 \(give\), one per event and "
                 r"training fraction", id="labels short"),
    # before: accepted, and half the decisions flipped (fit never writes low above high)
    pytest.param(lambda a: a.update(low=a["high"] + 1.0),
                 r"head.npz: low must not exceed high \(feature 0: ", id="low above high"),
    pytest.param(lambda a: a.update(groups_of_events=np.arange(120.0)),
                 r"head.npz: groups_of_events present, but .*model.json says grouped=false",
                 id="groups without grouped"),
    pytest.param(lambda a: a.update(low=a["low"].astype(complex)),
                 r"head.npz: low must be a \(2\) array of finite numbers, got dtype complex128",
                 id="low complex"),
])
def test_damaged_head_arrays_are_an_input_error_naming_the_array(fitted, tmp_path, change, message):
    # before: a KeyError, scikit-learn's NaN error, or an error only at predict time
    fitted[0].save(tmp_path / "m")
    edit_head(tmp_path / "m", change)
    with pytest.raises(InputError, match=message):
        TTSNetClassifier.load(tmp_path / "m")


def test_a_model_fitted_with_groups_keeps_them_and_refuses_a_damaged_copy(tmp_path):
    X, y = toy_events()
    groups = (np.arange(len(X)) % 4).astype(float)
    model = TTSNetClassifier(**FAST).fit(X, y, groups=groups)
    model.save(tmp_path / "m")
    assert json.loads((tmp_path / "m" / "model.json").read_text())["grouped"] is True
    loaded = TTSNetClassifier.load(tmp_path / "m")
    assert np.array_equal(loaded.decision_function(X), model.decision_function(X))
    edit_head(tmp_path / "m", set_first("groups_of_events", np.nan))  # before: decisions moved
    with pytest.raises(InputError, match=r"head.npz: groups_of_events must hold one subject id "
                                         r"\(finite numbers or text\) per event"):
        TTSNetClassifier.load(tmp_path / "m")
    edit_head(tmp_path / "m", lambda a: a.pop("groups_of_events"))
    with pytest.raises(InputError, match="groups_of_events missing, but .* says grouped=true"):
        TTSNetClassifier.load(tmp_path / "m")


def test_saved_model_files_that_are_not_json_or_npz_name_the_file(fitted, tmp_path):
    fitted[0].save(tmp_path / "m")
    for junk in (b"not an archive", b""):  # b"": numpy's EOFError
        (tmp_path / "m" / "head.npz").write_bytes(junk)
        with pytest.raises(InputError, match="head.npz: not a readable .npz file"):
            TTSNetClassifier.load(tmp_path / "m")
    fitted[0].save(tmp_path / "m")
    (tmp_path / "m" / "network_00.npz").write_bytes(b"")
    with pytest.raises(InputError, match="network_00.npz: not a readable .npz file"):
        TTSNetClassifier.load(tmp_path / "m")
    (tmp_path / "m" / "head.npz").unlink()
    with pytest.raises(InputError, match="head.npz: missing"):
        TTSNetClassifier.load(tmp_path / "m")
    (tmp_path / "m" / "model.json").write_text('{"format_version": 3, "par')
    with pytest.raises(InputError, match="model.json: not valid JSON"):
        TTSNetClassifier.load(tmp_path / "m")
    (tmp_path / "m" / "model.json").write_text("[3]")
    with pytest.raises(InputError, match="model.json: expected a JSON object, got list"):
        TTSNetClassifier.load(tmp_path / "m")
    (tmp_path / "m" / "model.json").write_bytes(b'{"format_version": "\xff"}')
    with pytest.raises(InputError, match="model.json: not UTF-8 text"):
        TTSNetClassifier.load(tmp_path / "m")


def test_total_norm_makes_each_network_descriptor_sum_to_one_over_the_prefix_window():
    X, y = toy_events(20)
    model = TTSNetClassifier(**FAST, nhnf_norm="total").fit(X, y)
    d = model.descriptors(X[:4], tau=0.2, mode="prefix").reshape(4, model.n_features, model.n_bins)
    sums = d.sum(axis=2)
    assert np.all(np.isclose(sums, 1.0) | np.isclose(sums, 0.0))


def test_window_norm_counts_spikes_per_ms_of_the_prefix_window(fitted):
    model, X, _ = fitted
    spikes, t_end = model.responses(X[:4], tau=0.2, mode="prefix")
    d = model.descriptors(X[:4], tau=0.2, mode="prefix").reshape(4, model.n_features, model.n_bins)
    for i in range(4):
        times, _ = spikes[0].spikes(i)
        assert d[i, 0].sum() == pytest.approx(np.count_nonzero(times < t_end[i]) / t_end[i])
    assert t_end.tolist() == [5 * int(np.ceil(0.2 * len(x) - 1e-9)) for x in X[:4]]


def test_continue_mode_at_tau_equals_feeding_the_truncated_event(fitted):
    model, X, _ = fitted
    event = X[3]
    k = int(np.ceil(0.4 * len(event)))
    assert np.array_equal(model.descriptors([event], tau=0.4, mode="continue")[:, :],
                          model.descriptors([event[:k]], tau=1.0, mode="continue"))


def test_the_head_trains_on_every_event_at_every_train_tau():
    X, y = toy_events(20)
    model = TTSNetClassifier(**FAST, train_taus=(0.3, 0.6, 1.0)).fit(X, y)
    assert model.train_descriptors_.shape[0] == 3 * len(X)
    assert sorted(model.head_choice_.thresholds) == [0.3, 0.6, 1.0]


def _with_new_future(X, tau, seed=5):
    """The same events with every frame after the first ceil(tau L) replaced by noise."""
    rng = np.random.default_rng(seed)
    out = []
    for x in X:
        k = int(np.ceil(tau * len(x) - 1e-9))
        x = x.copy()
        x[k:] = rng.normal(0.0, 3.0, size=x[k:].shape)
        out.append(x)
    return out


@pytest.mark.parametrize("mode", ["prefix", "continue"])
def test_frames_after_the_prefix_change_nothing_at_that_tau(fitted, mode):
    model, X, _ = fitted
    changed = _with_new_future(X, 0.3)
    assert np.array_equal(model.descriptors(X, tau=0.3, mode=mode),
                          model.descriptors(changed, tau=0.3, mode=mode))
    assert np.array_equal(model.predict(X, tau=0.3, mode=mode), model.predict(changed, tau=0.3, mode=mode))
    assert not np.array_equal(model.descriptors(X, tau=1.0, mode=mode),
                              model.descriptors(changed, tau=1.0, mode=mode))


def test_centred_filters_let_the_future_into_a_prefix():
    X, y = toy_events(20)
    specs = [FeatureSpec(0, "gabor_1")]
    model = TTSNetClassifier(**dict(FAST, n_features=1), filter_mode="centred", feature_specs=specs).fit(X, y)
    changed = _with_new_future(X, 0.3)
    assert not np.array_equal(model.descriptors(X, tau=0.3, mode="prefix"),
                              model.descriptors(changed, tau=0.3, mode="prefix"))


def test_lead_in_frames_warm_the_filters_and_are_never_encoded():
    X, y = toy_events(20)
    rng = np.random.default_rng(3)
    history = [np.vstack([rng.normal(size=(31, 3)), x]) for x in X]
    model = TTSNetClassifier(**FAST, lead_in=31).fit(history, y)
    spikes, t_end = model.responses(history, tau=1.0, mode="prefix")
    assert t_end.tolist() == [5 * len(x) for x in X]
    with pytest.raises(ValueError, match="after 31 lead-in frames"):
        model.predict([np.zeros((31, 3))])


def test_without_a_network_the_descriptor_is_the_input_level_histogram():
    X, y = toy_events(20)
    model = TTSNetClassifier(**FAST, use_network=False).fit(X, y)
    assert model.networks_ == []
    levels = model.quantizer_.transform(model._features(X[:3]))
    d = model.descriptors(X[:3], tau=1.0).reshape(3, model.n_features, model.n_bins)
    for i, lv in enumerate(levels):
        # contiguous mapping: bin b of 10 over 250 neurons = levels 5b .. 5b + 4, 5 stimuli a frame
        counts = np.bincount(lv[:, 0] // 5, minlength=10) * 5
        assert d[i, 0] == pytest.approx(counts / (5 * len(lv)))


def test_the_paper_configuration_predicts_by_platt_argmax():
    X, y = toy_events()
    model = TTSNetClassifier(**dict(FAST, **PAPER_PARAMS)).fit(X, y)
    p = model.predict_proba(X)
    assert np.array_equal(model.predict(X), model.classes_[np.argmax(p, axis=1)])


def test_wrong_channel_count_between_fit_and_predict(fitted):
    model, _, _ = fitted
    with pytest.raises(ValueError, match="event 0: has 4 channels, expected 3"):
        model.predict([np.zeros((10, 4))])


@pytest.mark.parametrize("bad,message", [
    ([np.zeros((0, 3))], "event 0: expected a non-empty"),
    ([np.full((5, 3), np.nan)], "event 0: contains NaN"),
    ([np.zeros((5, 3)), np.ones((5, 3)) + 2j], "event 1: complex values are not supported"),
    ([np.zeros((12, 0))], r"event 0: .* at least one channel, got shape \(12, 0\)"),
    ([np.array([[1.0, "n/a", 2.0]], dtype=object)], "event 0: .* of numbers, could not convert"),
    ([[[1.0, 2.0, 3.0], [4.0]]], "event 0: .* of numbers"),
])
def test_bad_events_are_rejected_with_the_event_named(fitted, bad, message):
    model, _, _ = fitted
    with pytest.raises(ValueError, match=message):
        model.predict(bad)


def test_one_class_training_set_is_rejected():
    X, _ = toy_events(10)
    with pytest.raises(ValueError, match="exactly two classes"):
        TTSNetClassifier(**FAST).fit(X, np.ones(10, int))


@pytest.mark.parametrize("tau", [0.0, 1.5, -1.0, None])
def test_tau_outside_unit_interval_is_rejected(fitted, tau):
    model, X, _ = fitted
    with pytest.raises(ValueError, match="tau must lie in"):
        model.predict(X[:2], tau=tau)


@pytest.mark.parametrize("param,value,message", [
    ("classifier", "knn", "'classifier' parameter of TTSNetClassifier must be a str among"),
    ("partial_mode", "middle", "'partial_mode' parameter of TTSNetClassifier must be a str among"),
    ("n_bins", 0, r"'n_bins' parameter of TTSNetClassifier must be an int in the range \[1, inf\)"),
    ("stdp_rule", "hebb", "'stdp_rule' parameter of TTSNetClassifier must be a str among"),
    ("time_bin_counts", (0, 2), "time_bin_counts must be positive"),
])
def test_bad_parameters_are_rejected_at_fit(param, value, message):
    X, y = toy_events(10)
    with pytest.raises(ValueError, match=message):
        TTSNetClassifier(**dict(FAST, **{param: value})).fit(X, y)


def test_inner_folds_whose_training_subjects_lack_a_class_are_a_clear_error():
    X, y = toy_events(12)
    groups = np.array(["A"] * 4 + ["B"] * 4 + ["C"] * 4)
    y = y.copy()
    y[groups == "C"] = 0  # only A gives: holding out A leaves B and C without a give event
    y[groups == "B"] = 0
    with pytest.raises(ValueError, match=r"holding out subjects \['A'\] leaves training "
                                         r"subjects \['B', 'C'\] without any give event"):
        TTSNetClassifier(**FAST).fit(X, y, groups=groups)


def test_an_empty_list_of_training_fractions_is_a_clear_error():
    X, y = toy_events(12)
    with pytest.raises(ValueError, match="train_taus: at least one training fraction"):
        TTSNetClassifier(**dict(FAST, train_taus=())).fit(X, y)


def test_an_empty_list_of_objective_fractions_is_a_clear_error_before_any_training():
    X, y = toy_events(12)
    for model in (TTSNetClassifier(**dict(FAST, objective_taus=())),
                  RFStatsClassifier(n_estimators=5, cv=2, objective_taus=())):
        with pytest.raises(ValueError, match="objective_taus: at least one fraction"):
            model.fit(X, y)


def test_an_objective_fraction_given_twice_is_not_taken_for_a_missing_one(recwarn):
    X, y = toy_events(12)
    TTSNetClassifier(**dict(FAST, objective_taus=(0.3, 0.3))).fit(X, y)
    assert not [w for w in recwarn if "objective_taus" in str(w.message)]


def test_objective_fractions_the_head_is_not_trained_on_are_named_in_a_warning():
    X, y = toy_events(12)
    model = TTSNetClassifier(**dict(FAST, objective_taus=(0.15, 0.3)))
    with pytest.warns(UserWarning, match=r"objective_taus \[0.15, 0.3\] are not all among .* "
                                         r"the head is selected on \[0.3\]"):
        model.fit(X, y)



@pytest.mark.parametrize("params, message", [
    (dict(t_ms=4), r"t_ms = 4 ms window holds no frame of 5 ms"),
    (dict(bin_counts=(0,)), "bin_counts must be positive integers"),
    (dict(bin_counts=(2.5,)), "bin_counts must be positive integers"),
    (dict(time_bin_counts=(0,)), "time_bin_counts must be positive integers"),
    (dict(feature_counts=(0,)), "feature_counts must be positive integers")])
def test_settings_that_would_fail_after_training_are_errors_before_any_network_is_trained(
        params, message, monkeypatch):
    X, y = toy_events(12)
    model = TTSNetClassifier(**dict(FAST, **params))
    monkeypatch.setattr(model, "_fit_networks", lambda *a: pytest.fail("trained first"))
    with pytest.raises(ValueError, match=message):
        model.fit(X, y)
