"""The one leave-one-subject-out runner: folds in order, locally (joblib/loky) or on Dask.

Every evaluation of the project (turn-taking, next instrument, streaming, efficiency) holds out one
subject at a time through :func:`run_folds`. ``fn(data, held_out, config)`` trains on the other
subjects and scores the held-out one; :func:`split_subjects` is the split each fold uses.
Within a worker the numba kernels use one thread when several workers share the machine, so
folds-in-parallel does not oversubscribe the cores.
"""

from __future__ import annotations

import contextlib
import os
from typing import Any, Callable, Sequence

from ttsnet.checks import is_int
from ttsnet.errors import ConfigError, InputError
from ttsnet.progress import progress_bar

BACKENDS = ("loky", "dask")


def split_subjects(subjects: Sequence[str], held_out: str) -> tuple[list[str], list[str]]:
    """``(training subjects, [held_out])``; ``held_out`` must be one of ``subjects``."""
    subjects = list(subjects)
    if held_out not in subjects:
        raise InputError(f"held-out subject {held_out!r} is not in the corpus ({', '.join(subjects)})")
    if len(subjects) < 2:
        raise InputError(f"leave-one-subject-out needs at least 2 subjects, got {len(subjects)}")
    return [s for s in subjects if s != held_out], [held_out]


def resolve_jobs(n_jobs: int) -> int:
    """joblib's convention: ``n_jobs >= 1`` workers, ``-1`` one per core, ``-2`` all but one, ..."""
    if not is_int(n_jobs) or n_jobs == 0:
        raise ConfigError(f"n_jobs must be a non-zero integer (-1 = every core), got {n_jobs!r}")
    cores = os.cpu_count() or 1
    return n_jobs if n_jobs > 0 else max(1, cores + 1 + n_jobs)


def _call_single_threaded(fn: Callable, *args) -> Any:
    import numba

    numba.set_num_threads(1)
    return fn(*args)


@contextlib.contextmanager
def _dask_backend(scheduler: str | None):
    from dask.distributed import Client, LocalCluster

    import joblib

    if scheduler:
        try:
            client = Client(scheduler)
        except OSError as exc:  # distributed's connection timeout is an OSError
            raise ConfigError(f"cannot reach the Dask scheduler {scheduler!r}: {exc}") from None
        cluster = None
    else:
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1",
                               dashboard_address=None, processes=True)
        client = Client(cluster)
    try:
        with joblib.parallel_backend("dask"):
            yield
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def run_folds(fn: Callable, data, subjects: Sequence[str], config, *, n_jobs: int = 1,
              backend: str = "loky", scheduler: str | None = None, progress: bool = False,
              desc: str = "folds") -> list:
    """``[fn(data, s, config) for s in subjects]``, in order, possibly in parallel.

    ``n_jobs`` follows joblib (``-1`` = every core); ``backend="dask"`` sends the folds to a Dask
    cluster (``scheduler`` address, or a local 2-worker cluster).
    """
    from joblib import Parallel, delayed

    if backend not in BACKENDS:
        raise ConfigError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if scheduler and backend != "dask":
        raise ConfigError("a scheduler address needs backend 'dask'")
    jobs = resolve_jobs(n_jobs)
    with progress_bar(enabled=progress, total=len(subjects), desc=desc, unit="fold") as bar:
        if backend == "loky" and (jobs == 1 or len(subjects) == 1):
            from threadpoolctl import threadpool_limits

            results = []
            # the folds' linear algebra is small: BLAS threads cost more than they give (quick
            # evaluation 57.8 s with two, 53.4 s with one); joblib's workers are limited alike
            with threadpool_limits(1, user_api="blas"):
                for s in subjects:
                    results.append(fn(data, s, config))
                    bar.update()
            return results
        context = _dask_backend(scheduler) if backend == "dask" else contextlib.nullcontext()
        with context:
            parallel = Parallel(n_jobs=-1 if backend == "dask" else min(jobs, len(subjects)),
                                return_as="generator")
            results = []
            for result in parallel(delayed(_call_single_threaded)(fn, data, s, config)
                                   for s in subjects):
                results.append(result)
                bar.update()
    return results
