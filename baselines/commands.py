"""The commands ``baselines`` adds to ``navgame``, as its ``navgame.commands`` entry points name them.

Each is a :class:`navgame.cli.LazyCommand`: the help line ``navgame --help`` shows and where the command is;
this module imports nothing else, so listing the commands imports no trainer (nor torch). The command's module
is imported when its command line is parsed.
"""

from __future__ import annotations

from navgame.cli import LazyCommand

__all__ = ["TRAIN_ROBOT", "ROBOT_LEAGUE"]

TRAIN_ROBOT = LazyCommand(
    "train the PPO robot baseline against scripted or learned obstacles", "baselines.train_robot:COMMAND"
)
"""``navgame train-robot`` (:mod:`baselines.train_robot`)."""

ROBOT_LEAGUE = LazyCommand(
    "alternate adversary and robot best responses (a league where both sides learn)",
    "baselines.robot_league:COMMAND",
)
"""``navgame robot-league`` (:mod:`baselines.robot_league`)."""
