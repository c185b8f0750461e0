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
from navgame.bench.robust import robust_rows
from navgame.bench.sweep import run_sweep
from navgame.bench.tables import (
    CRITICAL_COLUMNS,
    EPISODE_COLUMNS,
    SUMMARY_COLUMNS,
    THRESHOLD_COLUMNS,
    compute_tables,
    failure_shares,
    parse_rows,
)
from navgame.cli import main as cli_main
from navgame.cli.bench import config_from_args
from navgame.cli.plot import render
from navgame.viz.bench_plots import k_sweep_plot, k_sweeps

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


class Stop(Exception):
    """Raised by :func:`_stop_at`'s hook: an interrupted sweep."""


def _stop_at(chunks: int) -> Any:
    """An ``after_chunk`` hook that interrupts the sweep after ``chunks`` finished chunks."""

    def hook(n: int) -> None:
        if n == chunks:
            raise Stop

    return hook


def _tables(d: Path) -> dict[str, bytes]:
    return {n: (d / n).read_bytes() for n in ("episodes.csv", "summary.csv", "thresholds.csv")}


def _rendered(d: Path, cfg: BenchConfig) -> Path:
    """``d`` after an uninterrupted sweep of ``cfg`` (jobs=1) with plots and report, as `navgame bench` does."""
    run_sweep(cfg, d, jobs=1, progress=False)
    render(d)
    return d


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An uninterrupted tiny sweep (jobs=1), with plots and report (as `navgame bench` draws them)."""
    return _rendered(tmp_path_factory.mktemp("ref"), _cfg())


def test_tiny_sweep_writes_every_file_with_documented_columns(reference: Path) -> None:
    tables = ("episodes.csv", "summary.csv", "thresholds.csv")
    for name in (
        *tables,
        "capture_vs_ratio.png",
        "collision_vs_ratio.png",
        "crossplay.png",
        "robust_threshold.png",
        "robust_threshold.pdf",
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
    with pytest.raises(Stop):
        run_sweep(_cfg(), d, jobs=1, progress=False, after_chunk=_stop_at(3))
    assert len(list((d / "chunks").glob("*.csv"))) == 3 and not (d / "episodes.csv").exists()
    meta = run_sweep(_cfg(), d, jobs=1, progress=False)
    assert meta["invocations"][-1]["episodes_run"] == 32 - 3 * 4  # finished chunks are not recomputed
    assert _tables(d) == _tables(reference)
    meta = run_sweep(_cfg(), d, jobs=1, progress=False)  # complete: nothing left to run
    assert meta["invocations"][-1]["episodes_run"] == 0 and _tables(d) == _tables(reference)


def _bench_mid_sweep(
    tmp_path: Path, name: str
) -> tuple[subprocess.Popen[str], list[str], Path, dict[str, str]]:
    """``navgame bench`` of the tiny config (one episode per chunk) in a child process, returned once it has
    finished 4 chunks: ``(process, its command, its --out, its env)``; stderr is piped."""
    cfg_file = tmp_path / "tiny.toml"
    cfg_file.write_text(TINY_TOML.replace("chunk_size = 4", "chunk_size = 1"))
    out = tmp_path / name
    args = ["--config", str(cfg_file), "--out", str(out), "--jobs", "1", "--no-progress"]
    cmd = [sys.executable, "-m", "navgame.cli", "bench", *args]
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while time.time() < deadline and proc.poll() is None:
        if len(list(out.glob("chunks/*.csv"))) >= 4:
            break
        time.sleep(0.02)
    return proc, cmd, out, env


def test_sigkill_mid_sweep_then_rerun(tmp_path: Path) -> None:
    proc, cmd, out, env = _bench_mid_sweep(tmp_path, "killed")
    proc.send_signal(signal.SIGKILL)
    proc.communicate()
    n_before = len(list((out / "chunks").glob("*.csv")))
    assert 0 < n_before < 32, n_before  # killed mid-way
    assert subprocess.run(cmd, env=env, capture_output=True).returncode == 0
    ref = tmp_path / "ref1"
    run_sweep(_cfg(chunk_size=1), ref, jobs=1, progress=False)
    assert _tables(out) == _tables(ref)
    meta = json.loads((out / "meta.json").read_text())
    assert meta["invocations"][-1]["episodes_run"] == 32 - n_before
    assert not list(out.glob("chunks/.*.tmp"))  # a temp file left by the killed writer is cleaned up


def test_sigterm_mid_sweep_records_the_invocation_and_says_how_to_resume(tmp_path: Path) -> None:
    """SIGTERM (kill, a scheduler) stops a sweep as Ctrl-C does: exit 130, one line saying how to resume, its
    finished chunks counted in meta.json as an interrupted invocation; the rerun completes and the totals
    count both invocations' episodes exactly once."""
    proc, cmd, out, env = _bench_mid_sweep(tmp_path, "termed")
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    lines = [ln for ln in err.splitlines() if ln.startswith("navgame bench: ") and "->" not in ln]
    assert proc.returncode == 130 and "Traceback" not in err, err
    assert lines[-1].startswith("navgame bench: interrupted") and "resume" in lines[-1], err
    meta = json.loads((out / "meta.json").read_text())
    (first,) = meta["invocations"]
    done = len(list((out / "chunks").glob("*.csv")))
    assert first["interrupted"] and first["episodes_run"] == done and 0 < done < 32
    assert subprocess.run(cmd, env=env, capture_output=True).returncode == 0
    meta = json.loads((out / "meta.json").read_text())
    assert [i["episodes_run"] for i in meta["invocations"]] == [done, 32 - done]
    assert meta["totals"]["episodes_simulated"] == 32 and meta["totals"]["interrupted"] == 1


