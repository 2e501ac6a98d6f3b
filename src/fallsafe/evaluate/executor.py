"""One executor for heavy evaluation: a local process pool by default, Ray when asked.

Jobs are picklable (function, argument) pairs; results come back in job order, so a
seeded computation gives the same answer with any number of workers.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import socket
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any, TypeVar

from fallsafe.cores import MAX_WORKERS, default_workers
from fallsafe.errors import FallsafeError

WATCH_SECONDS = 0.5  # how often a worker checks that its command still runs

T = TypeVar("T")
R = TypeVar("R")


class JobRunner:
    """One executor kept for several batches of jobs: a local process pool (started at the
    first batch that needs one) or a Ray cluster. Workers live until `close()`, so what a
    worker builds for one batch (an agent, a policy) serves the next.

    workers: local processes (None: every core; 1: in this process, no pool).
    ray_address: 'local' starts a private Ray cluster on this machine; 'auto' joins the
    cluster already running here (and fails if there is none); HOST:PORT joins that one.
    """

    def __init__(self, workers: int | None = None, ray_address: str | None = None):
        self.ray_address = ray_address
        self.workers = default_workers() if workers is None else workers
        if not ray_address and not 1 <= self.workers <= MAX_WORKERS:
            raise FallsafeError(f"workers {self.workers}: expected 1-{MAX_WORKERS}")
        self._pool: ProcessPoolExecutor | None = None

    def map(self, fn: Callable[[T], R], jobs: Sequence[T]) -> Iterator[R]:
        """Yield fn(job) for each job, in order, as each completes in order."""
        if self.ray_address:
            yield from _run_ray(fn, jobs, self.ray_address)
            return
        if self.workers == 1 or (len(jobs) <= 1 and self._pool is None):
            for job in jobs:
                yield fn(job)
            return
        if self._pool is None:
            self._pool = ProcessPoolExecutor(
                self.workers,
                mp_context=_context(),
                initializer=_worker_start,
                initargs=(os.getpid(),),
            )
        # Futures of our own rather than Executor.map, whose cleanup cancels the pending
        # ones: the pool's thread then fails to mark them broken once the workers are
        # terminated, and prints an InvalidStateError after the command's one line.
        try:
            futures = [self._pool.submit(fn, job) for job in jobs]
            for future in futures:
                yield future.result()
        except GeneratorExit:
            # The caller stopped reading: no new job starts; the running ones finish.
            self.close(cancel=True)
            raise
        except BaseException:
            # Ctrl-C or an error: stop the workers now rather than after their running jobs.
            self.close(terminate=True)
            raise

    def close(self, cancel: bool = False, terminate: bool = False) -> None:
        pool, self._pool = self._pool, None
        if pool is None:
            return
        if terminate:
            for process in list(getattr(pool, "_processes", {}).values()):
                process.terminate()
        pool.shutdown(wait=True, cancel_futures=cancel or terminate)

    def __enter__(self) -> JobRunner:
        return self

    def __exit__(self, kind, value, traceback) -> None:
        self.close(terminate=kind is not None)


def run_jobs(
    fn: Callable[[T], R],
    jobs: Sequence[T],
    workers: int | None = None,
    ray_address: str | None = None,
) -> Iterator[R]:
    """Yield fn(job) for each job, in order, as each completes in order, on a `JobRunner`
    of its own (see there for `workers` and `ray_address`)."""
    runner = JobRunner(workers, ray_address)
    try:
        yield from runner.map(fn, jobs)
    finally:
        runner.close()


def _worker_start(command: int) -> None:
    """Workers leave Ctrl-C to the parent, which ends them (no traceback from each), and
    end once the command that started their pool is gone, so that a killed command
    leaves no worker running (and writing) its jobs. Each runs PyTorch on one thread:
    the workers already fill the cores, and the small networks of a trial gain nothing
    from more while competing threads slow each operation down."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(1)
    else:
        os.environ["OMP_NUM_THREADS"] = "1"  # read when a trial first imports torch
    threading.Thread(target=_end_with, args=(command,), daemon=True).start()


def _end_with(command: int) -> None:
    while True:
        time.sleep(WATCH_SECONDS)
        try:
            os.kill(command, 0)
        except ProcessLookupError:
            os._exit(1)
        except PermissionError:  # alive, and another user's: never ours to watch
            return


def _context():
    """fork while this process has one thread and no torch: a worker starts in milliseconds.
    Otherwise forkserver: workers fork from a clean server that has imported fallsafe once,
    since a fork after torch or a thread pool has run can deadlock. spawn where neither
    exists."""
    methods = mp.get_all_start_methods()
    if "fork" in methods and threading.active_count() == 1 and "torch" not in sys.modules:
        return mp.get_context("fork")
    if "forkserver" not in methods:
        return mp.get_context("spawn")
    context = mp.get_context("forkserver")
    context.set_forkserver_preload(["fallsafe", "fallsafe.evaluate.region"])
    return context


def check_ray_address(address: str, timeout: float = 3.0) -> None:
    """Refuse, in one line and within `timeout` seconds, a Ray address that nothing answers
    at (Ray itself retries for minutes and logs each try), or Ray not installed. 'auto' is
    Ray's to resolve."""
    import importlib.util

    if importlib.util.find_spec("ray") is None:
        raise FallsafeError(
            f"--ray {address}: Ray is not installed; install the cluster extra: "
            "pip install 'fallsafe[cluster]'"
        )
    if address in ("auto", "local"):
        return
    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not sep or not port.isdigit() or not host:
        raise FallsafeError(f"--ray '{address}': expected 'local', 'auto' or HOST:PORT")
    try:
        socket.create_connection((host, int(port)), timeout=timeout).close()
    except OSError as err:
        raise FallsafeError(
            f"no Ray cluster answers at '{address}' ({err.strerror or err})"
        ) from None


def _run_ray(fn: Callable[[Any], Any], jobs: Sequence[Any], address: str) -> Iterator[Any]:
    import ray

    check_ray_address(address)

    if not ray.is_initialized():
        try:
            ray.init(address=address, log_to_driver=False, include_dashboard=False)
        except ConnectionError:
            where = "running on this machine" if address == "auto" else f"at '{address}'"
            hint = " (--ray local starts one)" if address == "auto" else ""
            raise FallsafeError(f"no Ray cluster {where}{hint}") from None
        cpus = int(ray.cluster_resources().get("CPU", 0))
        kind = "a private local cluster" if address == "local" else "the cluster"
        gcs = ray.get_runtime_context().gcs_address
        print(f"ray: {kind} at {gcs}, {cpus} CPUs", file=sys.stderr)
    remote = ray.remote(fn)
    refs = [remote.remote(job) for job in jobs]
    for ref in refs:
        yield ray.get(ref)
