"""Rerun a sample of a finished sweep's chunks at the current code and compare their rows with the recorded ones.

A finished sweep (a ``results/`` folder, or any ``navgame bench --out DIR``) holds its config
(``config.json``) and every episode (``episodes.csv`` or ``episodes.csv.xz``; critical mode also
``critical.csv``). :func:`reproduce` rebuilds the sweep's chunks from that config
(:func:`navgame.bench.chunks.chunks_of`), reruns a sample of them and compares each rerun row with the row
of the same cell and episode, field by field. Since a world's outcome depends only on its seed and its
speed cap (never on its batch or worker), equal code and models give equal rows, so a difference is a change
in behaviour (or another machine's floating point).

==============  ===============================================================================================
verdict         meaning
==============  ===============================================================================================
``same``        every field of every row of the chunk equals the recorded one
``outcomes``    every outcome and step count equals the recorded one; a float field (time, clearance, phi)
                differs (:attr:`ChunkCheck.max_float_diff`: the largest relative difference)
``differs``     an outcome or a step count differs (:attr:`ChunkCheck.first`: the first such row, both ways)
``skipped``     the chunk names a model file or plug-in module that is not here (:attr:`ChunkCheck.reason`)
==============  ===============================================================================================

Used by ``navgame reproduce DIR`` (:mod:`navgame.cli.reproduce`).
"""

from __future__ import annotations

import json
import lzma
import math
import random
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from navgame.bench.chunks import Chunk, CritChunk, chunks_of, run_chunk, spec_digests
from navgame.bench.config import BenchConfig, parse_config
from navgame.bench.executors import make_executor
from navgame.bench.tables import CRITICAL_COLUMNS, EPISODE_COLUMNS, parse_rows
from navgame.provenance import code_digest

__all__ = ["VERDICTS", "ChunkCheck", "Reproduction", "load_run", "pick_chunks", "reproduce"]

VERDICTS = ("same", "outcomes", "differs", "skipped")

_EXACT = frozenset(
    {"controller", "adversary", "scenario", "speed_ratio", "episode", "seed", "outcome", "steps"}
)
_EXACT_CRIT = frozenset(CRITICAL_COLUMNS)  # statuses, brackets and evaluation counts decide the tables


@dataclass(frozen=True)
class ChunkCheck:
    """One rerun chunk against the recorded rows."""

    chunk: Chunk | CritChunk
    verdict: str
    rows: int = 0
    """Rows compared."""
    max_float_diff: float = 0.0
    """The largest relative difference of a float field (0 when every float is equal)."""
    first: tuple[list[str], list[str]] | None = None
    """``(recorded, rerun)`` of the first row whose outcome or steps differ (``differs`` only)."""
    reason: str = ""

    @property
    def cell(self) -> str:
        """The chunk's cell in words."""
        ch = self.chunk
        at = f"ratio {ch.speed_ratio:g}" if isinstance(ch, Chunk) else "critical"
        return f"{ch.controller} vs {ch.adversary} on {ch.scenario}, {at}, episodes {ch.start}-{ch.stop - 1}"


@dataclass
class Reproduction:
    """What :func:`reproduce` found."""

    directory: Path
    chunks_total: int
    recorded_code: str
    code: str
    recorded_fingerprint: str
    fingerprint: str
    checks: list[ChunkCheck] = field(default_factory=list)

    def count(self, verdict: str) -> int:
        """Chunks with this verdict."""
        return sum(1 for c in self.checks if c.verdict == verdict)

    @property
    def ok(self) -> bool:
        """Every chunk that ran gave the recorded outcomes, and at least one ran."""
        ran = [c for c in self.checks if c.verdict != "skipped"]
        return bool(ran) and all(c.verdict in ("same", "outcomes") for c in ran)


def _read_text(path: Path) -> str:
    if path.suffix == ".xz":
        with lzma.open(path, "rt", newline="") as f:
            return f.read()
    return path.read_text()


def load_run(directory: str | Path) -> tuple[BenchConfig, dict[str, str], dict[str, list[list[str]]]]:
    """A finished sweep's config, its ``config.json`` record (``fingerprint``, ``code``) and its rows by file
    (``episodes``, and ``critical`` in critical mode; no header). One-line errors for a folder that is not one."""
    d = Path(directory)
    if not d.is_dir():
        raise FileNotFoundError(f"{str(d)!r} is not a directory; give a finished sweep, e.g. results/quick")
    cfile = d / "config.json"
    try:
        record = json.loads(cfile.read_text())
        with warnings.catch_warnings():  # a record in an older key spelling: nothing for the user to rename
            warnings.simplefilter("ignore", FutureWarning)
            cfg = parse_config(record["config"], name=record["config"].get("name", d.name))
    except FileNotFoundError:
        raise FileNotFoundError(
            f"{str(cfile)!r} not found: {str(d)!r} is not a finished navgame bench run"
        ) from None
    except (json.JSONDecodeError, KeyError, TypeError, AttributeError) as e:
        raise ValueError(
            f"{str(cfile)!r} is not a navgame bench config record ({e}); rerun the sweep"
        ) from None
    rows: dict[str, list[list[str]]] = {}
    names = {"episodes": "episodes.csv"} | ({"critical": "critical.csv"} if cfg.mode == "critical" else {})
    for key, name in names.items():
        path = next((p for p in (d / name, d / f"{name}.xz") if p.exists()), None)
        if path is None:
            raise FileNotFoundError(
                f"{str(d / name)!r} (or .xz) not found: the sweep did not finish; run its navgame bench again"
            )
        try:
            rows[key] = parse_rows(_read_text(path))[1:]
        except (OSError, EOFError, lzma.LZMAError, UnicodeDecodeError) as e:
            raise ValueError(f"{str(path)!r} cannot be read ({e}); restore it from git") from None
    info = {"fingerprint": str(record.get("fingerprint", "")), "code": str(record.get("code", ""))}
    return cfg, info, rows


