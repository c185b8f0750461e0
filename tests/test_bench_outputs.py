"""A finished sweep is never lost: a figure that fails is a warning (tables and report.md kept), two benches
cannot share one output DIR, and meta.json adds up every invocation of a resumed sweep."""

from __future__ import annotations

import csv
import json
import math
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from navgame.bench.tables import SUMMARY_COLUMNS, THRESHOLD_COLUMNS, csv_text
from navgame.cli import main as cli_main
from navgame.viz import bench_plots

REPO = Path(__file__).resolve().parents[1]
FIGURES = ("capture_vs_ratio", "collision_vs_ratio", "failure_shares", "crossplay", "robust_threshold")


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _synthetic_dir(d: Path) -> Path:
    """An output DIR as `navgame bench` left it before the fix: one threshold 2.828427124750628 whose interval
    ends at the config's rounded ratio 2.82842712475 (below it), bootstrap = 0 (issue #24)."""
    d.mkdir()
    ratios = [2.0, 2.82842712475, 4.0]
    summary = []
    for adv, rates in (("blocker", (0, 2, 4)), ("swarm:nu1=3,nu2=5", (0, 4, 4))):
        for r, k in zip(ratios, rates):
            fail = 4 - k
            row = {c: "nan" for c in SUMMARY_COLUMNS}
            row.update(controller="navfn:k=10", adversary=adv, scenario="fig4", speed_ratio=repr(r), episodes="4",
                       captures=str(k), collisions=str(fail), timeouts="0", capture_rate=repr(k / 4),
                       capture_lo="0.0", capture_hi="1.0", collision_rate=repr(fail / 4), collision_lo="0.0",
                       collision_hi="1.0", timeout_rate="0.0", timeout_lo="0.0", timeout_hi="0.5")  # fmt: skip
            summary.append([row[c] for c in SUMMARY_COLUMNS])
    thresholds = []
    for adv, thr, lo, hi in (("blocker", "2.828427124750628", "2.0", "2.82842712475"),
                             ("swarm:nu1=3,nu2=5", "2.3", "2.0", "2.82842712475")):  # fmt: skip
        row = {c: "" for c in THRESHOLD_COLUMNS}
        row.update(controller="navfn:k=10", adversary=adv, scenario="fig4", episodes="12", ratio_min="2.0",
                   ratio_max="4.0", status="crossed", threshold=thr, ci_low=lo, ci_high=hi, slope="9.0")  # fmt: skip
        thresholds.append([row[c] for c in THRESHOLD_COLUMNS])
    (d / "summary.csv").write_text(csv_text(SUMMARY_COLUMNS, summary))
    (d / "thresholds.csv").write_text(csv_text(THRESHOLD_COLUMNS, thresholds))
    return d


