"""The files of a benchmark output DIR: atomic writes, reading its CSVs and ``meta.json`` back, and the lock
that keeps two sweeps out of one DIR."""

from __future__ import annotations

import contextlib
import csv
import json
import os
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

try:
    import fcntl
except ImportError:  # not POSIX (Windows): no lock, as before
    fcntl = None  # type: ignore[assignment]

__all__ = [
    "LOCK_FILE",
    "DirectoryInUseError",
    "lock_dir",
    "check_writable",
    "atomic_write",
    "read_csv",
    "read_meta",
    "read_tables",
]

LOCK_FILE = ".navgame.lock"
"""The lock file of an output DIR (holds the pid of the process that has it)."""


class DirectoryInUseError(ValueError):
    """Another process holds an output DIR's lock (a ``ValueError``: the CLI says it in one line)."""


_HELD: dict[str, tuple[IO[str], int]] = {}  # DIR -> (open lock file, depth): re-entrant in one process


@contextlib.contextmanager
def lock_dir(out: Path, what: str = "navgame bench") -> Iterator[None]:
    """Hold an exclusive lock on the output DIR ``out`` (created if missing) for the ``with`` block.

    ``fcntl.flock`` on ``out/.navgame.lock``: the kernel releases it when the holder exits, however it ends
    (a killed process leaves no stale lock, only the file, which the next run takes over). A second process
    gets a :class:`DirectoryInUseError` at once naming the DIR, the holder's pid and the fix; the same
    process may nest ``lock_dir`` on one DIR (``navgame bench`` holds it over the sweep and the plots)."""
    if fcntl is None:
        yield
        return
    out = Path(out)
    key = str(out.resolve())
    if key in _HELD:
        f, depth = _HELD[key]
        _HELD[key] = (f, depth + 1)
    else:
        out.mkdir(parents=True, exist_ok=True)
        f = open(out / LOCK_FILE, "a+")  # noqa: SIM115 - held open for the lock's lifetime
        try:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            f.seek(0)
            pid = f.read().strip() or "unknown"
            f.close()
            raise DirectoryInUseError(
                f"{str(out)!r} is in use by another {what} (pid {pid}); wait for it to finish (or stop it), "
                "or choose another --out"
            ) from None
        f.seek(0)
        f.truncate()
        f.write(f"{os.getpid()}\n")
        f.flush()
        _HELD[key] = (f, 1)
    try:
        yield
    finally:
        f, depth = _HELD[key]
        if depth > 1:
            _HELD[key] = (f, depth - 1)
        else:
            del _HELD[key]
            fcntl.flock(f.fileno(), fcntl.LOCK_UN)
            f.close()


def atomic_write(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename: a reader (or a resumed sweep) sees
    the old file or the whole new one, never a part, even if this process is killed mid-write."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w", newline="") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def read_csv(path: Path) -> list[dict[str, str]]:
    """Rows of a benchmark CSV file as dicts (a clear error if it is missing)."""
    if not path.is_file():
        raise FileNotFoundError(
            f"{str(path)!r} not found: is {str(path.parent)!r} a `navgame bench` output DIR?"
        )
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def read_meta(out: Path) -> dict[str, Any]:
    """``out/meta.json`` as a dict; ``{}`` if it is missing or unreadable (the tables alone still plot)."""
    path = out / "meta.json"
    if not path.is_file():
        return {}
    try:
        meta = json.loads(path.read_text())
    except json.JSONDecodeError:
        return {}
    return meta if isinstance(meta, dict) else {}


def read_tables(out: Path) -> tuple[list[dict[str, str]], list[dict[str, str]], dict[str, Any]]:
    """``summary.csv`` and ``thresholds.csv`` rows and ``meta.json`` of an output DIR (clear errors if it is
    not one: ``FileNotFoundError``, or ``ValueError`` for an empty summary)."""
    if not out.is_dir():
        raise FileNotFoundError(f"{str(out)!r} is not a directory; pass a `navgame bench` output DIR")
    summary = read_csv(out / "summary.csv")
    thresholds = read_csv(out / "thresholds.csv")
    if not summary:
        raise ValueError(f"{str(out / 'summary.csv')!r} has no rows")
    return summary, thresholds, read_meta(out)


def check_writable(directory: Path) -> None:
    """An ``OSError`` naming ``directory`` now if results could not be written there (nothing is left behind:
    directories this check creates are removed again)."""
    missing = []
    d = directory
    while not d.exists() and d != d.parent:
        missing.append(d)
        d = d.parent
    if d.exists() and not d.is_dir():
        raise NotADirectoryError(20, "not a directory", str(d))
    try:
        directory.mkdir(parents=True, exist_ok=True)
        probe = directory / f".navgame-write-test-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    finally:
        for m in missing:
            try:
                m.rmdir()
            except OSError:
                pass
