"""Provenance of results: package versions, the git commit, and digests of the source that decides an episode.

Written once and used by the benchmark's ``meta.json``, the training runs' ``config.json``, the shipped models'
``.json`` files and numba's cache directory. Standard library only (imported before numba by ``navgame``).
"""

from __future__ import annotations

import hashlib
import importlib.metadata as md
import os
import platform
import subprocess
from pathlib import Path

__all__ = [
    "BENCHMARK_VERSION",
    "versions",
    "git_commit",
    "git_changes",
    "code_digest",
    "numba_cache_dir",
    "EPISODE_SOURCES",
]

BENCHMARK_VERSION = "navgame-bench-0.2"
"""The version of the benchmark's definition (scenarios, start distributions, horizons, suites); results of
different benchmark versions are not comparable. Recorded in ``meta.json``, ``report.md`` and model files."""

_HERE = Path(__file__).resolve().parent

EPISODE_SOURCES = ("core", "sim", "policies", "game", "registry.py")
"""The parts of the package (folders or files under ``navgame/``) whose source decides an episode."""

_PACKAGES = (
    "navgame",
    "numpy",
    "numba",
    "scipy",
    "gymnasium",
    "pettingzoo",
    "stable-baselines3",
    "torch",
    "supersuit",
)


def _git(cwd: Path, *args: str) -> str | None:
    """``git ARGS`` run in ``cwd``: its stdout, or None outside a git checkout (or without git)."""
    try:
        out = subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, timeout=5)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout if out.returncode == 0 else None


def git_commit() -> str | None:
    """The checkout's commit, or None outside a git checkout."""
    return (_git(_HERE, "rev-parse", "HEAD") or "").strip() or None


def git_changes(
    exclude: str | os.PathLike[str] | None = None, package: str | os.PathLike[str] | None = None
) -> list[str] | None:
    """The checkout's uncommitted changes to tracked files (``git status --porcelain`` lines, paths relative to
    the checkout's top: empty when the run is exactly its commit), those under the directory ``exclude`` (a
    run's own output) left out; None outside a git checkout. ``package``: a folder of the checkout (default
    navgame's)."""
    here = Path(package) if package is not None else _HERE
    status = _git(here, "status", "--porcelain", "--untracked-files=no")
    top = _git(here, "rev-parse", "--show-toplevel")
    if status is None or top is None:
        return None
    skip = ""
    if exclude is not None:
        try:
            skip = Path(exclude).resolve().relative_to(Path(top.strip()).resolve()).as_posix() + "/"
        except ValueError:  # outside the checkout
            skip = ""
    return [ln for ln in status.splitlines() if not (skip and ln[3:].startswith(skip))]


def versions() -> dict[str, str]:
    """Python, platform, the versions of navgame and the packages it runs on, and the git commit."""
    out = {"python": platform.python_version(), "platform": platform.platform()}
    for pkg in _PACKAGES:
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            out[pkg] = "not installed"
    commit = git_commit()
    if commit:
        out["git_commit"] = commit
    return out


def _sources(parts: tuple[str, ...]) -> list[Path]:
    files: list[Path] = []
    for part in parts:
        p = _HERE / part
        files.extend(sorted(p.rglob("*.py")) if p.is_dir() else [p])
    return files


def code_digest() -> str:
    """Hash of the source that decides an episode (:data:`EPISODE_SOURCES`): a resumed sweep whose digest
    differs reuses chunks computed by other code."""
    h = hashlib.sha256()
    for f in _sources(EPISODE_SOURCES):
        h.update(f.relative_to(_HERE).as_posix().encode() + b"\0" + (f.read_bytes() if f.is_file() else b""))
    return h.hexdigest()[:16]


def numba_cache_dir() -> str:
    """numba's cache directory for this source: keyed by a digest of every module that mentions numba.

    numba invalidates a cached kernel only when *its own* file changes, but the simulator's kernel inlines
    the navigation function from another module: after an edit there alone it would keep running the old
    code. A directory per source digest rules that out.
    """
    h = hashlib.sha256()
    for f in sorted(_HERE.rglob("*.py")):
        text = f.read_bytes()
        if b"numba" in text:
            h.update(f.relative_to(_HERE).as_posix().encode() + b"\0" + text)
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "navgame" / "numba"
    return str(base / h.hexdigest()[:16])
