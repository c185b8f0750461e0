"""Where the sweep's chunks run: this process, a pool of local processes, or Ray tasks, behind one interface.

An :class:`Executor` maps a function over work items and hands each result to ``on_result(i, result)`` in
the calling process as it arrives (in any order). The sweep's driver writes every chunk file from there, so
the backends produce the same files; the function must be importable by name (a module-level function) for
worker processes and Ray tasks.

===========  ==================================================================================================
backend      how
===========  ==================================================================================================
``local``    ``jobs=1``: every item in this process. ``jobs>1``: the first item here (a cold numba cache is
             compiled once, not once per worker), the rest in ``jobs`` spawned processes, one numba thread each
``ray``      one Ray task per item on the cluster at ``address`` or a local Ray (:mod:`navgame.bench.ray_backend`;
             Ray is the optional extra ``pip install -e '.[ray]'``)
===========  ==================================================================================================
"""

from __future__ import annotations

import multiprocessing as mp
import os
import threading
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any

import numba

from navgame.bench import ray_backend

__all__ = ["BACKENDS", "Work", "OnResult", "Executor", "LocalExecutor", "RayExecutor", "make_executor"]

BACKENDS = ("local", "ray")

Work = Callable[[Any], Any]
"""The function an executor maps: a module-level function of one item (picklable by name)."""
OnResult = Callable[[int, Any], None]
"""``on_result(i, result)``: called in the calling process with the index of the item and its result."""


class Executor(ABC):
    """Runs ``fn(item)`` for every item and reports each result in the calling process."""

    jobs: int
    """Parallel workers at most (fewer when there are fewer items)."""

    @property
    @abstractmethod
    def label(self) -> str:
        """The backend in words, for ``meta.json``: ``local``, ``ray (ADDRESS)``."""

    @abstractmethod
    def map(self, fn: Work, items: Sequence[Any], on_result: OnResult) -> None:
        """Call ``on_result(i, fn(items[i]))`` here for every ``i``, in completion order.

        An exception from ``fn`` or ``on_result`` (or Ctrl-C) stops the work: what is queued is cancelled and
        the exception propagates; results already handed to ``on_result`` stay handled.
        """


def _init_worker(driver: int) -> None:
    """One numba thread per worker process (the parallelism is across processes), and a watchdog: a worker
    whose driver died (killed, even by SIGKILL) exits instead of lingering with its memory."""
    os.environ["OMP_NUM_THREADS"] = "1"
    os.environ["MKL_NUM_THREADS"] = "1"
    numba.set_num_threads(1)

    def watch() -> None:
        while os.getppid() == driver:  # re-parented (even before this ran): the driver is gone
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, name="navgame-orphan-watchdog", daemon=True).start()


class LocalExecutor(Executor):
    """This process (``jobs=1``), or the first item here and the rest in ``jobs`` spawned processes."""

    def __init__(self, jobs: int) -> None:
        if jobs < 1:
            raise ValueError(f"jobs must be >= 1, got {jobs}")
        self.jobs = int(jobs)

    @property
    def label(self) -> str:
        """``local``."""
        return "local"

    def map(self, fn: Work, items: Sequence[Any], on_result: OnResult) -> None:
        """See :meth:`Executor.map`."""
        workers = min(self.jobs, len(items))
        here = len(items) if workers <= 1 else 1
        threads = numba.get_num_threads()
        numba.set_num_threads(1)
        try:
            for i in range(here):
                on_result(i, fn(items[i]))
        finally:
            numba.set_num_threads(threads)
        if here < len(items):
            self._pool_map(fn, items, here, workers, on_result)

    @staticmethod
    def _pool_map(fn: Work, items: Sequence[Any], first: int, workers: int, on_result: OnResult) -> None:
        ctx = mp.get_context("spawn")
        with ProcessPoolExecutor(
            max_workers=workers, mp_context=ctx, initializer=_init_worker, initargs=(os.getpid(),)
        ) as pool:
            pending: dict[Future[Any], int] = {}
            it = iter(range(first, len(items)))

            def fill() -> None:  # keep the queue short so an interrupt leaves little in flight
                for i in it:
                    pending[pool.submit(fn, items[i])] = i
                    if len(pending) >= 2 * workers:
                        return

            try:
                fill()
                while pending:
                    finished, _ = wait(pending, return_when=FIRST_COMPLETED)
                    for fut in finished:
                        on_result(pending.pop(fut), fut.result())
                    fill()
            except BaseException:
                pool.shutdown(wait=False, cancel_futures=True)
                raise


class RayExecutor(Executor):
    """One Ray task per item (:func:`navgame.bench.ray_backend.map_unordered`)."""

    def __init__(self, address: str | None = None, num_cpus: int | None = None) -> None:
        ray_backend.require_ray()  # fail before any work
        self.address = address
        self.num_cpus = num_cpus
        self.jobs = int(num_cpus or os.cpu_count() or 1)

    @property
    def label(self) -> str:
        """``ray (ADDRESS)`` or ``ray (local)``."""
        return f"ray ({self.address or 'local'})"

    def map(self, fn: Work, items: Sequence[Any], on_result: OnResult) -> None:
        """See :meth:`Executor.map`."""
        args = [(item,) for item in items]
        ray_backend.map_unordered(fn, args, address=self.address, num_cpus=self.num_cpus, on_result=on_result)


def make_executor(backend: str = "local", jobs: int | None = None, address: str | None = None) -> Executor:
    """The executor of ``backend`` (``"local"`` or ``"ray"``) with ``jobs`` workers (default: all cores; for
    Ray, the CPUs of a local Ray) on the Ray cluster at ``address`` (default: a local Ray)."""
    if backend not in BACKENDS:
        raise ValueError(f"backend must be 'local' or 'ray', got {backend!r}")
    if backend == "ray":
        return RayExecutor(address, jobs)
    return LocalExecutor(int(jobs if jobs is not None else (os.cpu_count() or 1)))
