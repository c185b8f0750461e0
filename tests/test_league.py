"""``navgame league``: a round adds a best response to the pool, the payoff table covers every member at every
evaluation ratio with Wilson intervals, and rerunning the command reuses finished members."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

TINY = """[train]
scenario = "swarm4"
speed_ratio = 3.0
timesteps = 2048
n_worlds = 4
n_steps = 32
batch_size = 128
n_epochs = 1
imitate_samples = 512
imitate_epochs = 1
eval_every = 0
eval_episodes = 4
checkpoint_every = 2048
horizon = 200
"""


def _league(tmp: Path) -> subprocess.CompletedProcess[str]:
    (tmp / "tiny.toml").write_text(TINY)
    cmd = [sys.executable, "-m", "navgame.cli", "league", "--out", str(tmp / "lg"), "--config", str(tmp / "tiny.toml"),
           "--robot", "navfn:k=10", "--pool", "intercept,static", "--rounds", "1", "--seeds", "0",
           "--eval-ratios", "2,4", "--eval-episodes", "6"]  # fmt: skip
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600, env={"OMP_NUM_THREADS": "1",
                          "PATH": "/usr/bin:/bin", "HOME": str(Path.home())})  # fmt: skip


def test_league_round_pool_payoff_and_resume(tmp_path: Path) -> None:
    r = _league(tmp_path)
    assert r.returncode == 0, r.stderr
    summary = json.loads((tmp_path / "lg" / "league.json").read_text())
    origins = [m["origin"] for m in summary["pool"]]
    assert origins == ["scripted", "scripted", "round 0 seed 0"]
    with open(tmp_path / "lg" / "payoff.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 3 * 2  # every member at every ratio
    for row in rows:
        assert 0 <= float(row["capture_lo"]) <= float(row["capture_rate"]) <= float(row["capture_hi"]) <= 1
    means = {m["adversary"]: m["mean_capture"] for m in summary["pool"]}
    assert summary["strongest"]["mean_capture"] == min(means.values())
    # the static obstacles never stop the navigation function: its mean capture is 1 (independent knowledge)
    assert means["static"] == 1.0
    first = (tmp_path / "lg" / "round-0" / "seed-0" / "model.zip").stat().st_mtime
    r2 = _league(tmp_path)  # rerun: the finished member is reused, not retrained
    assert r2.returncode == 0, r2.stderr
    assert (tmp_path / "lg" / "round-0" / "seed-0" / "model.zip").stat().st_mtime == first
