"""A finished sweep is never lost: a figure that fails is a warning (tables and report.md kept), two benches
cannot share one output DIR, and meta.json adds up every invocation of a resumed sweep."""

from __future__ import annotations

import csv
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
