"""Executors: who runs the episode configs. Each takes the configs and a callback that receives every result line
as soon as it arrives (in completion order, not grid order).

- ``process`` (default): a local pool of ``workers`` spawned processes (``concurrent.futures``), one episode per
  task; each worker imports smgym once and builds a fresh environment per episode.
- ``ray``: the same function as Ray tasks (``pip install 'smgym[cluster]'``), one CPU each, on a local Ray with
  ``workers`` CPUs or on the cluster at ``address`` (all its CPUs; every node needs smgym installed and the trained
  policies' folders at the same path).
- ``serial``: in this process, one after another (for debugging and profiling).
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

from .episode import run_episode

EXECUTORS = ("process", "ray", "serial")
#: one thread per worker for the numeric libraries: the workers are the parallelism
_THREADS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")


def default_workers() -> int:
    """The CPUs this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover (not Linux)
        return os.cpu_count() or 1


def execute(configs: list[dict], on_result: Callable[[dict], None], *, executor: str = "process",
            workers: int | None = None, address: str | None = None, before: Callable[[], None] | None = None) -> None:
    """Run every config through ``run_episode`` and pass each result line to ``on_result``. ``before`` (the spec's
    check) runs in this process once the process pool's workers are starting, so that their start-up overlaps it;
    if it raises, no episode runs."""
    if executor not in EXECUTORS:
        raise ValueError(f"unknown executor {executor!r}; valid executors are {list(EXECUTORS)}")
    workers = default_workers() if workers is None else int(workers)
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if address is not None and executor != "ray":
        raise ValueError(f"--address is for the ray executor, not {executor!r}")
    before = before or (lambda: None)
    if not configs:
        before()
    elif executor == "serial":
        before()
        for cfg in configs:
            on_result(run_episode(cfg))
    elif executor == "process":
        _process(configs, on_result, workers, before)
    else:
        before()
        _ray(configs, on_result, workers, address)


def _warm() -> None:
    """A worker's start-up: the imports every episode needs (run while the parent checks the spec)."""
    import gymnasium  # noqa: F401

    import smgym.sources  # noqa: F401
    import smgym.wrappers  # noqa: F401


@contextlib.contextmanager
def _environment(values: dict[str, str]):
    """``os.environ`` with ``values`` set (where unset) inside the block, as it was after it: what processes started
    inside inherit, without changing this process's settings (numba refuses a new thread count once running)."""
    added = {k: v for k, v in values.items() if k not in os.environ}
    os.environ.update(added)
    try:
        yield
    finally:
        for k in added:
            os.environ.pop(k, None)


def _process(configs: list[dict], on_result, workers: int, before: Callable[[], None]) -> None:
    ctx = multiprocessing.get_context("spawn")  # no forked PyBullet, numba or torch state
    n = min(workers, len(configs))
    with ProcessPoolExecutor(max_workers=n, mp_context=ctx) as pool:
        with _environment({var: "1" for var in _THREADS}):  # one thread per worker (torch: policies.load sets it)
            for _ in range(n):  # each submit starts a worker while none is idle
                pool.submit(_warm)
        pending: set = set()
        try:
            before()
            pending = {pool.submit(run_episode, cfg) for cfg in configs}
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    on_result(fut.result())
        except BaseException:  # a failed check, Ctrl-C: drop the queued episodes; the finished ones are written
            for fut in pending:
                fut.cancel()
            raise


def _ray(configs: list[dict], on_result, workers: int, address: str | None) -> None:
    try:
        import ray
    except ImportError:
        raise ValueError("the ray executor needs Ray: pip install 'smgym[cluster]'") from None
    started = not ray.is_initialized()
    if started:
        single = {"env_vars": {var: "1" for var in _THREADS}}  # one thread per task: the tasks are the parallelism
        if address is None:
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False, runtime_env=single)
        else:  # the cluster's CPUs, one episode per CPU (workers does not apply)
            ray.init(address=address, log_to_driver=False, runtime_env=single)
    try:
        task = ray.remote(num_cpus=1)(run_episode)
        pending = [task.remote(cfg) for cfg in configs]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for line in ray.get(done):
                on_result(line)
    finally:
        if started:
            ray.shutdown()