def test_chunks_are_named_by_what_decides_them(reference: Path, tmp_path: Path, monkeypatch: Any) -> None:
    """Content-addressed chunks: a reordered config in the same DIR reuses every chunk (and gives the same
    rows, in its own order); more episodes reuse the chunks they share; a change of the code that decides
    episodes recomputes them all; --force discards them."""
    import navgame.bench.chunks as chunks_mod

    d = tmp_path / "d"
    run_sweep(_cfg(), d, jobs=1, progress=False)
    swapped = _cfg(adversaries=["blocker", "swarm:nu1=3,nu2=5"])
    meta = run_sweep(swapped, d, jobs=1, progress=False)
    assert meta["invocations"][-1]["episodes_run"] == 0
    fresh = tmp_path / "fresh"
    run_sweep(swapped, fresh, jobs=1, progress=False)
    assert _tables(d) == _tables(fresh)
    meta = run_sweep(_cfg(episodes=12), d, jobs=1, progress=False)  # chunks [0, 4), [4, 8) kept, [8, 12) new
    assert meta["invocations"][-1]["episodes_run"] == 4 * 4
    with open(d / "episodes.csv") as f:
        assert sum(1 for _ in f) == 1 + 4 * 12
    monkeypatch.setattr(chunks_mod, "code_digest", lambda: "other-code")
    meta = run_sweep(_cfg(), d, jobs=1, progress=False)
    assert meta["invocations"][-1]["episodes_run"] == 32
    monkeypatch.undo()
    meta = run_sweep(_cfg(), d, jobs=1, progress=False, force=True)
    assert meta["invocations"][-1]["episodes_run"] == 32 and len(meta["invocations"]) == 1
    assert _tables(d) == _tables(reference)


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
    assert len(full.adversaries) >= 5 and len(full.speed_ratios) >= 10 and full.episodes >= 64
    assert {"navfn:k=2", "navfn:k=10", "navfn:k=100"} <= set(full.controllers)
    assert "navfn:k=1000" in load_suite("redteam").controllers  # the large k is in the red-team suite
    quick = load_suite("quick")
    assert all(a.split(":")[0] in {a2.split(":")[0] for a2 in quick.adversaries} for a in full.adversaries)
    validate(quick)


