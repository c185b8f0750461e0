"""``navgame reproduce``: a slice of a committed ``results/`` suite rerun at HEAD gives its recorded rows exactly,
and a recorded row that was changed (an outcome, a float) is found and named; bad folders get one line."""

from __future__ import annotations

import csv
import io
import json
import lzma
import shutil
from pathlib import Path

import pytest

from navgame.bench.chunks import chunks_of
from navgame.bench.reproduce import load_run, pick_chunks, reproduce
from navgame.cli import main

ROOT = Path(__file__).resolve().parents[1]
QUICK = ROOT / "results" / "quick"


def test_committed_quick_suite_reproduces_at_head(capsys: pytest.CaptureFixture[str]) -> None:
    """Two chunks of results/quick (recorded at an earlier commit) rerun here give every field of every row."""
    assert main(["reproduce", str(QUICK), "--cells", "2", "--match", "greedy", "--seed", "3"]) == 0
    out, err = capsys.readouterr()
    assert out.count("same ") == 2 and "DIFFERS" not in out
    assert "2 of 792 chunks rerun" in err and "2 same" in err


def test_committed_learned_red_team_reproduces_at_head() -> None:
    """A chunk of the learned red team (a shipped model, the torch-free inference path) against navfn."""
    rep = reproduce(ROOT / "results" / "redteam_joint", cells=1, match="redteam_joint.zip", seed=2)
    assert [c.verdict for c in rep.checks] == ["same"] and rep.checks[0].rows == 50 and rep.ok


def _copy_with(tmp_path: Path, change: str) -> tuple[Path, list[str]]:
    """results/quick's config and episodes into tmp_path, one row of the chunk that --match greedy --seed 0
    reruns changed (``change``: ``outcome`` or ``float``); returns the folder and the row as it was."""
    d = tmp_path / "run"
    d.mkdir()
    shutil.copy(QUICK / "config.json", d / "config.json")
    cfg, _, _ = load_run(QUICK)
    (ch,) = pick_chunks(chunks_of(cfg), 1, "greedy", 0)
    with lzma.open(QUICK / "episodes.csv.xz", "rt", newline="") as f:
        rows = list(csv.reader(f))
    head = {c: i for i, c in enumerate(rows[0])}
    hit = next(
        r
        for r in rows[1:]
        if (r[0], r[1], r[2]) == (ch.controller, ch.adversary, ch.scenario)
        and float(r[3]) == ch.speed_ratio
        and int(r[4]) == ch.start + 1
    )
    original = list(hit)
    if change == "outcome":
        hit[head["outcome"]] = "timeout" if hit[head["outcome"]] == "capture" else "capture"
    else:
        hit[head["min_clearance"]] = repr(float(hit[head["min_clearance"]]) * (1 + 1e-9))
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows(rows)
    (d / "episodes.csv").write_text(buf.getvalue())
    return d, original


def test_a_changed_outcome_is_found_and_named(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    d, original = _copy_with(tmp_path, "outcome")
    assert main(["reproduce", str(d), "--cells", "1", "--match", "greedy"]) == 1
    out, err = capsys.readouterr()
    line = next(ln for ln in out.splitlines() if ln.startswith("DIFFERS"))
    recorded, rerun = line.split(": recorded ")[1].split(" / rerun ")
    assert rerun.split(",") == original  # the rerun row is the row as it was recorded before the change
    assert recorded.split(",")[:6] == original[:6] and recorded.split(",")[6] != original[6]
    assert "1 differs" in err


def test_a_changed_float_is_reported_as_same_outcomes(tmp_path: Path) -> None:
    d, _ = _copy_with(tmp_path, "float")
    rep = reproduce(d, cells=1, match="greedy")
    (check,) = rep.checks
    assert check.verdict == "outcomes" and 5e-10 < check.max_float_diff < 2e-9 and rep.ok


def test_a_missing_model_skips_its_chunks(tmp_path: Path) -> None:
    d = tmp_path / "run"
    d.mkdir()
    rec = json.loads((ROOT / "results" / "redteam_joint" / "config.json").read_text())
    rec["config"]["adversaries"] = ["ppo:" + str(tmp_path / "gone.zip")]
    (d / "config.json").write_text(json.dumps(rec))
    (d / "episodes.csv").write_text("controller\n")
    rep = reproduce(d, cells=2)
    assert [c.verdict for c in rep.checks] == ["skipped", "skipped"] and not rep.ok
    assert "gone.zip" in rep.checks[0].reason


@pytest.mark.parametrize("fault", ["no folder", "no config", "corrupt config", "no episodes", "no match"])
def test_bad_folders_get_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str], fault: str) -> None:
    d = tmp_path / "run"
    argv = ["reproduce", str(d)]
    if fault != "no folder":
        d.mkdir()
    if fault == "corrupt config":
        (d / "config.json").write_text("{not json")
    if fault in ("no episodes", "no match"):
        shutil.copy(QUICK / "config.json", d / "config.json")
    if fault == "no match":
        shutil.copy(QUICK / "episodes.csv.xz", d / "episodes.csv.xz")
        argv += ["--match", "no-such-spec"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert "Traceback" not in err and len([ln for ln in lines if ": error: " in ln]) == 1, err
    assert {"no folder": "not a directory", "no config": "config.json", "corrupt config": "config record",
            "no episodes": "did not finish", "no match": "no chunk"}[fault] in lines[-1]  # fmt: skip


def _results_commands() -> list[tuple[str, str]]:
    """``(folder, command)`` of every row of results/README.md's table."""
    import re

    text = (ROOT / "results" / "README.md").read_text()
    return re.findall(r"^\| `(\w+)/` \| `navgame bench ([^`]*)`", text, re.M)


@pytest.mark.parametrize("name,command", _results_commands(), ids=[n for n, _ in _results_commands()])
def test_every_results_folder_is_its_commands_config(name: str, command: str) -> None:
    """Each committed run was made from the config its results/README.md command names, as that config
    stands now (description aside): a suite edited after its run fails here until it is rerun."""
    import re
    import warnings

    from navgame.bench.config import load_config, load_suite

    found = re.search(r"--config (\S+)", command)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        if found:
            cfg = load_config(
                str(ROOT / found.group(1)) if found.group(1).endswith(".toml") else found.group(1)
            )
        else:
            cfg = load_suite("quick" if "--quick" in command else "default")
    recorded, _, _ = load_run(ROOT / "results" / name)
    now, then = cfg.to_dict(), recorded.to_dict()
    now.pop("description"), then.pop("description")
    assert now == then, f"results/{name} was made from another config; rerun `navgame bench {command}`"


def test_results_readme_lists_every_folder() -> None:
    folders = {p.name for p in (ROOT / "results").iterdir() if p.is_dir()}
    assert folders and folders == {n for n, _ in _results_commands()}
