"""Ship a joint adversary (``navgame distill`` or ``navgame train-joint`` run) as ``training/models/NAME.zip``
with its card:

    python -m training.ship_joint runs/joint_ppo redteam_joint --replace
    python -m training.ship_joint runs/distill redteam_joint_distilled --round 7 --why "..." --replace

The card (``NAME.json``) holds the run's commands (its own and, for a PPO run, its init model's distillation
run when that is given with ``--distill``), configs, versions, per-round imitation and capture rates
(``rounds.csv``) and the evaluations before and after PPO (starts ``eval_seed``, never the benchmark's 777:
the suites that report the shipped model are its held-out test). The model is compacted
(:func:`training.runs.ship_model`): at most 2 MiB, checked.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path
from typing import Any

from training import runs

__all__ = ["card_of", "evaluation", "ship_joint", "main"]

MODELS = Path(__file__).resolve().parent / "models"
MAX_BYTES = 2 * 1024 * 1024


def _json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ValueError(
            f"{str(path)!r} is missing or unreadable ({exc}); is it a navgame run directory?"
        ) from None
    return data if isinstance(data, dict) else {}


def card_of(run: Path) -> dict[str, Any]:
    """What a run directory says about its model: config, commands, versions, rounds or evaluations."""
    meta = _json(run / "config.json")
    out: dict[str, Any] = {
        "run": str(run),
        "config": meta.get("config"),
        "history": meta.get("history"),
        "versions": meta.get("versions"),
    }
    for key in ("eval_before", "eval_after", "final_timesteps", "train_wall_s", "total_wall_s", "pairs"):
        if key in meta:
            out[key] = meta[key]
    rounds = run / "rounds.csv"
    if rounds.is_file():
        with open(rounds, newline="") as f:
            out["rounds"] = list(csv.DictReader(f))
    return out


EVAL_SCENARIO, EVAL_RATIO, EVAL_ROBOT = "swarm4", 2.82842712475, "navfn:k=2"
EVAL_SEED, EVAL_EPISODES = 2_000_000, 200
"""The card's held-out evaluation: a cell where the search blocks most starts and the learned red team some
(starts 2,000,000 + i: no training, evaluation or benchmark start of the model)."""


def evaluation(model: Path, baseline: str = "portfolio_snare") -> dict[str, Any]:
    """The card's evaluation (the ``EVAL_*`` cell, horizon 1200) of ``ppo:model`` and of ``baseline`` on the
    same starts, in the layout of the other shipped models' cards (``tests/test_training.py`` replays it)."""
    from training.evaluate import evaluate_adversary  # the evaluation simulates: loaded when a card is made

    def ev(spec: str) -> Any:
        return evaluate_adversary(
            spec, EVAL_SCENARIO, EVAL_RATIO, EVAL_EPISODES, EVAL_SEED, horizon=1200, robot=EVAL_ROBOT
        )

    res, base = ev(f"ppo:{model}"), ev(baseline)
    return {
        "scenario": EVAL_SCENARIO,
        "speed_ratio": EVAL_RATIO,
        "robot": EVAL_ROBOT,
        "evaluation_overrides": {"horizon": 1200},
        "evaluation": {
            "seed": EVAL_SEED,
            **res.to_dict(),
            "baseline": {"adversary": baseline, **base.to_dict()},
        },
        "beats_baseline": res.capture_rate < base.capture_rate,
    }


def ship_joint(
    run: Path,
    name: str,
    distill: Path | None = None,
    dest_dir: Path = MODELS,
    round_: int | None = None,
    why: str = "",
) -> dict[str, Any]:
    """Copy ``run/model.zip`` (a distillation run's ``run/round-R/model.zip`` with ``round_``) to
    ``dest_dir/NAME.zip`` with its card (``why``: the rule that picked it); returns the card."""
    src = run / "model.zip" if round_ is None else run / f"round-{round_}" / "model.zip"
    card: dict[str, Any] = {
        "what": "joint adversary (navgame.policies.joint): one policy for every obstacle, playable as ppo:PATH",
        "source": str(src),
        **({"picked": why} if why else {}),
        **card_of(run),
    }
    if distill is not None:
        card["distillation"] = card_of(distill)
    dest = dest_dir / f"{name}.zip"
    card.update(evaluation(src))
    full = runs.ship_model(src, dest, card)
    if full["size_bytes"] > MAX_BYTES:
        raise ValueError(f"{dest} is {full['size_bytes']} bytes, over the 2 MiB a shipped model may have")
    return full


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("run", help="the run directory (DIR/model.zip, DIR/config.json)")
    p.add_argument("name", help="the shipped model's name (training/models/NAME.zip)")
    p.add_argument("--distill", help="the distillation run the PPO run started from (its card is included)")
    p.add_argument("--round", type=int, help="ship this round of a distillation run (DIR/round-R/model.zip)")
    p.add_argument("--why", default="", help="the rule that picked this model, for the card")
    p.add_argument("--replace", action="store_true", help="overwrite a model of that name shipped already")
    a = p.parse_args(argv)
    if (MODELS / f"{a.name}.zip").exists() and not a.replace:
        print(
            f"ship_joint: error: {MODELS / (a.name + '.zip')} is shipped already; pick another name or add "
            "--replace to overwrite it (and its card)",
            file=sys.stderr,
        )
        return 2
    try:
        card = ship_joint(
            Path(a.run), a.name, Path(a.distill) if a.distill else None, round_=a.round, why=a.why
        )
    except (ValueError, FileNotFoundError) as exc:
        print(f"ship_joint: error: {exc}", file=sys.stderr)
        return 2
    print(f"{MODELS / (a.name + '.zip')}: {card['size_bytes']} bytes")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
