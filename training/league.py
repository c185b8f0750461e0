"""``navgame league``: grow a pool of adversaries against a robot by repeated best responses.

Each round trains a PPO best response against the robot (warm-started by imitating the pool's strongest
member when that one is scripted, or continuing from it when it is learned; a config with ``base`` trains
residuals on that base instead, without the warm start), adds it to the pool, and
evaluates *every* member on held-out starts at the evaluation ratios; the strongest member (lowest mean capture
rate over those ratios) is the league's answer and seeds the next round. This is double-oracle style: a payoff
table over the pool, best responses against its strongest entry. A round's training seeds run one after
another here, or as Ray tasks with ``--backend ray``.

Outputs in ``--out DIR``: ``round-R/seed-S/`` (each member's training run), ``payoff.csv`` (member x ratio:
capture, collision and timeout rates with Wilson intervals, on ``--eval-episodes`` held-out starts), and
``league.json`` (the pool, the strongest member and the command). Rerunning the same command resumes: finished
members are reused, interrupted ones resume from their checkpoints.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from navgame.bench.files import atomic_write, check_writable
from navgame.cli import Command
from training import commands
from training.adversary import train_seed
from training.adversary_config import TrainConfig
from training.config import FormerFlag
from training.evaluate import EvalResult, evaluate_adversary
from training.runs import command_line
from training.seeds import parse_seeds, run_seeds

__all__ = [
    "Member",
    "add_pool_arguments",
    "evaluate_pool",
    "payoff_lines",
    "PAYOFF_HEADER",
    "run_league",
    "EVAL_SEED",
    "COMMAND",
]

EVAL_SEED = 5_000_000
"""Held-out evaluation starts: seeds ``EVAL_SEED + e`` (training uses ``seed * 2**32 + e``)."""


@dataclass
class Member:
    """One adversary of the pool."""

    spec: str
    """Its adversary spec (``intercept``, ``ppo:DIR/model.zip``)."""
    origin: str
    """``scripted``, or ``round R seed S``."""
    results: dict[float, EvalResult] | None = None

    @property
    def mean_capture(self) -> float:
        """Mean capture rate over the evaluation ratios (the lower, the stronger)."""
        assert self.results is not None
        return float(np.mean([r.capture_rate for r in self.results.values()]))


def evaluate_pool(
    pool: list[Member],
    robot: str | None,
    scenario: str,
    ratios: list[float],
    episodes: int,
    horizon: int | None = None,
) -> None:
    """Fill each member's ``results`` (ratio -> evaluation on the held-out starts) where missing."""
    for m in pool:
        if m.results is None:
            m.results = {
                r: evaluate_adversary(m.spec, scenario, r, episodes, EVAL_SEED, horizon, robot=robot)
                for r in ratios
            }


PAYOFF_HEADER = (
    "adversary,origin,speed_ratio,episodes,capture_rate,capture_lo,capture_hi,collision_rate,timeout_rate"
)
"""The columns of :func:`payoff_lines`."""


def payoff_lines(pool: list[Member]) -> list[str]:
    """One CSV line (:data:`PAYOFF_HEADER`'s columns) per evaluated member and ratio: rates with the capture
    rate's Wilson interval."""
    rows = []
    for m in pool:
        assert m.results is not None
        for r, res in m.results.items():
            lo, hi = res.capture_ci
            rows.append(
                f"{m.spec},{m.origin},{r:g},{res.episodes},{res.capture_rate:.4f},{lo:.4f},{hi:.4f},"
                f"{res.collision_rate:.4f},{res.timeout_rate:.4f}"
            )
    return rows


def _write_payoff(out: Path, pool: list[Member]) -> None:
    atomic_write(out / "payoff.csv", "\n".join([PAYOFF_HEADER, *payoff_lines(pool)]) + "\n")