def test_each_suite_exists_once_as_package_data() -> None:
    suites = REPO / "navgame" / "bench" / "suites"
    assert {"quick", "default", "baselines", "k_sweep"} <= set(suite_names())
    for name in ("quick", "default", "baselines", "k_sweep"):
        link = REPO / "benchmarks" / f"{name}.toml"
        assert link.is_symlink() and link.resolve() == (suites / f"{name}.toml").resolve()
        # --config NAME is the packaged suite, the same as the file
        assert load_config(name) == load_config(link) == load_suite(name) and load_suite(name).name == name
    with pytest.raises(FileNotFoundError, match="packaged bench suite"):
        load_config("no_such_suite")


def test_a_rerun_says_what_it_reused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    d = tmp_path / "again"
    run_sweep(_cfg(), d, jobs=1, progress=False)
    capsys.readouterr()
    run_sweep(_cfg(adversaries=["blocker"]), d, jobs=1, progress=False)
    err = capsys.readouterr().err
    assert "4 of 4 chunks already in" in err and "4 other chunk files there" in err


def test_chunk_key_follows_the_model_file_not_its_name(tmp_path: Path) -> None:
    from navgame.bench.chunks import chunk_key

    model = tmp_path / "m.zip"
    model.write_bytes(b"weights 1")
    cell = ("navfn:k=10", f"ppo:{model}", "fig4", {"horizon": 60}, 3, 0, 4, 3.0, "code")
    k1 = chunk_key(*cell)
    assert chunk_key(*cell) == k1  # deterministic
    model.write_bytes(b"weights 2")
    assert chunk_key(*cell) != k1  # retrained model: its chunks are recomputed
    model.write_bytes(b"weights 1")
    assert chunk_key(*cell) == k1
    assert chunk_key(*cell[:7], 2.0, "code") != k1 and chunk_key(*cell[:8], "other") != k1
    assert chunk_key("navfn:k=10", f"union:members=cage|ppo:{model}", *cell[2:]) != chunk_key(
        "navfn:k=10", "union:members=cage|ppo:other.zip", *cell[2:]
    )


# ------------------------------------------------------------------------------------------ critical mode

CRIT: dict[str, Any] = {
    "name": "tinycrit",
    "mode": "critical",
    "controllers": ["navfn:k=2", "navfn:k={kc}"],
    "adversaries": ["blocker"],
    "scenarios": ["fig4"],
    "episodes": 6,
    "seed": 5,
    "chunk_size": 2,
    "bootstrap": 20,
    "critical": {"ratio_range": [0.5, 4.0], "rtol": 0.1, "probes": 4},
    "overrides": {"horizon": 80},
    "placeholders": {"fig4": {"kc": 10}},
}


def _crit(**changes: Any) -> BenchConfig:
    raw = copy.deepcopy(CRIT)
    raw.update(changes)
    return parse_config(raw)


def _crit_tables(d: Path) -> dict[str, bytes]:
    names = ("critical.csv", "episodes.csv", "summary.csv", "thresholds.csv", "robust.csv")
    return {n: (d / n).read_bytes() for n in names}


