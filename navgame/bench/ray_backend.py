"""Ray backend: the same sweep (and training seeds) as tasks on a Ray cluster.

``navgame bench --backend ray [--address ADDR]`` runs every chunk of the sweep as one Ray task; the driver
writes each chunk file when its task returns, atomically, exactly as the local backend does, so

* the tables are the same, row for row, as the local backend's for the same config and seed (a chunk's rows
  depend only on its episodes' seeds);
* a killed worker loses no finished episode: finished chunks are on the driver's disk, and Ray retries the
  lost task (``max_retries``); a killed driver resumes like the local backend (finished chunks are skipped);
* worker nodes need navgame installed (the same version) but no shared file system.

Without ``--address`` a local Ray is started with ``--jobs`` CPUs (default: all cores). With an address
(``ray://HOST:10001`` or ``HOST:6379`` / ``auto`` for a node of the cluster) the cluster's CPUs are used.

Ray is an optional extra: ``pip install -c constraints.txt -e ".[ray]"``.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Sequence
from typing import Any

__all__ = ["require_ray", "init", "map_unordered"]

_KILL_ONCE_ENV = "NAVGAME_TEST_KILL_WORKER_ONCE"
"""Tests: path of a flag file; the first task that finds it missing creates it and kills its worker."""


def require_ray() -> Any:
    """Import ray or fail with the install command."""
    try:
        import ray  # an optional dependency (the ray extra): imported when the ray backend is used
    except ImportError as exc:
        raise ImportError(
            "the ray backend needs Ray: pip install -c constraints.txt -e '.[ray]' (or pip install 'ray[default]')"
        ) from exc
    return ray


def init(address: str | None, num_cpus: int | None) -> Any:
    """Connect to the cluster at ``address`` or start a local Ray with ``num_cpus`` CPUs; returns ``ray``."""
    ray = require_ray()
    if ray.is_initialized():
        return ray
    kw: dict[str, Any] = {"ignore_reinit_error": True, "log_to_driver": False, "include_dashboard": False}
    if address:
        kw["address"] = address
    else:
        kw["num_cpus"] = num_cpus or os.cpu_count() or 1
    env = {"OMP_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    if os.environ.get(_KILL_ONCE_ENV):
        env[_KILL_ONCE_ENV] = os.environ[_KILL_ONCE_ENV]
    kw["runtime_env"] = {"env_vars": env}
    ray.init(**kw)
    return ray


def _maybe_die() -> None:
    flag = os.environ.get(_KILL_ONCE_ENV)
    if flag and not os.path.exists(flag):
        with open(flag, "w") as fh:
            fh.write(str(os.getpid()))
        os._exit(1)  # the worker process dies mid-task, as a SIGKILLed or preempted worker would


def _call(fn: Callable[..., Any], args: tuple[Any, ...]) -> Any:
    _maybe_die()
    return fn(*args)


def map_unordered(
    fn: Callable[..., Any],
    items: Sequence[tuple[Any, ...]],
    *,
    address: str | None,
    num_cpus: int | None,
    on_result: Callable[[int, Any], None],
    max_in_flight: int | None = None,
    max_retries: int = 3,
) -> None:
    """Run ``fn(*items[i])`` as Ray tasks; ``on_result(i, result)`` on the driver as each finishes.

    At most ``max_in_flight`` tasks are queued at once (default twice the cluster's CPUs) so an interrupted
    driver leaves little work in flight. A task whose worker dies is retried ``max_retries`` times.
    """
    ray = init(address, num_cpus)
    remote = ray.remote(num_cpus=1, max_retries=max_retries, retry_exceptions=False)(_call)
    limit = max_in_flight or max(2, 2 * int(ray.cluster_resources().get("CPU", 1)))
    it: Iterable[tuple[int, tuple[Any, ...]]] = iter(enumerate(items))
    pending: dict[Any, int] = {}

    def fill() -> None:
        for i, args in it:
            pending[remote.remote(fn, args)] = i
            if len(pending) >= limit:
                return

    fill()
    try:
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                i = pending.pop(ref)
                on_result(i, ray.get(ref))
            fill()
    except BaseException:
        for ref in pending:
            ray.cancel(ref, force=True)
        raise
