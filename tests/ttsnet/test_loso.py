"""The one leave-one-subject-out runner: folds in order, the same results in parallel, joblib's
n_jobs convention, and clear errors for impossible splits."""

import os

import pytest
from hypothesis import given, strategies as st

from ttsnet.errors import ConfigError, InputError, OrnurseError
from ttsnet.loso import resolve_jobs, run_folds, split_subjects
from ttsnet.progress import progress_bar


def _score(data, held_out, config):
    return (held_out, data[held_out] * config)


def test_split_subjects_holds_out_exactly_one_and_keeps_the_order():
    assert split_subjects(["S03", "S01", "S02"], "S01") == (["S03", "S02"], ["S01"])


@pytest.mark.parametrize("subjects, held_out, message", [
    (["S01", "S02"], "S09", "not in the corpus"),
    (["S01"], "S01", "at least 2 subjects"),
])
def test_split_subjects_rejects_impossible_splits(subjects, held_out, message):
    with pytest.raises(InputError, match=message):
        split_subjects(subjects, held_out)


def test_run_folds_returns_one_result_per_subject_in_order_serial_and_parallel():
    data = {"a": 1, "b": 2, "c": 3}
    serial = run_folds(_score, data, ["c", "a", "b"], 10)
    assert serial == [("c", 30), ("a", 10), ("b", 20)]
    assert run_folds(_score, data, ["c", "a", "b"], 10, n_jobs=2) == serial


@given(st.integers(min_value=-64, max_value=64).filter(lambda n: n != 0))
def test_resolve_jobs_follows_joblib_and_never_gives_less_than_one(n):
    jobs = resolve_jobs(n)
    assert jobs >= 1
    assert jobs == (n if n > 0 else max(1, (os.cpu_count() or 1) + 1 + n))


@pytest.mark.parametrize("bad", [0, 1.5, True, "2"])
def test_resolve_jobs_rejects_zero_and_non_integers(bad):
    with pytest.raises(ConfigError, match="n_jobs"):
        resolve_jobs(bad)


def test_run_folds_rejects_an_unknown_backend_and_a_scheduler_without_dask():
    with pytest.raises(ConfigError, match="backend"):
        run_folds(_score, {"a": 1}, ["a"], 1, backend="spark")
    with pytest.raises(ConfigError, match="scheduler"):
        run_folds(_score, {"a": 1}, ["a"], 1, scheduler="tcp://127.0.0.1:1")


def test_an_unreachable_dask_scheduler_is_one_clear_error():
    dask = pytest.importorskip("dask")
    pytest.importorskip("dask.distributed")
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        with pytest.raises(ConfigError, match="cannot reach the Dask scheduler 'tcp://127.0.0.1:1'"):
            run_folds(_score, {"a": 1}, ["a"], 1, backend="dask", scheduler="tcp://127.0.0.1:1")


def test_every_project_error_is_an_ornurse_error_and_a_value_error():
    for cls in (ConfigError, InputError):
        assert issubclass(cls, OrnurseError) and issubclass(cls, ValueError)


def test_progress_bars_are_silent_when_stderr_is_not_a_terminal(capsys):
    with progress_bar(total=3, desc="x") as bar:  # pytest captures stderr: not a terminal
        bar.update(3)
    assert bar.disable and capsys.readouterr().err == ""
