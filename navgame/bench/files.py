"""The files of a benchmark output DIR: atomic writes, and reading its CSVs and ``meta.json`` back."""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path
from typing import Any

__all__ = ["check_writable", "atomic_write", "read_csv", "read_meta", "read_tables"]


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
