"""navgame bench / plot: files and columns, determinism, resumability (interrupt and SIGKILL), bad configs,
the packaged suites."""

from __future__ import annotations

import copy
import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from navgame.bench import sweep as bench
from navgame.bench.config import (
    SEED_STRIDE,
    BenchConfig,
    load_config,
    load_suite,
    parse_config,
    suite_names,
    validate,
)
from navgame.bench.sweep import run_sweep
from navgame.bench.tables import EPISODE_COLUMNS, SUMMARY_COLUMNS, THRESHOLD_COLUMNS
from navgame.cli import main as cli_main
from navgame.cli.bench import config_from_args
from navgame.cli.plot import render

REPO = Path(__file__).resolve().parents[1]

TINY: dict[str, Any] = {
    "name": "tiny",
    "controllers": ["navfn:k=10"],
    "adversaries": ["swarm:nu1=3,nu2=5", "blocker"],
    "scenarios": ["fig4"],
    "speed_ratios": [1.0, 3.0],
    "episodes": 8,
    "seed": 3,
    "chunk_size": 4,
    "bootstrap": 50,
    "overrides": {"horizon": 60},
}
TINY_TOML = """
name = "tiny"
controllers = ["navfn:k=10"]
adversaries = ["swarm:nu1=3,nu2=5", "blocker"]
scenarios = ["fig4"]
speed_ratios = [1.0, 3.0]
episodes = 8
seed = 3
chunk_size = 4
bootstrap = 50
[overrides]
horizon = 60
"""


def _cfg(**changes: Any) -> BenchConfig:
    raw = copy.deepcopy(TINY)
    raw.update(changes)
    return parse_config(raw)


