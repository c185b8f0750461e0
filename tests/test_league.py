"""``navgame league``: a round adds a best response to the pool, the payoff table covers every member at every
evaluation ratio with Wilson intervals, and rerunning the command reuses finished members."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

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


def _league(tmp: Path, *extra: str) -> subprocess.CompletedProcess[str]:
    (tmp / "tiny.toml").write_text(TINY)
    cmd = [sys.executable, "-m", "navgame.cli", "league", "--out", str(tmp / "lg"), "--config", str(tmp / "tiny.toml"),
           "--robot", "navfn:k=10", "--pool", "intercept,static", "--rounds", "1", "--seeds", "0",
           "--eval-speed-ratios", "2,4", "--eval-episodes", "6", *extra]  # fmt: skip
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600, env={"OMP_NUM_THREADS": "1",
                          "PATH": "/usr/bin:/bin", "HOME": str(Path.home())})  # fmt: skip


@pytest.mark.slow
def test_league_round_pool_payoff_and_resume(tmp_path: Path) -> None:
    r = _league(tmp_path)
    assert r.returncode == 0, r.stderr
    summary = json.loads((tmp_path / "lg" / "league.json").read_text())
    origins = [m["origin"] for m in summary["pool"]]
    assert origins == ["scripted", "scripted", "round 0 seed 0"]
    assert [r["robot"] for r in summary["robots"]] == ["navfn:k=10"]  # the robot is fixed: one row
    with open(tmp_path / "lg" / "payoff.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 3 * 2  # every member at every ratio
    assert {r["robot"] for r in rows} == {"navfn:k=10"}
    for row in rows:
        assert 0 <= float(row["capture_lo"]) <= float(row["capture_rate"]) <= float(row["capture_hi"]) <= 1
    means = {m["adversary"]: m["mean_capture"] for m in summary["pool"]}
    assert summary["strongest"]["mean_capture"] == min(means.values())
    assert summary["robots"][0]["worst_case"] == min(means.values())
    # the static obstacles never stop the navigation function: its mean capture is 1 (independent knowledge)
    assert means["static"] == 1.0
    first = (tmp_path / "lg" / "round-0" / "seed-0" / "model.zip").stat().st_mtime
    r2 = _league(tmp_path)  # rerun: the finished member is reused, not retrained
    assert r2.returncode == 0, r2.stderr
    assert (tmp_path / "lg" / "round-0" / "seed-0" / "model.zip").stat().st_mtime == first
    r3 = _league(tmp_path, "--timesteps", "4096")  # other settings: refused, not silently reused
    assert r3.returncode != 0 and "trained with other settings: timesteps (2048 -> 4096)" in r3.stderr
    assert "Traceback" not in r3.stderr


ROBOT_TINY = """[train_robot]
scenario = "swarm4"
adversary = "static,cupguard"
timesteps = 256
n_worlds = 4
n_steps = 32
batch_size = 64
n_epochs = 1
horizon = 100
eval_episodes = 0
"""


@pytest.mark.slow
def test_robot_league_alternates_best_responses_from_the_robots_weights(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    """One round: an adversary trained against the initial robot joins the pool, the robot's best response
    starts from the initial robot's weights and trains against the learned member too, and the payoff table
    has every member against both robots; rerunning reuses both training runs."""
    import torch

    from baselines.ppo_robot import load_robot_model
    from navgame.cli import main

    (tmp_path / "robot.toml").write_text(ROBOT_TINY)
    (tmp_path / "adv.toml").write_text(TINY)
    first = tmp_path / "r0"
    assert main(["train-robot", "--config", str(tmp_path / "robot.toml"), "--out", str(first)]) == 0
    argv = ["robot-league", "--out", str(tmp_path / "rl"), "--robot", f"ppo:{first / 'model.zip'}",
            "--robot-config", str(tmp_path / "robot.toml"), "--adversary-config", str(tmp_path / "adv.toml"),
            "--pool", "static,cupguard", "--rounds", "1", "--eval-speed-ratios", "2", "--eval-episodes", "4"]  # fmt: skip
    assert main(argv) == 0
    summary = json.loads((tmp_path / "rl" / "league.json").read_text())
    assert [r["origin"] for r in summary["robots"]] == ["initial", "round 0"]
    pool = [m["adversary"] for m in summary["pool"]]
    assert len(pool) == 3 and pool[2].startswith("ppo:")
    with open(tmp_path / "rl" / "payoff.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 3 + 3  # the whole pool (its best response included) against each robot
    first_rows = [r for r in rows if r["robot"] == f"ppo:{first / 'model.zip'}"]
    assert [r["origin"] for r in first_rows] == ["scripted", "scripted", "round 0 seed 0"]
    assert summary["robots"][0]["worst_case"] == min(float(r["capture_rate"]) for r in first_rows)
    cfg = json.loads((tmp_path / "rl" / "round-0" / "robot" / "config.json").read_text())
    assert pool[2][4:] in cfg["config"]["adversary"]
    adv = json.loads((tmp_path / "rl" / "round-0" / "seed-0" / "config.json").read_text())
    assert adv["config"]["robot"] == f"ppo:{first / 'model.zip'}"  # the adversary trained against R_0
    assert cfg["config"]["init_model"] == str(first / "model.zip")
    # a fine-tune: the new robot's weights moved from the initial ones, not from a fresh initialisation
    a = load_robot_model(first / "model.zip").policy.state_dict()
    b = load_robot_model(tmp_path / "rl" / "round-0" / "robot" / "model.zip").policy.state_dict()
    flat_a = torch.cat([a[k].flatten() for k in sorted(a)])
    flat_b = torch.cat([b[k].flatten() for k in sorted(a)])
    assert 0 < float((flat_a - flat_b).norm() / flat_a.norm()) < 0.1
    stamp = (tmp_path / "rl" / "round-0" / "robot" / "model.zip").stat().st_mtime
    assert main(argv) == 0
    assert (tmp_path / "rl" / "round-0" / "robot" / "model.zip").stat().st_mtime == stamp
    from baselines.ship_robot import ship_league_robot

    card = ship_league_robot(tmp_path / "rl", "league_robot", dest=tmp_path / "models")
    assert card["picked"]["round"] == "round 0" and len(card["evaluation"]["payoff"]) == 3
    assert (tmp_path / "models" / "league_robot.zip").is_file()
    capsys.readouterr()
    assert main([*argv, "--adversary-timesteps", "4096"]) != 0  # a stale round is refused, not reused
    err = capsys.readouterr().err
    assert "trained with other settings: timesteps (2048 -> 4096)" in err and "Traceback" not in err
