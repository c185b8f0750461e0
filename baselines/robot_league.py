"""``navgame robot-league``: both sides learn, in turn: the league of :mod:`training.league` with a robot side.

Round ``r``, robot ``R_r`` (``R_0`` = ``--robot``, a ``navgame train-robot`` model): the pool plays ``R_r``;
``navgame train-adversary`` with ``--adversary-config`` trains a best response against ``R_r`` (warm-started by
imitating the pool's strongest scripted member against it unless the config trains a residual), into
``round-R/seed-S/``, and it joins the pool; then ``navgame train-robot`` with ``--robot-config`` trains the
robot's best response against its adversary mix plus every learned member of the pool, started from ``R_r``'s
weights (``init_model``: a fine-tune, not a fresh robot), into ``round-R/robot/``: ``R_{r+1}``. After the last
round the pool plays the final robot as well.

``payoff.csv`` has a row per (robot, member, ratio); ``league.json`` the robots with their worst cases, the pool
and the strongest member against the final robot (:func:`training.league.run_league`, which also resumes).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from baselines import commands
from baselines.robot_config import RobotTrainConfig
from baselines.train_robot import check_init_model
from baselines.train_robot import train_seed as train_robot_seed
from navgame.cli import Command
from training.adversary_config import TrainConfig
from training.config import ConfigError, split_specs
from training.league import (
    League,
    add_pool_arguments,
    check_reusable,
    eval_speed_ratios,
    print_summary,
    run_league,
)
from training.runs import command_line

__all__ = ["league_of", "add_arguments", "run", "COMMAND"]


def _robot_path(spec: str) -> str:
    """``ppo:PATH`` or ``PATH`` -> ``PATH`` (the robot league's robots are PPO models)."""
    path = spec.removeprefix("ppo:")
    if not path.endswith(".zip"):
        raise ValueError(f"--robot must be a PPO robot model (ppo:PATH/model.zip), got {spec!r}")
    return path


def _configs(args: argparse.Namespace, out: Path) -> tuple[TrainConfig, RobotTrainConfig]:
    try:
        adv = TrainConfig.layered(out, False, args.adversary_config, {})
        rob = RobotTrainConfig.layered(out, False, args.robot_config, {})
    except ConfigError as exc:
        raise ValueError(str(exc)) from exc
    changes: dict[str, Any] = {}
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


class RobotSide:
    """The robot's best response of a round: a fine-tune of the current robot against its mix and the learned
    members (a module-level class, so a league's robot side is picklable)."""

    def __init__(self, cfg: RobotTrainConfig) -> None:
        self.cfg = cfg

    def __call__(self, robot: str, learned: list[str], out: Path, command: str) -> str:
        mix = [*self.cfg.adversary_list(), *learned]
        cfg = self.cfg.replace(adversary=",".join(mix), init_model=_robot_path(robot))
        check_reusable(out, cfg)
        return f"ppo:{train_robot_seed(cfg.to_dict(), str(out), command)}"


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


def league_of(args: argparse.Namespace) -> League:
    """The :class:`~training.league.League` of ``navgame robot-league``'s arguments (everything is checked,
    the initial robot included, before any work)."""
    out = Path(args.out)
    ratios = eval_speed_ratios(args)
    adv, rob = _configs(args, out)
    robot = _robot_path(args.robot)
    check_init_model(rob.replace(init_model=robot))  # fails before any work, not after round 0's adversary
    return League(
        out=out,
        command=command_line("robot-league", args, _FLAGS),
        adversary=adv,
        pool=split_specs(args.pool),
        robot=f"ppo:{robot}",
        robot_response=RobotSide(rob),
        rounds=args.rounds,
        seeds=[args.seed],
        eval_speed_ratios=ratios,
        eval_episodes=args.eval_episodes,
    )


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
    p.add_argument("--seed", type=int, default=0, help="training seed of every best response (default 0)")


def run(args: argparse.Namespace) -> int:
    """``navgame robot-league``: print each robot's worst case and the strongest member."""
    print_summary(run_league(league_of(args)))
    return 0


COMMAND = Command(
    help=commands.ROBOT_LEAGUE.help,
    add_arguments=add_arguments,
    run=run,
    interrupted="interrupted; finished runs are kept: run the same command again to resume",
    simulates=True,
)