def _tables(d: Path) -> dict[str, bytes]:
    return {n: (d / n).read_bytes() for n in ("episodes.csv", "summary.csv", "thresholds.csv")}


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An uninterrupted tiny sweep (jobs=1), with plots and report (as `navgame bench` draws them)."""
    d = tmp_path_factory.mktemp("ref")
    run_sweep(_cfg(), d, jobs=1, progress=False)
    render(d)
    return d


def test_tiny_sweep_writes_every_file_with_documented_columns(reference: Path) -> None:
    tables = ("episodes.csv", "summary.csv", "thresholds.csv")
    for name in (
        *tables,
        "capture_vs_ratio.png",
        "collision_vs_ratio.png",
        "report.md",
        "meta.json",
        "config.json",
    ):
        assert (reference / name).is_file(), name
    doc = bench.__doc__ or ""
    with open(reference / "episodes.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == EPISODE_COLUMNS
    assert all(c in doc for c in EPISODE_COLUMNS + SUMMARY_COLUMNS + THRESHOLD_COLUMNS)
    assert len(rows) == 1 * 2 * 1 * 2 * 8
    for r in rows:
        assert r["outcome"] in ("capture", "collision", "timeout")
        assert math.isnan(float(r["time_to_capture"])) == (r["outcome"] != "capture")
        assert int(r["seed"]) == 3 * SEED_STRIDE + int(r["episode"])
        assert 1 <= int(r["steps"]) <= 60
    # every cell has episodes 0..7 once
    cells: dict[tuple[str, ...], list[int]] = {}
    for r in rows:
        cells.setdefault((r["controller"], r["adversary"], r["scenario"], r["speed_ratio"]), []).append(
            int(r["episode"])
        )
    assert all(sorted(v) == list(range(8)) for v in cells.values()) and len(cells) == 4
    with open(reference / "summary.csv", newline="") as f:
        summ = list(csv.DictReader(f))
    assert list(summ[0]) == SUMMARY_COLUMNS and len(summ) == 4
    for s in summ:
        assert int(s["captures"]) + int(s["collisions"]) + int(s["timeouts"]) == int(s["episodes"]) == 8
        assert float(s["capture_lo"]) <= float(s["capture_rate"]) <= float(s["capture_hi"])
    with open(reference / "thresholds.csv", newline="") as f:
        th = list(csv.DictReader(f))
    assert list(th[0]) == THRESHOLD_COLUMNS and len(th) == 2
    assert all(t["status"] in ("crossed", "always captures", "never captures") for t in th)
    meta = json.loads((reference / "meta.json").read_text())
    assert {"navgame", "numpy", "numba", "python"} <= set(meta["versions"])
    assert meta["episodes_total"] == 32 and meta["episodes_per_s"] > 0 and meta["config"]["episodes"] == 8
    report = (reference / "report.md").read_text()
    assert (
        "capture_vs_ratio.png" in report and "collision_vs_ratio.png" in report and "| scenario |" in report
    )


def test_deterministic_regardless_of_jobs_and_chunking(reference: Path, tmp_path: Path) -> None:
    run_sweep(_cfg(), tmp_path / "j2", jobs=2, progress=False)
    assert _tables(tmp_path / "j2") == _tables(reference)
    run_sweep(_cfg(chunk_size=3), tmp_path / "c3", jobs=1, progress=False)
    assert (tmp_path / "c3" / "episodes.csv").read_bytes() == (reference / "episodes.csv").read_bytes()


def test_resume_after_interrupt_loses_and_duplicates_nothing(reference: Path, tmp_path: Path) -> None:
    d = tmp_path / "int"

    class Stop(Exception):
        pass

    def hook(n: int) -> None:
        if n == 3:
            raise Stop

    with pytest.raises(Stop):
        run_sweep(_cfg(), d, jobs=1, progress=False, after_chunk=hook)
    assert len(list((d / "chunks").glob("*.csv"))) == 3 and not (d / "episodes.csv").exists()
    meta = run_sweep(_cfg(), d, jobs=1, progress=False)
    assert meta["invocations"][-1]["episodes_run"] == 32 - 3 * 4  # finished chunks are not recomputed
    assert _tables(d) == _tables(reference)
    meta = run_sweep(_cfg(), d, jobs=1, progress=False)  # complete: nothing left to run
    assert meta["invocations"][-1]["episodes_run"] == 0 and _tables(d) == _tables(reference)


def test_sigkill_mid_sweep_then_rerun(tmp_path: Path) -> None:
    cfg_file = tmp_path / "tiny.toml"
    cfg_file.write_text(TINY_TOML.replace("chunk_size = 4", "chunk_size = 1"))
    out = tmp_path / "killed"
    args = ["--config", str(cfg_file), "--out", str(out), "--jobs", "1", "--no-progress"]
    cmd = [sys.executable, "-m", "navgame.cli", "bench", *args]
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 60
    while time.time() < deadline and proc.poll() is None:
        if len(list(out.glob("chunks/*.csv"))) >= 4:
            break
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    n_before = len(list((out / "chunks").glob("*.csv")))
    assert 0 < n_before < 32, n_before  # killed mid-way
    assert subprocess.run(cmd, env=env, capture_output=True).returncode == 0
    ref = tmp_path / "ref1"
    run_sweep(_cfg(chunk_size=1), ref, jobs=1, progress=False)
    assert _tables(out) == _tables(ref)
    meta = json.loads((out / "meta.json").read_text())
    assert meta["invocations"][-1]["episodes_run"] == 32 - n_before
    assert not list(out.glob("chunks/.*.tmp"))  # a temp file left by the killed writer is cleaned up


def test_changed_config_in_same_dir_is_an_error(reference: Path, tmp_path: Path) -> None:
    d = tmp_path / "d"
    run_sweep(_cfg(), d, jobs=1, progress=False)
    with pytest.raises(ValueError, match="--force"):
        run_sweep(_cfg(episodes=6), d, jobs=1, progress=False)
    run_sweep(_cfg(episodes=6), d, jobs=1, progress=False, force=True)
    with open(d / "episodes.csv") as f:
        assert sum(1 for _ in f) == 1 + 4 * 6


@pytest.mark.parametrize(
    "change, message",
    [
        ({"adversaries": ["swarm", "no_such_adversary"]}, "no_such_adversary"),
        ({"controllers": ["navfn:k=0.5"]}, "navfn:k=0.5"),
        ({"controllers": ["telepathy"]}, "telepathy"),
        ({"scenarios": ["fig99"]}, "fig99"),
        ({"speed_ratios": [1.0, 0.0]}, "positive"),
        ({"speed_ratios": [-1.0]}, "positive"),
        ({"speed_ratios": []}, "empty"),
        ({"adversaries": []}, "empty"),
        ({"episodes": 0}, "episodes"),
        ({"colour": "blue"}, "unknown key"),
        ({"overrides": {"horizonn": 5}}, "horizonn"),
        ({"overrides": {"speed_ratio": 2.0}}, "grid axes"),
        ({"overrides": {"fig3": {"horizon": 5}}}, "fig3"),
        ({"episodes": "8"}, "episodes"),
    ],
)
def test_bad_config_fails_before_any_work(change: dict[str, Any], message: str, tmp_path: Path) -> None:
    raw = copy.deepcopy(TINY)
    raw.update(change)
    with pytest.raises(ValueError, match=message):
        run_sweep(parse_config(raw), tmp_path / "never", jobs=1, progress=False)
    assert not (tmp_path / "never").exists()


def test_malformed_toml_and_cli_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text('controllers = ["navfn"\nepisodes = 3\n')
    with pytest.raises(ValueError, match="not valid TOML"):
        load_config(bad)
    assert cli_main(["bench", "--config", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "not valid TOML" in capsys.readouterr().err
    assert cli_main(["bench", "--config", str(tmp_path / "missing.toml")]) == 2


def test_cli_bench_then_plot_regenerates_pngs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg_file = tmp_path / "tiny.toml"
    cfg_file.write_text(TINY_TOML)
    out = tmp_path / "cli"
    assert (
        cli_main(["bench", "--config", str(cfg_file), "--out", str(out), "--jobs", "1", "--no-progress"]) == 0
    )
    assert "capture-failure threshold" in capsys.readouterr().out
    for name in ("capture_vs_ratio.png", "collision_vs_ratio.png", "report.md", "meta.json"):
        (out / name).unlink()
    assert cli_main(["plot", str(out)]) == 0
    for name in ("capture_vs_ratio.png", "collision_vs_ratio.png", "report.md"):
        assert (out / name).stat().st_size > 0
    assert (out / "capture_vs_ratio.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert cli_main(["plot", str(tmp_path / "nothing")]) == 2


def test_seed_option_changes_starts(tmp_path: Path) -> None:
    import argparse

    ns = argparse.Namespace(config=None, quick=True, seed=7)
    cfg = config_from_args(ns)
    assert cfg.seed == 7 and cfg.fingerprint() != load_suite("quick").fingerprint()


def test_shipped_toml_copies_match_the_packaged_defaults() -> None:
    assert load_config(REPO / "benchmarks" / "default.toml") == load_suite("default")
    assert load_config(REPO / "benchmarks" / "quick.toml") == load_suite("quick")
    full = load_suite("default")
    assert len(full.adversaries) >= 5 and len(full.speed_ratios) >= 10 and full.episodes >= 200
    assert {"navfn:k=10", "navfn:k=1000"} <= set(full.controllers)
    quick = load_suite("quick")
    assert all(a.split(":")[0] in {a2.split(":")[0] for a2 in quick.adversaries} for a in full.adversaries)
    validate(quick)


def test_each_suite_exists_once_as_package_data() -> None:
    suites = REPO / "navgame" / "bench" / "suites"
    assert {"quick", "default", "baselines"} <= set(suite_names())
    for name in ("quick", "default", "baselines"):
        link = REPO / "benchmarks" / f"{name}.toml"
        assert link.is_symlink() and link.resolve() == (suites / f"{name}.toml").resolve()
        # --config NAME is the packaged suite, the same as the file
        assert load_config(name) == load_config(link) == load_suite(name) and load_suite(name).name == name
    with pytest.raises(FileNotFoundError, match="packaged bench suite"):
        load_config("no_such_suite")


def test_changed_simulator_code_warns_and_reuses_chunks(
    reference: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    d = tmp_path / "code"
    run_sweep(_cfg(), d, jobs=1, progress=False)
    monkeypatch.setattr(bench, "code_digest", lambda: "0123456789abcdef")  # the name run_sweep calls
    meta = run_sweep(_cfg(), d, jobs=1, progress=False)
    assert "code changed" in capsys.readouterr().err
    assert meta["invocations"][-1]["episodes_run"] == 0 and _tables(d) == _tables(reference)
