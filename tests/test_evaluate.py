"""``navgame evaluate``: a robot or an adversary against a suite's opponents, on the suite's own starts.

Checked against the sweep it stands for: the evaluated robot's rows equal those of a plain ``navgame bench``
run of the same suite cells (same starts, same outcomes), and bad input is one line."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from navgame.bench.files import read_csv
from navgame.cli.evaluate import kind_of

REPO = Path(__file__).resolve().parent.parent


def _navgame(*args: str, cwd: Path = REPO) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "navgame.cli", *args], capture_output=True, text=True, cwd=cwd, timeout=600
    )


@pytest.mark.slow
def test_evaluate_a_robot_on_the_suites_starts(tmp_path):
    suite = tmp_path / "mini.toml"
    suite.write_text(
        'name = "mini"\ncontrollers = ["navfn:k=2", "navfn:k=10"]\nadversaries = ["cage", "intercept"]\n'
        'scenarios = ["fig4"]\nspeed_ratios = [1.0, 2.0, 4.0]\nepisodes = 6\nseed = 777\nchunk_size = 6\n'
        "bootstrap = 0\n"
    )
    ref = tmp_path / "ref"
    done = _navgame("bench", "--config", str(suite), "--out", str(ref), "--jobs", "1", "--no-progress")
    assert done.returncode == 0, done.stderr
    out = tmp_path / "eval"
    r = _navgame("evaluate", "navfn:k=10", "--suite", str(suite), "--reference", str(ref), "--out", str(out),
                 "--jobs", "1", "--no-progress")  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "| **new** | `navfn:k=10` | fig4 |" in r.stdout and "| reference | `navfn:k=2` |" in r.stdout
    assert (out / "evaluate.md").read_text() == r.stdout
    key = ("adversary", "speed_ratio", "episode", "seed", "outcome", "steps")
    mine = [tuple(e[k] for k in key) for e in read_csv(out / "episodes.csv")]
    theirs = [
        tuple(e[k] for k in key) for e in read_csv(ref / "episodes.csv") if e["controller"] == "navfn:k=10"
    ]
    assert sorted(mine) == sorted(theirs) and len(mine) == 2 * 3 * 6


def test_kind_of_a_spec():
    assert kind_of("navfn:k=4", None) == "robot"
    assert kind_of("cage", None) == "adversary"
    assert kind_of("cage", "adversary") == "adversary"
    with pytest.raises(ValueError, match="cannot build"):
        kind_of("cage", "robot")
    with pytest.raises(ValueError, match="cannot build 'nosuch'"):
        kind_of("nosuch", None)


def test_evaluate_bad_input_is_one_line(tmp_path):
    r = _navgame("evaluate", "nosuch:k=1", "--out", str(tmp_path / "x"))
    assert r.returncode != 0
    assert "cannot build 'nosuch:k=1'" in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_the_default_reference_is_the_committed_results():
    """Without --reference, a suite with committed results (results/redteam) is compared with them; one without
    falls back to the user's own run of it."""
    from navgame.cli.evaluate import default_reference

    ref = default_reference("redteam")
    assert (
        ref == Path(__file__).resolve().parents[1] / "results" / "redteam" and (ref / "robust.csv").is_file()
    )
    assert default_reference("no_such_suite") == Path("runs/bench-no_such_suite")