def test_plot_of_a_threshold_above_its_interval_draws_everything(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    d = _synthetic_dir(tmp_path / "old")
    assert cli_main(["plot", str(d)]) == 0, capsys.readouterr().err
    assert "warning" not in capsys.readouterr().err
    (rob,) = _rows(d / "robust.csv")
    assert rob["adversary"] == "blocker"
    assert float(rob["ci_low"]) <= float(rob["threshold"]) <= float(rob["ci_high"])
    assert float(rob["ci_high"]) == 2.828427124750628  # widened just to the point, no further
    for stem in FIGURES:
        assert (d / f"{stem}.png").stat().st_size > 1000
    assert "robust_threshold.png" in (d / "report.md").read_text()


def test_a_failing_figure_is_a_warning_and_the_rest_is_kept(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    d = _synthetic_dir(tmp_path / "dir")
    (d / "crossplay.png").write_bytes(b"stale")  # from an earlier run: must not pass for a new figure

    def broken(*args: Any, **kwargs: Any) -> Any:
        raise ValueError("'xerr' must not contain negative values\nsecond line")

    monkeypatch.setattr(bench_plots, "crossplay_plot", broken)
    assert cli_main(["plot", str(d)]) == 1  # navgame plot's job is the figures: it says one failed
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "warning: figure crossplay failed" in err[0]
    assert "'xerr' must not contain negative values" in err[0] and f"navgame plot {d}" in err[0]
    assert not (d / "crossplay.png").exists()
    for stem in set(FIGURES) - {"crossplay"}:
        assert (d / f"{stem}.png").stat().st_size > 1000
    assert (d / "report.md").stat().st_size > 0 and (d / "robust.csv").is_file()


def test_bench_keeps_its_results_when_a_figure_fails(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY_TOML)

    def broken(*args: Any, **kwargs: Any) -> Any:
        raise ValueError("'xerr' must not contain negative values")

    monkeypatch.setattr(bench_plots, "robust_plot", broken)
    out = tmp_path / "out"
    assert cli_main(["bench", "--config", str(cfg), "--out", str(out), "--jobs", "1", "--no-progress"]) == 0
    captured = capsys.readouterr()
    warnings = [line for line in captured.err.splitlines() if "warning" in line]
    assert len(warnings) == 1 and "figure robust_threshold failed" in warnings[0]
    assert f"navgame plot {out}" in warnings[0]
    assert "robust threshold" in captured.out  # the results are still printed
    for name in ("episodes.csv", "summary.csv", "thresholds.csv", "robust.csv", "meta.json", "report.md",
                 "capture_vs_ratio.png"):  # fmt: skip
        assert (out / name).stat().st_size > 0, name
    assert not (out / "robust_threshold.png").exists()
    assert "robust_threshold.png" not in (out / "report.md").read_text()


TINY_TOML = """
name = "tiny"
controllers = ["navfn:k=10"]
adversaries = ["swarm:nu1=3,nu2=5", "blocker"]
scenarios = ["fig4"]
speed_ratios = [1.0, 3.0]
episodes = 8
seed = 3
chunk_size = 4
bootstrap = 0
[overrides]
horizon = 60
"""


# --------------------------------------------------------------------------- one sweep per output DIR

HOLDER = """
import sys
from navgame.bench.config import load_config
from navgame.bench.sweep import run_sweep


def hold(n):  # after the first chunk: say so, then wait for the test (a sweep in progress, deterministic)
    if n == 1:
        print("READY", flush=True)
        sys.stdin.readline()


run_sweep(load_config(sys.argv[1]), sys.argv[2], jobs=1, progress=False, after_chunk=hold)
print("DONE", flush=True)
"""


def _python(args: list[str], **kw: Any) -> subprocess.Popen[str]:
    env = {
        **os.environ,
        "OMP_NUM_THREADS": "1",
        "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]),
    }
    return subprocess.Popen([sys.executable, *args], env=env, text=True, cwd=REPO, **kw)


def _bench(cfg: Path, out: Path) -> subprocess.CompletedProcess[str]:
    p = _python(["-m", "navgame.cli", "bench", "--config", str(cfg), "--out", str(out), "--jobs", "1",
                 "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)  # fmt: skip
    stdout, stderr = p.communicate(timeout=600)
    return subprocess.CompletedProcess(p.args, p.returncode, stdout, stderr)


@pytest.mark.slow
def test_a_second_bench_into_the_same_dir_fails_at_once_and_a_dead_holder_does_not_block(
    tmp_path: Path,
) -> None:
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY_TOML)
    out = tmp_path / "out"
    script = tmp_path / "holder.py"
    script.write_text(HOLDER)
    holder = _python([str(script), str(cfg), str(out)], stdin=subprocess.PIPE, stdout=subprocess.PIPE)
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "READY"
        second = _bench(cfg, out)
        assert second.returncode == 2 and "Traceback" not in second.stderr
        err = second.stderr.strip().splitlines()
        assert len(err) == 1, err
        assert str(out) in err[0] and f"pid {holder.pid}" in err[0] and "choose another --out" in err[0]
        assert not (out / "summary.csv").exists()  # the second one did nothing
        chunks = sorted(p.name for p in (out / "chunks").iterdir())
        assert len(chunks) == 1  # only the holder's first chunk
    finally:
        holder.kill()  # dies holding the lock, as a crashed or SIGKILLed sweep would
        holder.wait(timeout=60)
    assert (out / ".navgame.lock").read_text().strip() == str(holder.pid)  # its file stays: stale
    third = _bench(cfg, out)
    assert third.returncode == 0, third.stderr
    assert (
        len(_rows(out / "episodes.csv")) == 2 * 2 * 8
    )  # resumed and finished: 2 adversaries, 2 ratios, 8 starts


# ------------------------------------------------------------------------- meta.json across invocations


class Stop(Exception):
    """An interrupted sweep."""


def test_meta_json_adds_up_every_invocation_of_a_resumed_sweep(tmp_path: Path) -> None:
    from navgame.bench.config import load_config
    from navgame.bench.sweep import run_sweep

    cfg_file = tmp_path / "tiny.toml"
    cfg_file.write_text(TINY_TOML)
    cfg = load_config(cfg_file)
    out = tmp_path / "out"

    def stop_after_two(n: int) -> None:
        if n == 2:
            raise Stop

    with pytest.raises(Stop):
        run_sweep(cfg, out, jobs=1, progress=False, after_chunk=stop_after_two)
    first = json.loads((out / "meta.json").read_text())  # written although interrupted
    (inv,) = first["invocations"]
    assert inv["interrupted"] is True and inv["episodes_run"] == 2 * 4  # two chunks of 4 episodes
    assert first["totals"]["episodes_simulated"] == 8
    run_sweep(cfg, out, jobs=1, progress=False)  # resume
    run_sweep(cfg, out, jobs=1, progress=False)  # nothing left: everything reused
    meta = json.loads((out / "meta.json").read_text())
    invs = meta["invocations"]
    assert [i["interrupted"] for i in invs] == [True, False, False]
    assert [i["episodes_run"] for i in invs] == [8, 32 - 8, 0]  # 2 adversaries x 2 ratios x 8 starts = 32
    assert [i["episodes_reused"] for i in invs] == [0, 8, 32]
    tot = meta["totals"]
    assert tot["invocations"] == 3 and tot["interrupted"] == 1 and tot["episodes_simulated"] == 32
    assert meta["episodes_simulated"] == 32
    assert math.isclose(tot["wall_s"], sum(i["wall_s"] for i in invs), abs_tol=1e-6)
    assert meta["wall_s"] == tot["wall_s"] > invs[-1]["wall_s"]
    for i in invs:
        assert i["started"] <= i["finished"] and i["code"] and "commit" in i
    assert invs[0]["commit"] == invs[1]["commit"]


def test_git_changes_lists_edits_outside_the_output_folder(tmp_path):
    """meta.json's ``uncommitted``: a scratch git checkout with an edited tracked file lists it, and an edit under
    the excluded output folder is left out (an independent ``git`` repository, not this checkout)."""
    import subprocess

    import navgame.provenance as prov

    repo = tmp_path / "repo"
    (repo / "pkg").mkdir(parents=True)
    (repo / "out").mkdir()
    for f in ("pkg/a.py", "out/r.csv", "b.toml"):
        (repo / f).write_text("x\n")
    git = ["git", "-C", str(repo), "-c", "user.email=t@t", "-c", "user.name=t"]
    subprocess.run([*git, "init", "-q"], check=True)
    subprocess.run([*git, "add", "."], check=True)
    subprocess.run([*git, "commit", "-qm", "c"], check=True)
    pkg = repo / "pkg"
    assert prov.git_changes(package=pkg) == []
    (repo / "b.toml").write_text("y\n")
    (repo / "out" / "r.csv").write_text("y\n")
    assert prov.git_changes(package=pkg) == [" M b.toml", " M out/r.csv"]
    assert prov.git_changes(exclude=repo / "out", package=pkg) == [" M b.toml"]