@pytest.fixture(scope="module")
def crit_ref(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An uninterrupted tiny critical-mode sweep (jobs=1), rendered."""
    return _rendered(tmp_path_factory.mktemp("crit"), _crit())


def test_critical_mode_files_and_columns(crit_ref: Path) -> None:
    with open(crit_ref / "critical.csv", newline="") as f:
        crit = list(csv.DictReader(f))
    assert list(crit[0]) == CRITICAL_COLUMNS and len(crit) == 2 * 6
    assert {r["controller"] for r in crit} == {"navfn:k=2", "navfn:k=10"}  # the placeholder substituted
    for r in crit:
        assert r["status"] in ("ALWAYS", "NEVER", "RESOLVED", "NONMONOTONE")
        lo, up = float(r["lower"]), float(r["upper"])
        assert lo < up and int(r["seed"]) == 5 * SEED_STRIDE + int(r["episode"])
        if r["status"] == "RESOLVED":
            assert up / lo <= 1.1 * (1 + 1e-9) and lo < float(r["estimate"]) < up
        assert int(r["evaluations"]) >= 4
    with open(crit_ref / "episodes.csv", newline="") as f:
        eps = list(csv.DictReader(f))
    assert list(eps[0]) == EPISODE_COLUMNS and len(eps) == 2 * 6 * 4  # the probe grid
    assert sorted({float(r["speed_ratio"]) for r in eps}) == list(_crit().speed_ratios)
    with open(crit_ref / "thresholds.csv", newline="") as f:
        th = list(csv.DictReader(f))
    assert list(th[0]) == THRESHOLD_COLUMNS and len(th) == 2
    for t in th:
        assert int(t["starts"]) == 6 and t["critical_status"] in (
            "crossed",
            "always captures",
            "never captures",
        )
        assert int(t["n_always"]) + int(t["n_never"]) <= 6 and t["intervals_agree"] in ("True", "False")
        assert float(t["dkw_eps"]) == pytest.approx(math.sqrt(math.log(40) / 12))
        assert int(t["critical_episodes"]) == sum(
            int(r["evaluations"]) for r in crit if r["controller"] == t["controller"]
        )
    meta = json.loads((crit_ref / "meta.json").read_text())
    rule = meta["horizon_rule"]["fig4"]
    assert rule["horizon_s"] == pytest.approx(80 * 0.05) and rule["crossing_s"] == pytest.approx(2 / 0.3)
    assert meta["episodes_simulated"] == sum(int(r["evaluations"]) for r in crit)
    report = (crit_ref / "report.md").read_text()
    assert report.index("## Robust threshold") < report.index("## Run")
    assert "Non-monotone starts" in report and "horizon / crossing" in report


def test_critical_probe_episodes_equal_a_grid_sweep_on_the_probe_ratios(
    crit_ref: Path, tmp_path: Path
) -> None:
    cfg = _crit()
    raw = copy.deepcopy(CRIT)
    del raw["mode"], raw["critical"]
    raw["speed_ratios"] = list(cfg.speed_ratios)
    run_sweep(parse_config(raw), tmp_path / "g", jobs=1, progress=False)
    for name in ("episodes.csv", "summary.csv"):
        assert (tmp_path / "g" / name).read_bytes() == (crit_ref / name).read_bytes()


def test_critical_mode_same_for_jobs_chunking_and_after_kill(crit_ref: Path, tmp_path: Path) -> None:
    run_sweep(_crit(), tmp_path / "j2", jobs=2, progress=False)
    assert _crit_tables(tmp_path / "j2") == _crit_tables(crit_ref)
    run_sweep(_crit(chunk_size=4), tmp_path / "c4", jobs=1, progress=False)
    for name in ("critical.csv", "episodes.csv"):
        assert (tmp_path / "c4" / name).read_bytes() == (crit_ref / name).read_bytes()
    d = tmp_path / "killed"
    with pytest.raises(Stop):
        run_sweep(_crit(), d, jobs=1, progress=False, after_chunk=_stop_at(2))
    done = sorted((d / "chunks").glob("*.csv"))
    assert len(done) == 2 and len(list((d / "chunks").glob("*.starts"))) == 2
    done[0].unlink()  # killed between its two writes: the .starts file is there, the chunk is not finished
    (d / "chunks" / ".k-0123.csv.123.tmp").write_text("half a chunk")  # killed mid-write
    meta = run_sweep(_crit(), d, jobs=1, progress=False)
    assert (
        meta["invocations"][-1]["episodes_reused"] == 1 * 2 * 4
    )  # one finished chunk of 2 starts x 4 probes
    assert _crit_tables(d) == _crit_tables(crit_ref)
    assert not list((d / "chunks").glob(".*.tmp"))


def test_critical_config_errors() -> None:
    with pytest.raises(ValueError, match="speed_ratios"):
        _crit(speed_ratios=[1.0, 2.0])
    with pytest.raises(ValueError, match=r"ratio_range needs 0 < min < max"):
        _crit(critical={"ratio_range": [4.0, 1.0]})
    with pytest.raises(ValueError, match="two numbers"):
        _crit(critical={"ratio_range": 4.0})
    with pytest.raises(ValueError, match="keep ratio_range"):
        _crit(critical={"ratio_range": [0.5, 4.0], "ratio_min": 0.5})
    # the range's former keys still read, with a warning naming the new one
    with pytest.warns(FutureWarning, match="ratio_range"):
        old = _crit(critical={"ratio_min": 0.5, "ratio_max": 4.0, "rtol": 0.1, "probes": 4})
    assert old.critical is not None and old.critical.ratio_range == (0.5, 4.0)
    with pytest.raises(ValueError, match="unknown key"):
        _crit(critical={"probs": 4})
    with pytest.raises(ValueError, match="mode"):
        _crit(mode="bisect")
    with pytest.raises(ValueError, match=r"placeholders\.fig4"):
        _crit(placeholders={})
    with pytest.raises(ValueError, match="critical"):
        _cfg(critical={"probes": 4})
    cfg = _crit()
    assert parse_config(cfg.to_dict(), name=cfg.name) == cfg  # --seed round trip
    assert cfg.speed_ratios[0] == 0.5 and cfg.speed_ratios[-1] == 4.0 and len(cfg.speed_ratios) == 4


# ------------------------------------------------------------------------------------------ robust table


def _th_row(adv: str, status: str, thr: float, lo: float, hi: float, **kw: str) -> dict[str, str]:
    row = {c: "" for c in THRESHOLD_COLUMNS}
    row.update(controller="c", adversary=adv, scenario="s", ratio_min="0.25", ratio_max="8.0", status=status)
    row.update(threshold=repr(thr), ci_low=repr(lo), ci_high=repr(hi), **kw)
    return row


def test_robust_table_ordering_on_a_synthetic_table() -> None:
    nan = math.nan
    always = _th_row("a_always", "always captures", nan, nan, nan)
    low = _th_row("a_low", "crossed", 1.5, 1.2, 1.9)
    high = _th_row("a_high", "crossed", 2.5, 2.0, 3.1)
    never = _th_row("a_never", "never captures", nan, nan, nan)
    # hand-computed: never > any crossed value > always; the largest crossed value among crossed ones
    cases = [
        ([always, low, high], ("a_high", "crossed", 2.5, 2.0, 3.1)),
        ([high, never, low], ("a_never", "never captures", nan, 8.0, math.inf)),
        ([always, low], ("a_low", "crossed", 1.5, 1.2, 1.9)),
        ([always], ("a_always", "always captures", nan, 0.0, 0.25)),
        ([low, always, never, high], ("a_never", "never captures", nan, 8.0, math.inf)),
    ]
    for rows, (adv, status, thr, lo, hi) in cases:
        other = [dict(r, controller="d") for r in rows[::-1]]  # a second controller, its own row
        (rob, rob2) = robust_rows(rows + other)
        assert (rob["controller"], rob["scenario"], rob2["controller"]) == ("c", "s", "d")
        assert rob["adversary"] == rob2["adversary"] == adv and rob["status"] == status
        assert rob["adversaries"] == str(len(rows)) and rob["method"] == "grid"
        got = [float(rob[k]) for k in ("threshold", "ci_low", "ci_high")]
        assert (math.isnan(got[0]) and math.isnan(thr)) or got[0] == thr
        assert got[1:] == [lo, hi]
    # critical mode: the per-start median is the headline, not the grid fit
    crit_lo = _th_row("x", "crossed", 3.0, 2.5, 3.5, critical_status="crossed", critical_median="1.1",
                      critical_lo="1.0", critical_hi="1.3")  # fmt: skip
    crit_hi = _th_row("y", "crossed", 1.0, 0.9, 1.1, critical_status="crossed", critical_median="2.2",
                      critical_lo="2.0", critical_hi="2.4")  # fmt: skip
    (rob,) = robust_rows([crit_lo, crit_hi])
    assert rob["adversary"] == "y" and float(rob["threshold"]) == 2.2 and rob["method"] == "critical"
    assert (float(rob["ci_low"]), float(rob["ci_high"])) == (2.0, 2.4)


# ------------------------------------------------------------------------------------------ decomposition


def test_failure_decomposition_on_a_synthetic_episodes_table() -> None:
    cfg = _cfg(adversaries=["blocker"], speed_ratios=[1.0, 2.0, 4.0], episodes=4, bootstrap=0)
    outcomes = {  # ratio -> the 4 episodes' outcomes
        1.0: ["collision", "collision", "timeout", "capture"],
        2.0: ["collision", "timeout", "timeout", "capture"],
        4.0: ["capture", "capture", "capture", "timeout"],
    }
    rows = [
        ["navfn:k=10", "blocker", "fig4", repr(r), str(e), str(e), oc, "10", "1.0" if oc == "capture" else "nan",
         "0.1", "0.0"]
        for r, ocs in outcomes.items() for e, oc in enumerate(ocs)
    ]  # fmt: skip
    _summary, (th,) = compute_tables(cfg, rows)
    t = dict(zip(THRESHOLD_COLUMNS, th))
    # capture rates 25 %, 25 %, 75 %: crossed between 2 and 4
    assert t["status"] == "crossed" and 2.0 < float(t["threshold"]) < 4.0
    # overall: 3 collisions, 4 timeouts among 7 failures; below the threshold (ratios 1 and 2): 3 and 3 of 6
    assert (
        t["failures"] == "7" and float(t["collision_share"]) == 3 / 7 and float(t["timeout_share"]) == 4 / 7
    )
    assert t["failures_below"] == "6" and float(t["collision_share_below"]) == 0.5
    assert float(t["timeout_share_below"]) == 0.5
    assert t["critical_status"] == "" and t["starts"] == ""  # grid mode: no per-start fields
    every, none = failure_shares([1.0, 2.0], [1, 0], [0, 2], 0.0)  # "always captures": nothing below
    assert every == (3, 1 / 3, 2 / 3) and none[0] == 0 and math.isnan(none[1]) and math.isnan(none[2])
    assert failure_shares([1.0, 2.0], [1, 0], [0, 2], math.inf)[1] == every  # "never captures": all below


# ------------------------------------------------------------------------------------------ plots, suites


def test_k_sweep_plot_is_written(tmp_path: Path) -> None:
    ks = [1, 2, 10, 1000]
    summary, robust = [], []
    for k in ks:
        for adv, coll in (("static", 0.0), ("blocker", 0.3 / k)):
            for ratio in (0.5, 2.0):
                summary.append({"controller": f"navfn:k={k}", "adversary": adv, "scenario": "swarm4",
                                "speed_ratio": repr(ratio), "episodes": "10", "collisions": repr(10 * coll),
                                "collision_rate": repr(coll), "timeout_rate": "0.1"})  # fmt: skip
        status = "never captures" if k == 1 else "crossed"
        robust.append({"controller": f"navfn:k={k}", "scenario": "swarm4", "status": status,
                       "threshold": "nan" if k == 1 else repr(1 + 1 / k), "ci_low": "8.0" if k == 1 else "0.9",
                       "ci_high": "inf" if k == 1 else "2.5", "adversary": "blocker"})  # fmt: skip
    assert list(k_sweeps(robust)) == ["swarm4"] and [k for k, _ in k_sweeps(robust)["swarm4"]] == ks
    paths = k_sweep_plot(summary, robust, (0.5, 2.0), tmp_path / "threshold_vs_k.png")
    assert paths == [tmp_path / "threshold_vs_k.png", tmp_path / "threshold_vs_k.pdf"]
    assert paths[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and paths[1].read_bytes()[:4] == b"%PDF"
    # two navfn ks and another controller are no k sweep
    assert k_sweeps([dict(robust[0], controller=c) for c in ("navfn:k=1", "navfn:k=2", "greedy")]) == {}
    assert k_sweep_plot(summary, robust[:2], (0.5, 2.0), tmp_path / "none.png") == []


def test_default_suites_use_log_grids_over_quarter_to_eight() -> None:
    for name in ("quick", "default", "k_sweep"):
        r = sorted(load_suite(name).speed_ratios)
        assert r[0] <= 0.25 and r[-1] >= 8.0 and len(r) >= 11, name
        steps = [b / a for a, b in zip(r, r[1:])]
        assert max(steps) / min(steps) < 1.0 + 1e-9, name  # log-spaced
    assert load_suite("default").mode == "critical"
    ks = load_suite("k_sweep")
    assert set(ks.scenarios) == {"swarm4", "fig4"} and set(ks.adversaries) <= set(
        load_suite("default").adversaries
    )
    assert len({c for s in ks.scenarios for c in ks.specs("controller", s)}) == 11  # 9 ks + 2 certified


def test_static_obstacles_capture_at_quarter_speed_ratio_in_the_default_suite() -> None:
    """No horizon artefact: against static obstacles the slow robot (ratio 0.25) still arrives in time."""
    from navgame.bench.chunks import simulate_chunk

    cfg = load_suite("default")
    kw = cfg.scenario_kwargs("swarm4")
    ch = bench.Chunk(0, 0, 24, "x.csv", "navfn:k=10", "static", "swarm4", kw, cfg.seed, speed_ratio=0.25)
    rows = parse_rows(simulate_chunk(ch))
    assert len(rows) == 24
    captured = sum(r[EPISODE_COLUMNS.index("outcome")] == "capture" for r in rows)
    assert captured / len(rows) >= 0.99


def test_crossplay_table_picks_the_nearest_ratio_and_lays_out_robots_by_adversaries() -> None:
    from navgame.bench.report import crossplay_rows

    def row(c: str, a: str, r: float, cap: float) -> dict[str, str]:
        return {"scenario": "swarm4", "controller": c, "adversary": a, "speed_ratio": str(r),
                "capture_rate": str(cap), "capture_lo": str(max(cap - 0.1, 0)), "capture_hi": str(min(cap + 0.1, 1))}  # fmt: skip

    summary = [row(c, a, r, cap) for c, a, r, cap in [
        ("navfn:k=2", "swarm", 1.41, 0.2), ("navfn:k=2", "swarm", 2.83, 0.9), ("navfn:k=2", "cage", 1.41, 0.0),
        ("navfn:k=2", "cage", 2.83, 0.5), ("greedy", "swarm", 2.83, 0.7), ("greedy", "cage", 2.83, 0.1),
    ]]  # fmt: skip
    near, advs, rows = crossplay_rows(summary, 3.0)
    assert near == 2.83 and advs == ["swarm", "cage"]
    assert rows == [
        ["swarm4", "navfn:k=2", "90 [80, 100]", "50 [40, 60]"],
        ["swarm4", "greedy", "70 [60, 80]", "10 [0, 20]"],
    ]


def test_workers_exit_when_the_driver_is_killed(tmp_path: Path) -> None:
    """SIGKILL of `navgame bench --jobs 2`: its worker processes (and the resource tracker) do not linger."""
    import os
    import signal
    import subprocess
    import time

    cfg = tmp_path / "long.toml"
    cfg.write_text('name = "long"\ncontrollers = ["navfn:k=10"]\nadversaries = ["static", "swarm:nu1=3,nu2=5"]\n'
                   'scenarios = ["swarm4"]\nspeed_ratios = [1.0, 2.0, 4.0]\nepisodes = 4000\nchunk_size = 64\n'
                   'bootstrap = 0\n')  # fmt: skip
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "navgame.cli", "bench", "--config", str(cfg), "--out", str(out),
                             "--jobs", "2", "--no-progress"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    children: set[int] = set()
    deadline = time.time() + 240
    while time.time() < deadline and len(children) < 2 and proc.poll() is None:  # the pool's workers
        time.sleep(0.2)
        try:
            for task in os.listdir(f"/proc/{proc.pid}/task"):  # children of every thread of the driver
                with open(f"/proc/{proc.pid}/task/{task}/children") as f:
                    children |= {int(x) for x in f.read().split()}
        except FileNotFoundError:
            break
    assert len(children) >= 2, "the sweep did not start its worker processes"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()

    def alive(pid: int) -> bool:
        try:
            with open(f"/proc/{pid}/stat") as f:
                return f.read().split()[2] != "Z"
        except FileNotFoundError:
            return False

    deadline = time.time() + 30
    while time.time() < deadline and any(alive(p) for p in children):
        time.sleep(0.5)
    assert not any(alive(p) for p in children), "worker processes outlived the killed driver"


def test_learned_vs_scripted_compares_each_robots_best_of_each_kind() -> None:
    from navgame.bench.robust import learned_vs_scripted

    def t(ctrl, adv, status, thr, lo, hi):  # type: ignore[no-untyped-def]
        return {"controller": ctrl, "adversary": adv, "scenario": "swarm4", "status": status, "threshold": thr,
                "ci_low": lo, "ci_high": hi, "ratio_min": "1", "ratio_max": "8"}  # fmt: skip

    th = [
        t("a", "cage", "crossed", "3.1", "2.9", "3.3"),
        t("a", "intercept", "crossed", "2.0", "1.9", "2.1"),
        t("a", "ppo:m1.zip", "crossed", "3.0", "2.8", "3.2"),
        t("a", "ppo:m2.zip", "crossed", "1.5", "1.4", "1.6"),
        t("b", "cage", "crossed", "3.1", "2.9", "3.3"),
        t("b", "ppo:m1.zip", "never captures", "nan", "nan", "nan"),
        t("c", "cage", "crossed", "4.0", "3.9", "4.1"),
        t("c", "ppo:m1.zip", "crossed", "2.0", "1.9", "2.1"),
        t("d", "cage", "crossed", "4.0", "3.9", "4.1"),  # no learned adversary: not compared
    ]
    rows = {r["controller"]: r for r in learned_vs_scripted(th)}
    assert set(rows) == {"a", "b", "c"}
    assert rows["a"]["learned"]["adversary"] == "ppo:m1.zip" and rows["a"]["scripted"]["adversary"] == "cage"
    assert [rows[c]["learned_matches"] for c in "abc"] == ["within CI", "yes", "no"]


def test_threshold_interval_ends_beyond_the_sweep_read_as_its_bounds():
    """An interval end outside the swept ratios [1, 8] (a logistic bootstrap extrapolates, e.g. 0.90 and 10.73,
    as a run of results/robots_multi gives) reads ``<1`` / ``>8``; ends inside it, or on its end up to a config's
    rounding, are printed; 0 and inf are beyond it too."""
    from navgame.bench.report import interval_text

    assert interval_text("crossed", 3.0, 0.8983, 10.733, 1.0, 8.0) == "3.00 [<1, >8]"
    assert interval_text("crossed", 3.0, 1.5, 8.0000000001, 1.0, 8.0) == "3.00 [1.50, 8.00]"
    assert interval_text("crossed", 3.0, 0.0, float("inf"), 1.0, 8.0) == "3.00 [<1, >8]"
    assert interval_text("crossed", 2.5, 2.25, 2.75, 1.0, 8.0) == "2.50 [2.25, 2.75]"