def pick_chunks(
    chunks: list[Chunk] | list[CritChunk], n: int | None, match: str | None = None, seed: int = 0
) -> list[Chunk | CritChunk]:
    """``n`` chunks drawn at random (``seed``) from those whose controller, adversary or scenario contains
    ``match`` (every one: ``n=None``), in canonical order."""
    pool = [
        c for c in chunks if match is None or any(match in s for s in (c.controller, c.adversary, c.scenario))
    ]
    if n is None or n >= len(pool):
        return list(pool)
    picked = sorted(random.Random(seed).sample(range(len(pool)), n))
    return [pool[i] for i in picked]


def _missing(ch: Chunk | CritChunk) -> str:
    """Why a chunk cannot run here ("": it can): a model file or plug-in module it names is absent."""
    gone = [k for s in (ch.controller, ch.adversary) for k, v in spec_digests(s).items() if v is None]
    return f"needs {', '.join(sorted(set(gone)))} (not here)" if gone else ""


def _rel_diff(a: str, b: str) -> float:
    try:
        x, y = float(a), float(b)
    except ValueError:
        return math.inf
    if x == y or (math.isnan(x) and math.isnan(y)):
        return 0.0
    if not (math.isfinite(x) and math.isfinite(y)):
        return math.inf
    return abs(x - y) / max(abs(x), abs(y), 1e-300)


def _compare(
    ch: Chunk | CritChunk,
    texts: tuple[str, ...],
    index: dict[str, dict[tuple[str, ...], list[str]]],
) -> ChunkCheck:
    """The verdict of one rerun chunk (its files' texts) against the recorded rows in ``index``."""
    kinds = ("critical", "episodes") if isinstance(ch, CritChunk) else ("episodes",)
    n, worst = 0, 0.0
    for kind, text in zip(kinds, texts):
        columns = CRITICAL_COLUMNS if kind == "critical" else EPISODE_COLUMNS
        exact = _EXACT_CRIT if kind == "critical" else _EXACT
        for row in parse_rows(text):
            old = index[kind].get(_row_key(kind, row))
            n += 1
            if old is None:
                return ChunkCheck(ch, "differs", n, worst, ([], row), "the recorded run has no such row")
            for col, a, b in zip(columns, old, row):
                if a == b:
                    continue
                if col in exact:
                    return ChunkCheck(ch, "differs", n, worst, (old, row))
                worst = max(worst, _rel_diff(a, b))
    return ChunkCheck(ch, "same" if worst == 0.0 else "outcomes", n, worst)


def _row_key(kind: str, row: list[str]) -> tuple[str, ...]:
    """A row's cell and episode: controller, adversary, scenario, (episodes: speed ratio,) episode."""
    return (*row[:4], row[4]) if kind == "episodes" else (*row[:3], row[3])


def reproduce(
    directory: str | Path,
    cells: int | None = 4,
    match: str | None = None,
    seed: int = 0,
    jobs: int | None = 1,
    backend: str = "local",
    on_check: Callable[[ChunkCheck], None] | None = None,
) -> Reproduction:
    """Rerun ``cells`` chunks of the finished sweep in ``directory`` (:func:`pick_chunks`; ``None``: all of
    them) here, ``jobs`` at a time, and compare their rows with the recorded ones (module docstring).
    ``on_check`` is called with each chunk's verdict as it arrives."""
    cfg, info, rows = load_run(directory)
    index = {kind: {_row_key(kind, r): r for r in rs} for kind, rs in rows.items()}
    every = chunks_of(cfg)
    picked = pick_chunks(every, cells, match, seed)
    if not picked:
        raise ValueError(
            f"no chunk of {str(directory)!r} matches {match!r}; give a part of a spec or scenario"
        )
    rep = Reproduction(
        Path(directory), len(every), info["code"], code_digest(), info["fingerprint"], cfg.fingerprint()
    )
    runnable = []
    for ch in picked:
        why = _missing(ch)
        if why:
            check = ChunkCheck(ch, "skipped", reason=why)
            rep.checks.append(check)
            if on_check:
                on_check(check)
        else:
            runnable.append(ch)

    def done(i: int, texts: tuple[str, ...]) -> None:
        check = _compare(runnable[i], texts, index)
        rep.checks.append(check)
        if on_check:
            on_check(check)

    if runnable:
        make_executor(backend, jobs).map(run_chunk, runnable, done)
    order = {id(c): i for i, c in enumerate(picked)}
    rep.checks.sort(key=lambda c: order[id(c.chunk)])
    return rep