def run_league(args: argparse.Namespace) -> dict[str, Any]:
    """Run (or resume) the league of ``args``; returns the ``league.json`` content."""
    out = Path(args.out)
    check_writable(out)
    ratios = [float(x) for x in args.eval_speed_ratios.split(",")]
    seeds = parse_seeds(args.seeds)
    base = TrainConfig.layered(
        out,
        False,
        args.config,
        {
            k: v
            for k, v in (("scenario", args.scenario), ("robot", args.robot), ("timesteps", args.timesteps))
            if v is not None
        },
    )
    if base.ratio_range is None and base.speed_ratios is None:
        base = base.replace(ratio_range=[min(ratios), max(ratios)])
    pool = [Member(s.strip(), "scripted") for s in args.pool.split(",") if s.strip()]
    if not pool:
        raise ValueError(
            "--pool needs at least one scripted adversary to start from, e.g. intercept,hugguard"
        )
    robot = base.robot or ""
    evaluate_pool(pool, robot or None, base.scenario, ratios, args.eval_episodes, base.horizon)
    out.mkdir(parents=True, exist_ok=True)
    for rnd in range(args.rounds):
        best = min(pool, key=lambda m: m.mean_capture)
        # a residual config (base set) starts at its base already: no behaviour-cloning warm start
        warm = {"imitate": best.spec} if best.origin == "scripted" and base.base is None else {}
        tasks = []
        for sd in seeds:
            sub = out / f"round-{rnd}" / f"seed-{sd}"
            cfg = base.replace(seed=sd, **warm)
            tasks.append((cfg.to_dict(), str(sub), f"{_command(args)}  # round {rnd}, seed {sd}"))
        done = run_seeds(train_seed, seeds, tasks, args.backend, args.address, args.jobs)
        pool += [Member(f"ppo:{done[sd]}", f"round {rnd} seed {sd}") for sd in seeds]
        evaluate_pool(pool, robot or None, base.scenario, ratios, args.eval_episodes, base.horizon)
        _write_payoff(out, pool)
    best = min(pool, key=lambda m: m.mean_capture)
    summary = {
        "command": _command(args),
        "robot": robot or "the scenario's",
        "scenario": base.scenario,
        "eval_speed_ratios": ratios,
        "eval_seeds": f"{EVAL_SEED}..{EVAL_SEED + args.eval_episodes - 1}",
        "pool": [{"adversary": m.spec, "origin": m.origin, "mean_capture": m.mean_capture} for m in pool],
        "strongest": {"adversary": best.spec, "origin": best.origin, "mean_capture": best.mean_capture},
    }
    atomic_write(out / "league.json", json.dumps(summary, indent=2) + "\n")
    return summary


_FLAGS = (
    "scenario",
    "robot",
    "config",
    "timesteps",
    "pool",
    "rounds",
    "seeds",
    "eval_speed_ratios",
    "eval_episodes",
)


def _command(args: argparse.Namespace) -> str:
    return command_line("league", args, _FLAGS)


def add_pool_arguments(p: argparse.ArgumentParser, pool: str, ratios: str) -> None:
    """``--pool`` (the scripted starters), ``--eval-speed-ratios`` and ``--eval-episodes`` (the held-out payoff
    evaluation) of a league command, with its defaults."""
    p.add_argument("--pool", default=pool, help=f"scripted adversaries to start from (default {pool})")
    p.add_argument("--eval-speed-ratios", default=ratios, help=f"evaluation speed ratios (default {ratios})")
    p.add_argument("--eval-ratios", dest="eval_speed_ratios", action=FormerFlag, help=argparse.SUPPRESS)
    p.add_argument("--eval-episodes", type=int, default=100, help="held-out starts per ratio (default 100)")


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``navgame league``."""
    p.add_argument("--out", required=True, help="league directory (runs, payoff.csv, league.json)")
    p.add_argument(
        "--robot", default=None, help="the robot to beat, a controller spec (default: the scenario's)"
    )
    p.add_argument("--scenario", default=None, help="scenario (default swarm4)")
    p.add_argument("--config", default=None, help="TOML of TrainConfig keys for every member's training")
    p.add_argument("--timesteps", type=int, default=None, help="timesteps of each best response")
    add_pool_arguments(p, "intercept,hugguard,cupguard,guard", "1.5,2,3,4,6")
    p.add_argument("--rounds", type=int, default=1, help="best-response rounds (default 1)")
    p.add_argument("--seeds", default="0", help="training seeds per round, e.g. 0-2 (default 0)")
    p.add_argument(
        "--backend", choices=["local", "ray"], default="local", help="a round's seeds here or on Ray"
    )
    p.add_argument("--address", default=None, help="Ray cluster address (default: a local Ray)")
    p.add_argument("--jobs", type=int, default=None, help="local Ray CPUs")


def run(args: argparse.Namespace) -> int:
    """``navgame league``: print the payoff table's means and the strongest member."""
    if args.rounds < 0 or args.eval_episodes < 1:
        raise ValueError("--rounds must be >= 0 and --eval-episodes >= 1")
    summary = run_league(args)
    for m in summary["pool"]:
        print(f"  {m['mean_capture']:.3f}  {m['adversary']}  ({m['origin']})")
    s = summary["strongest"]
    print(
        f"strongest: {s['adversary']} (mean capture {s['mean_capture']:.3f} over ratios {summary['eval_speed_ratios']})"
    )
    return 0


COMMAND = Command(
    help=commands.LEAGUE.help,
    add_arguments=add_arguments,
    run=run,
    interrupted="interrupted; finished members are kept: run the same command again to resume",
)
