"""Ship the best seed of a ``navgame train-robot --seeds`` set as a baseline model, with its card.

    python -m baselines.ship_robot runs/robot_plain ppo_robot_swarm4

copies ``runs/robot_plain/seed-S/model.zip`` to ``baselines/models/ppo_robot_swarm4.zip`` and writes
``ppo_robot_swarm4.json``: the seed's command, config, versions and final evaluation, every seed's pooled
evaluation and the rule that picked it. The pick uses each run's own final evaluation (``eval.csv``, starts
``EVAL_SEED_BASE + i``), never the benchmark's held-out starts, so a suite that reports the shipped model
(``benchmarks/baselines.toml``, seed 777) does not select on its own test set.

The rule: the fewest collisions at speed ratios >= 1, then the most captures, then the lowest seed.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

__all__ = ["seed_scores", "pick_seed", "ship_robot", "main"]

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
    from training import runs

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


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m baselines.ship_robot", description=__doc__.split("\n\n")[0])
    p.add_argument("run_set", help="the --out DIR of `navgame train-robot --seeds ...`")
    p.add_argument("name", help="the model's name in baselines/models (NAME.zip, NAME.json)")
    args = p.parse_args(argv)
    try:
        card = ship_robot(args.run_set, args.name)
    except (FileNotFoundError, ValueError, KeyError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(
        f"shipped seed {card['picked']['seed']} -> baselines/models/{card['model']} ({card['size_bytes']} bytes)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
