"""The league: a pool of adversaries grown by best responses, against a fixed robot or one that learns too.

Round ``r`` against robot ``R_r`` (``R_0`` = ``--robot``; the scenario's controller when none is given):

1. **payoff**: every member of the pool (the scripted starters of ``--pool`` and each learned member) plays
   ``R_r`` on the held-out starts (seeds ``EVAL_SEED + e``) at the evaluation ratios;
2. **the adversaries' best response**: one PPO run per training seed against ``R_r``, warm-started by
   imitating the pool's strongest scripted member against ``R_r`` (a config with ``base`` trains residuals on
   that base instead, without the warm start), into ``round-R/seed-S/``; each joins the pool;
3. **the robot's best response**, when the league has a robot side (``navgame robot-league``): a robot trained
   against its mix plus every learned member, into ``round-R/robot/``: ``R_{r+1}``.

This is double-oracle style: a payoff table over the pool, best responses against its current opponent.
After the last round the pool plays the final robot. A robot's *worst case* is its lowest mean capture rate
(over the evaluation ratios) over the pool's members: the robust score its best response should raise; the
*strongest* member is the one with the lowest mean capture against the final robot.

``navgame league`` (this module: the robot is fixed, a round's several seeds run in turn, ``--jobs`` at a time
or as Ray tasks) and ``navgame robot-league`` (:mod:`baselines.robot_league`, which adds the robot side) are
this one loop, :func:`run_league`. Outputs in ``--out DIR``: ``round-R/`` (the training runs), ``payoff.csv``
(robot x member x ratio: capture, collision and timeout rates with the capture rate's Wilson interval;
rewritten after every round) and ``league.json`` (the robots with their worst cases, the pool, the strongest
member, the command). Rerunning the same command resumes: finished training runs are reused (a run made with
other settings is an error, not reused), interrupted ones resume from their checkpoints, and the
(deterministic) evaluations are rerun.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from navgame.bench.files import atomic_write, check_writable
from navgame.cli import Command
from navgame.game import scenarios
from training import commands
from training.adversary import train_seed
from training.adversary_config import TrainConfig
from training.config import ConfigError, FormerFlag, PPOConfig, config_diff, split_specs
from training.evaluate import EvalResult, evaluate_adversary
from training.runs import command_line
from training.seeds import parse_seeds, run_seeds

__all__ = [
    "Member",
    "League",
    "RobotResponse",
    "add_pool_arguments",
    "check_reusable",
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
    "robot,adversary,origin,speed_ratio,episodes,capture_rate,capture_lo,capture_hi,collision_rate,"
    "timeout_rate"
)
"""The columns of ``payoff.csv`` (:func:`payoff_lines`)."""


def payoff_lines(robot: str, pool: list[Member]) -> list[str]:
    """One CSV line (:data:`PAYOFF_HEADER`'s columns) per evaluated member and ratio against ``robot``: rates
    with the capture rate's Wilson interval."""
    rows = []
    for m in pool:
        assert m.results is not None
        for r, res in m.results.items():
            lo, hi = res.capture_ci
            rows.append(
                f"{robot},{m.spec},{m.origin},{r:g},{res.episodes},{res.capture_rate:.4f},{lo:.4f},"
                f"{hi:.4f},{res.collision_rate:.4f},{res.timeout_rate:.4f}"
            )
    return rows


def check_reusable(run: Path, cfg: PPOConfig) -> None:
    """A finished or interrupted run in ``run`` must have been trained with ``cfg``: else a one-line error (a
    rerun with other settings or another robot would silently keep stale rounds)."""
    saved = run / "config.json"
    if not saved.is_file():
        return
    diff = config_diff(type(cfg).from_json(saved), cfg)
    if diff:
        keys = ", ".join(f"{k} ({a!r} -> {b!r})" for k, (a, b) in sorted(diff.items()))
        raise ValueError(
            f"{run} was trained with other settings: {keys}; rerun with the league's own arguments, or use "
            "another --out"
        )


RobotResponse = Callable[[str, list[str], Path, str], str]
"""The robot side: ``(robot, learned members' specs, run directory, command) -> the new robot's spec``, the
robot's best response against its mix and the learned members (trained, resumed or reused in the directory)."""


@dataclass
class League:
    """What :func:`run_league` runs: the robot, the pool's starters, the two sides' training and the payoff's
    evaluation."""

    out: Path
    command: str
    """The command line, recorded in ``league.json`` and in each training run."""
    adversary: TrainConfig
    """The adversaries' best response (its ``robot`` and ``seed`` are set each round)."""
    pool: list[str]
    """The scripted starters."""
    robot: str | None = None
    """The initial robot (``None``: the scenario's controller)."""
    robot_response: RobotResponse | None = None
    """The robot side (``None``: the robot is fixed)."""
    rounds: int = 1
    seeds: Sequence[int] = (0,)
    """The adversaries' training seeds per round."""
    eval_speed_ratios: list[float] = field(default_factory=lambda: [2.0, 3.0, 4.0])
    eval_episodes: int = 100
    backend: str = "local"
    address: str | None = None
    jobs: int | None = None


def run_league(lg: League) -> dict[str, Any]:
    """Run (or resume) the league; writes ``payoff.csv`` (after every round) and ``league.json``, whose content
    it returns."""
    out = lg.out
    check_writable(out)
    if lg.rounds < 0 or lg.eval_episodes < 1:
        raise ValueError("--rounds must be >= 0 and --eval-episodes >= 1")
    pool = [Member(s, "scripted") for s in lg.pool]
    if not pool:
        raise ValueError(
            "--pool needs at least one scripted adversary to start from, e.g. intercept,cupguard"
        )
    adv = lg.adversary
    scenario, horizon, ratios = adv.scenario, adv.horizon, lg.eval_speed_ratios
    out.mkdir(parents=True, exist_ok=True)
    played: dict[tuple[str, str], dict[float, EvalResult]] = {}

    def label(robot: str | None) -> str:
        return robot if robot is not None else scenarios.make(scenario).controller

    def play(robot: str | None, members: list[Member]) -> list[Member]:
        """``members`` with their results against ``robot`` (each pair evaluated once)."""
        got = [Member(m.spec, m.origin, played.get((label(robot), m.spec))) for m in members]
        evaluate_pool(got, robot, scenario, ratios, lg.eval_episodes, horizon)
        played.update({(label(robot), m.spec): m.results for m in got if m.results is not None})
        return got

    robots: list[dict[str, Any]] = []
    lines: list[str] = []

    def score(robot: str | None, origin: str, results: list[Member]) -> None:
        lines.extend(payoff_lines(label(robot), results))
        robots.append(
            {"robot": label(robot), "origin": origin, "worst_case": min(m.mean_capture for m in results)}
        )

    def write_payoff(robot: str | None) -> None:
        current = payoff_lines(label(robot), play(robot, pool))
        atomic_write(out / "payoff.csv", "\n".join([PAYOFF_HEADER, *lines, *current]) + "\n")

    robot, origin = lg.robot, "initial"
    for rnd in range(lg.rounds):
        sub = out / f"round-{rnd}"
        vs_robot = play(robot, pool)
        scripted = min((m for m in vs_robot if m.origin == "scripted"), key=lambda m: m.mean_capture)
        warm = {"imitate": scripted.spec} if adv.base is None else {}
        against = {"robot": robot} if robot is not None else {}
        tasks = []
        for sd in lg.seeds:
            cfg = adv.replace(seed=sd, **against, **warm)
            if (sub / "adversary").is_dir() and not (sub / f"seed-{sd}").exists():
                raise ValueError(
                    f"{sub / 'adversary'} is a round of the former layout: rename it to {sub / f'seed-{sd}'} "
                    "to reuse it"
                )
            check_reusable(sub / f"seed-{sd}", cfg)
            tasks.append((cfg.to_dict(), str(sub / f"seed-{sd}"), f"{lg.command}  # round {rnd}, seed {sd}"))
        done = run_seeds(train_seed, lg.seeds, tasks, lg.backend, lg.address, lg.jobs)
        new = [Member(f"ppo:{done[sd]}", f"round {rnd} seed {sd}") for sd in lg.seeds]
        pool += new
        if lg.robot_response is not None:
            score(robot, origin, vs_robot + play(robot, new))
            learned = [m.spec for m in pool if m.origin != "scripted"]
            robot = lg.robot_response(
                label(robot), learned, sub / "robot", f"{lg.command}  # round {rnd}, robot"
            )
            origin = f"round {rnd}"
        write_payoff(robot)
    final = play(robot, pool)
    score(robot, origin, final)
    atomic_write(out / "payoff.csv", "\n".join([PAYOFF_HEADER, *lines]) + "\n")
    strongest = min(final, key=lambda m: m.mean_capture)
    summary = {
        "command": lg.command,
        "scenario": scenario,
        "eval_speed_ratios": ratios,
        "eval_seeds": f"{EVAL_SEED}..{EVAL_SEED + lg.eval_episodes - 1}",
        "horizon": horizon,
        "robots": robots,
        "pool": [{"adversary": m.spec, "origin": m.origin, "mean_capture": m.mean_capture} for m in final],
        "strongest": {
            "adversary": strongest.spec,
            "origin": strongest.origin,
            "mean_capture": strongest.mean_capture,
        },
    }
    atomic_write(out / "league.json", json.dumps(summary, indent=2) + "\n")
    return summary


def add_pool_arguments(p: argparse.ArgumentParser, pool: str, ratios: str) -> None:
    """``--pool`` (the scripted starters), ``--rounds``, ``--eval-speed-ratios`` and ``--eval-episodes`` (the
    held-out payoff evaluation) of a league command, with its defaults."""
    p.add_argument("--pool", default=pool, help=f"scripted adversaries to start from (default {pool})")
    p.add_argument("--rounds", type=int, default=1, help="best-response rounds (default 1)")
    p.add_argument("--eval-speed-ratios", default=ratios, help=f"evaluation speed ratios (default {ratios})")
    p.add_argument("--eval-ratios", dest="eval_speed_ratios", action=FormerFlag, help=argparse.SUPPRESS)
    p.add_argument("--eval-episodes", type=int, default=100, help="held-out starts per ratio (default 100)")


def eval_speed_ratios(args: argparse.Namespace) -> list[float]:
    """``--eval-speed-ratios`` as numbers (a one-line error for a bad list)."""
    try:
        return [float(x) for x in str(args.eval_speed_ratios).split(",")]
    except ValueError:
        raise ValueError(
            f"--eval-speed-ratios must be comma-separated numbers, e.g. 2,3,4; got {args.eval_speed_ratios!r}"
        ) from None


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


def league_of(args: argparse.Namespace) -> League:
    """The :class:`League` of ``navgame league``'s arguments: the robot fixed; the adversaries' curriculum, when
    the config sets none, the range of the evaluation ratios."""
    ratios = eval_speed_ratios(args)
    out = Path(args.out)
    flags = {"scenario": args.scenario, "robot": args.robot, "timesteps": args.timesteps}
    try:
        adv = TrainConfig.layered(out, False, args.config, {k: v for k, v in flags.items() if v is not None})
    except ConfigError as exc:
        raise ValueError(str(exc)) from exc
    if adv.ratio_range is None and adv.speed_ratios is None:
        adv = adv.replace(ratio_range=[min(ratios), max(ratios)])
    return League(
        out=out,
        command=command_line("league", args, _FLAGS),
        adversary=adv,
        pool=split_specs(args.pool),
        robot=adv.robot or None,
        rounds=args.rounds,
        seeds=parse_seeds(args.seeds),
        eval_speed_ratios=ratios,
        eval_episodes=args.eval_episodes,
        backend=args.backend,
        address=args.address,
        jobs=args.jobs,
    )


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``navgame league``."""
    p.add_argument("--out", required=True, help="league directory (round-R/, payoff.csv, league.json)")
    p.add_argument(
        "--robot", default=None, help="the robot to beat, a controller spec (default: the scenario's)"
    )
    p.add_argument("--scenario", default=None, help="scenario (default swarm4)")
    p.add_argument("--config", default=None, help="TOML of TrainConfig keys for every member's training")
    p.add_argument("--timesteps", type=int, default=None, help="timesteps of each best response")
    add_pool_arguments(p, "intercept,hugguard,cupguard,guard", "1.5,2,3,4,6")
    p.add_argument("--seeds", default="0", help="training seeds per round, e.g. 0-2 (default 0)")
    p.add_argument(
        "--backend", choices=["local", "ray"], default="local", help="a round's seeds here or on Ray"
    )
    p.add_argument("--address", default=None, help="Ray cluster address (default: a local Ray)")
    p.add_argument(
        "--jobs", type=int, default=None, help="seeds at once (local worker processes, or Ray CPUs)"
    )


def print_summary(summary: dict[str, Any]) -> None:
    """Each robot's worst case, the pool's mean capture against the final robot, and the strongest member."""
    for r in summary["robots"]:
        print(f"worst-case capture {r['worst_case']:.3f}  {r['robot']}  ({r['origin']})")
    print("against the final robot:")
    for m in summary["pool"]:
        print(f"  {m['mean_capture']:.3f}  {m['adversary']}  ({m['origin']})")
    s = summary["strongest"]
    print(
        f"strongest: {s['adversary']} (mean capture {s['mean_capture']:.3f} over ratios "
        f"{summary['eval_speed_ratios']})"
    )


def run(args: argparse.Namespace) -> int:
    """``navgame league``: print the payoff table's means and the strongest member."""
    print_summary(run_league(league_of(args)))
    return 0


COMMAND = Command(
    help=commands.LEAGUE.help,
    add_arguments=add_arguments,
    run=run,
    interrupted="interrupted; finished members are kept: run the same command again to resume",
    simulates=True,
)
