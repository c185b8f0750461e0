"""``navgame robot-league``: both sides learn, in turn: adversary best responses against the robot, then the
robot's best response against the grown pool (the league of ``navgame league`` with a learning robot).

Round ``r``, robot ``R_r`` (``R_0`` = ``--robot``, a ``navgame train-robot`` model):

1. **adversary best response**: ``navgame train-adversary`` with ``--adversary-config`` against ``ppo:R_r``
   (warm-started by imitating the pool's strongest scripted member against ``R_r`` unless the config trains a
   residual), into ``round-R/adversary/``; it joins the pool;
2. **payoff**: every member of the pool (the scripted starters of ``--pool``, each learned member, the new
   one included) plays ``R_r`` on the held-out starts at ``--eval-speed-ratios``;
3. **robot best response**: ``navgame train-robot`` with ``--robot-config``, its adversary mix plus every
   learned member of the pool, started from ``R_r``'s weights (``init_model``: a fine-tune, not a fresh
   robot), into ``round-R/robot/``: ``R_{r+1}``.

After the last round the pool plays the final robot as well. ``payoff.csv`` has a row per (robot, member,
ratio) with the capture, collision and timeout rates and the capture rate's Wilson interval; ``league.json``
the robots, the pool, each robot's *worst case* (its lowest mean capture rate over the pool's members: the
robust score a robot best response should raise) and the strongest member against the final robot. Rerunning
the same command resumes: finished training runs are reused (a run made with other settings is an error, not
reused), an interrupted one resumes from its checkpoints, and the (deterministic) evaluations are rerun.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from baselines import commands
from baselines.robot_config import RobotTrainConfig
from baselines.train_robot import check_init_model
from baselines.train_robot import train_seed as train_robot_seed
from navgame.bench.files import atomic_write, check_writable
from navgame.cli import Command
from training.adversary import train_seed as train_adversary_seed
from training.adversary_config import TrainConfig
from training.config import ConfigError, config_diff, split_specs
from training.league import EVAL_SEED, PAYOFF_HEADER, Member, add_pool_arguments, evaluate_pool, payoff_lines
from training.runs import command_line

__all__ = ["run_robot_league", "add_arguments", "run", "COMMAND"]


def _robot_path(spec: str) -> str:
    """``ppo:PATH`` or ``PATH`` -> ``PATH`` (the robot league's robots are PPO models)."""
    path = spec[4:] if spec.startswith("ppo:") else spec
    if not path.endswith(".zip"):
        raise ValueError(f"--robot must be a PPO robot model (ppo:PATH/model.zip), got {spec!r}")
    return path


def _configs(args: argparse.Namespace, out: Path) -> tuple[TrainConfig, RobotTrainConfig]:
    try:
        adv = TrainConfig.layered(out, False, args.adversary_config, {})
        rob = RobotTrainConfig.layered(out, False, args.robot_config, {})
    except ConfigError as exc:
        raise ValueError(str(exc)) from exc
    changes: dict[str, Any] = {"seed": args.seed}
    if args.adversary_timesteps is not None:
        changes["timesteps"] = args.adversary_timesteps
    adv = adv.replace(**changes)
    rchanges: dict[str, Any] = {"seed": args.seed, "eval_episodes": 0}  # the league evaluates the robots
    if args.robot_timesteps is not None:
        rchanges["timesteps"] = args.robot_timesteps
    rob = rob.replace(**rchanges)
    if rob.scenario_list() != [adv.scenario]:
        raise ValueError(
            f"the robot config trains on {rob.scenario_list()}, the adversary config on {adv.scenario!r}: the "
            "league's learned adversaries play one scenario, so give both configs the same single scenario"
        )
    return adv, rob


def _reusable(run: Path, cfg: TrainConfig | RobotTrainConfig) -> None:
    """A finished or interrupted run in ``run`` must have been trained with ``cfg``: else a one-line error (a
    rerun with other configs or another ``--robot`` would silently keep stale rounds)."""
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


def run_robot_league(args: argparse.Namespace) -> dict[str, Any]:
    """Run (or resume) the robot league of ``args``; returns the ``league.json`` content."""
    out = Path(args.out)
    check_writable(out)
    ratios = [float(x) for x in args.eval_speed_ratios.split(",")]
    adv_cfg, rob_cfg = _configs(args, out)
    robot = _robot_path(args.robot)
    check_init_model(
        rob_cfg.replace(init_model=robot)
    )  # fails before any work, not after round 0's adversary
    pool = [Member(s.strip(), "scripted") for s in split_specs(args.pool)]
    if not pool:
        raise ValueError("--pool needs at least one scripted adversary to start from, e.g. cupguard,widecup")
    out.mkdir(parents=True, exist_ok=True)
    scenario, horizon = adv_cfg.scenario, adv_cfg.horizon
    robots: list[dict[str, Any]] = []
    lines: list[str] = []

    def play(rob: str, members: list[Member]) -> list[Member]:
        """``members``' results against robot ``rob`` (fresh copies, evaluated on the held-out starts)."""
        got = [Member(m.spec, m.origin) for m in members]
        evaluate_pool(got, f"ppo:{rob}", scenario, ratios, args.eval_episodes, horizon)
        return got

    def score(rob: str, origin: str, results: list[Member]) -> None:
        """Record robot ``rob``'s payoff lines and its worst case over ``results``."""
        lines.extend(f"ppo:{rob},{line}" for line in payoff_lines(results))
        robots.append(
            {"robot": f"ppo:{rob}", "origin": origin, "worst_case": min(m.mean_capture for m in results)}
        )

    origin = "initial"
    for rnd in range(args.rounds):
        sub = out / f"round-{rnd}"
        # 1. the adversaries' best response against the current robot, warm-started from the strongest
        #    scripted member against it (a residual config starts at its base instead)
        vs_robot = play(robot, pool)
        scripted = min((m for m in vs_robot if m.origin == "scripted"), key=lambda m: m.mean_capture)
        warm = {"imitate": scripted.spec} if adv_cfg.base is None else {}
        acfg = adv_cfg.replace(robot=f"ppo:{robot}", **warm)
        _reusable(sub / "adversary", acfg)
        cmd = f"{_command(args)}  # round {rnd}, adversary"
        member = Member(
            f"ppo:{train_adversary_seed(acfg.to_dict(), str(sub / 'adversary'), cmd)}", f"round {rnd}"
        )
        pool.append(member)
        # 2. the robot's payoff against the whole pool, its own best response included
        score(robot, origin, vs_robot + play(robot, [member]))
        # 3. the robot's best response against its mix and every learned member, from the current weights
        learned = [m.spec for m in pool if m.origin != "scripted"]
        rcfg = rob_cfg.replace(adversary=",".join([*rob_cfg.adversary_list(), *learned]), init_model=robot)
        _reusable(sub / "robot", rcfg)
        cmd = f"{_command(args)}  # round {rnd}, robot"
        robot, origin = train_robot_seed(rcfg.to_dict(), str(sub / "robot"), cmd), f"round {rnd}"
    final = play(robot, pool)
    score(robot, origin, final)
    atomic_write(out / "payoff.csv", "\n".join(["robot," + PAYOFF_HEADER, *lines]) + "\n")
    strongest = min(final, key=lambda m: m.mean_capture)
    summary = {
        "command": _command(args),
        "scenario": scenario,
        "eval_speed_ratios": ratios,
        "eval_seeds": f"{EVAL_SEED}..{EVAL_SEED + args.eval_episodes - 1}",
        "horizon": horizon,
        "robots": robots,
        "pool": [m.spec for m in pool],
        "strongest_vs_final_robot": {
            "adversary": strongest.spec,
            "origin": strongest.origin,
            "mean_capture": strongest.mean_capture,
        },
    }
    atomic_write(out / "league.json", json.dumps(summary, indent=2) + "\n")
    return summary


_FLAGS = (
    "robot",
    "robot_config",
    "adversary_config",
    "robot_timesteps",
    "adversary_timesteps",
    "pool",
    "rounds",
    "seed",
    "eval_speed_ratios",
    "eval_episodes",
)


def _command(args: argparse.Namespace) -> str:
    return command_line("robot-league", args, _FLAGS)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``navgame robot-league``."""
    p.add_argument("--out", required=True, help="league directory (round-R/, payoff.csv, league.json)")
    p.add_argument(
        "--robot", required=True, help="the initial robot: ppo:PATH/model.zip (a train-robot model)"
    )
    p.add_argument(
        "--robot-config", required=True, help="TOML of RobotTrainConfig keys for the robot's best responses"
    )
    p.add_argument(
        "--adversary-config",
        required=True,
        help="TOML of TrainConfig keys for the adversaries' best responses",
    )
    p.add_argument(
        "--robot-timesteps", type=int, default=None, help="robot-steps of each robot best response"
    )
    p.add_argument(
        "--adversary-timesteps", type=int, default=None, help="agent-steps of each adversary best response"
    )
    add_pool_arguments(p, "cupguard,widecup,cage", "2,3,4")
    p.add_argument("--rounds", type=int, default=1, help="rounds of adversary then robot (default 1)")
    p.add_argument("--seed", type=int, default=0, help="training seed of every best response (default 0)")


def run(args: argparse.Namespace) -> int:
    """``navgame robot-league``: print each robot's worst case and the strongest member."""
    if args.rounds < 0 or args.eval_episodes < 1:
        raise ValueError("--rounds must be >= 0 and --eval-episodes >= 1")
    summary = run_robot_league(args)
    for r in summary["robots"]:
        print(f"  worst-case capture {r['worst_case']:.3f}  {r['robot']}  ({r['origin']})")
    s = summary["strongest_vs_final_robot"]
    print(f"strongest against the final robot: {s['adversary']} (mean capture {s['mean_capture']:.3f})")
    return 0


COMMAND = Command(
    help=commands.ROBOT_LEAGUE.help,
    add_arguments=add_arguments,
    run=run,
    interrupted="interrupted; finished runs are kept: run the same command again to resume",
)
