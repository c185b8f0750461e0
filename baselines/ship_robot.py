"""Ship the best seed of a ``navgame train-robot --seeds`` set as a baseline model, with its card.

    python -m baselines.ship_robot runs/robot_plain ppo_robot_swarm4
    python -m baselines.ship_robot --league runs/robot_league_long ppo_robot_league

copies ``runs/robot_plain/seed-S/model.zip`` to ``baselines/models/ppo_robot_swarm4.zip`` and writes
``ppo_robot_swarm4.json``: the seed's command, config, versions and final evaluation, every seed's pooled
evaluation and the rule that picked it. The pick uses each run's own final evaluation (``eval.csv``, starts
``EVAL_SEED_BASE + i``), never the benchmark's held-out starts, so a suite that reports the shipped model
(``benchmarks/baselines.toml``, seed 777) does not select on its own test set.

The rule: the fewest collisions at speed ratios >= 1, then the most captures, then the lowest seed. With
``--league`` the final robot of a ``navgame robot-league`` run is shipped (no pick at all), its card holding
the league's payoff rows.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path
from typing import Any

from training import runs

__all__ = ["seed_scores", "pick_seed", "ship_robot", "ship_league_robot", "main"]

MODELS = Path(__file__).resolve().parent / "models"


def seed_scores(run_set: str | Path) -> dict[int, dict[str, int]]:
    """Per seed of ``run_set`` (``seed-N/config.json`` with an ``eval``): the PPO robot's pooled captures,
    collisions and episodes over its evaluation cells at ratios >= 1."""
    out: dict[int, dict[str, int]] = {}
    for d in sorted(Path(run_set).glob("seed-*")):
        cfg = d / "config.json"
        if not cfg.is_file():
            continue
        rows = [r for r in json.loads(cfg.read_text()).get("eval") or [] if r.get("controller") == "ppo"]
        rows = [r for r in rows if float(r["speed_ratio"]) >= 1.0]
        if not rows or not (d / "model.zip").is_file():
            continue
        out[int(d.name[5:])] = {
            "captures": sum(int(r["capture"]) for r in rows),
            "collisions": sum(int(r["collision"]) for r in rows),
            "episodes": sum(int(r["capture"]) + int(r["collision"]) + int(r["timeout"]) for r in rows),
        }
    if not out:
        raise FileNotFoundError(
            f"no evaluated seeds under {str(run_set)!r}: run `navgame train-robot --seeds 0-4 --out DIR` first"
        )
    return out


def pick_seed(scores: dict[int, dict[str, int]]) -> int:
    """The module docstring's rule."""
    return min(scores, key=lambda s: (scores[s]["collisions"], -scores[s]["captures"], s))


def ship_robot(run_set: str | Path, name: str, dest: str | Path | None = None) -> dict[str, Any]:
    """Copy the picked seed's model to ``dest/NAME.zip`` (default ``baselines/models``) with ``NAME.json``."""

    scores = seed_scores(run_set)
    seed = pick_seed(scores)
    run = Path(run_set) / f"seed-{seed}"
    meta = json.loads((run / "config.json").read_text())
    target = (Path(dest) if dest is not None else MODELS) / f"{name}.zip"
    rel = f"baselines/models/{target.name}" if dest is None else str(target)
    card = {
        "use": f"controller 'ppo:{rel}' (baselines.ppo_robot.PPORobotController); behind the safety filter: "
        f"'nfsafe:ppo:{rel},layer=0.1'",
        "command": meta.get("command"),
        "command_note": "the shipped seed's own command; the other seeds of the set differ only in --seed and "
        "--out (navgame train-robot ... --seeds A-B --out DIR runs them all)",
        "ship_command": f"python -m baselines.ship_robot {run_set} {name}",
        "picked": {"seed": seed, "rule": "fewest collisions at ratios >= 1, then most captures (eval.csv)"},
        "seeds": {str(s): v for s, v in sorted(scores.items())},
        "final_timesteps": meta.get("final_timesteps"),
        "train_wall_s": meta.get("train_wall_s"),
        "config": meta.get("config"),
        "evaluation": meta.get("eval"),
        "versions": meta.get("versions"),
    }
    return runs.ship_model(run / "model.zip", target, card)


def ship_league_robot(league: str | Path, name: str, dest: str | Path | None = None) -> dict[str, Any]:
    """Copy the *final* robot of a ``navgame robot-league`` run (its last round's fine-tune: no pick on the
    league's own evaluation starts) to ``dest/NAME.zip`` with ``NAME.json``: the league's command, the robot's
    training run (command, config, versions), and its payoff rows and worst case from the league."""

    summary = json.loads((Path(league) / "league.json").read_text())
    final = summary["robots"][-1]
    model = Path(final["robot"].removeprefix("ppo:"))
    meta = json.loads((model.parent / "config.json").read_text())
    with open(Path(league) / "payoff.csv", newline="") as fh:
        payoff = [r for r in csv.DictReader(fh) if r["robot"] == final["robot"]]
    target = (Path(dest) if dest is not None else MODELS) / f"{name}.zip"
    rel = f"baselines/models/{target.name}" if dest is None else str(target)
    card = {
        "use": f"controller 'ppo:{rel}' (baselines.ppo_robot.PPORobotController); behind the safety filter: "
        f"'nfsafe:ppo:{rel},layer=0.1'",
        "command": summary["command"],
        "command_note": "the league that trained it; this robot is its last round's fine-tune",
        "ship_command": f"python -m baselines.ship_robot --league {league} {name}",
        "picked": {
            "round": final["origin"],
            "rule": "the league's final robot (no selection on its evaluation)",
        },
        "robots": summary["robots"],
        "round_command": meta.get("command"),
        "final_timesteps": meta.get("final_timesteps"),
        "train_wall_s": meta.get("train_wall_s"),
        "config": meta.get("config"),
        "evaluation": {"eval_seeds": summary["eval_seeds"], "payoff": payoff},
        "versions": meta.get("versions"),
    }
    return runs.ship_model(model, target, card)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m baselines.ship_robot", description=__doc__.split("\n\n")[0])
    p.add_argument(
        "run_set", help="the --out DIR of `navgame train-robot --seeds ...` (with --league: of robot-league)"
    )
    p.add_argument("name", help="the model's name in baselines/models (NAME.zip, NAME.json)")
    p.add_argument(
        "--league", action="store_true", help="ship the final robot of a `navgame robot-league` DIR"
    )
    args = p.parse_args(argv)
    try:
        card = (ship_league_robot if args.league else ship_robot)(args.run_set, args.name)
    except (FileNotFoundError, ValueError, KeyError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    what = f"seed {card['picked']['seed']}" if "seed" in card["picked"] else card["picked"]["round"]
    print(f"shipped {what} -> baselines/models/{card['model']} ({card['size_bytes']} bytes)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
