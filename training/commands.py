"""The commands ``training`` adds to ``navgame``, as its ``navgame.commands`` entry points name them.

Each is a :class:`navgame.cli.LazyCommand`: the help line ``navgame --help`` shows and where the command is;
this module imports nothing else, so listing the commands imports no trainer (nor torch). The command's module
is imported when its command line is parsed.
"""

from __future__ import annotations

from navgame.cli import LazyCommand

__all__ = ["TRAIN_ADVERSARY", "LEAGUE", "CURVES", "DISTILL", "TRAIN_JOINT"]

TRAIN_ADVERSARY = LazyCommand("train PPO obstacles against a robot controller", "training.adversary:COMMAND")
"""``navgame train-adversary`` (:mod:`training.adversary`)."""

LEAGUE = LazyCommand(
    "grow a pool of adversaries by best responses against a robot (double-oracle style league)",
    "training.league:COMMAND",
)
"""``navgame league`` (:mod:`training.league`)."""

CURVES = LazyCommand(
    "learning curves of training runs across seeds (TensorBoard logs)", "training.curves:COMMAND"
)
"""``navgame curves`` (:mod:`training.curves`)."""

DISTILL = LazyCommand(
    "distil the red team's search into one joint adversary policy (DAgger)", "training.distill:COMMAND"
)
"""``navgame distill`` (:mod:`training.distill`)."""

TRAIN_JOINT = LazyCommand(
    "improve a joint adversary (navgame distill's) by PPO over a mix of robots and scenarios",
    "training.joint_ppo:COMMAND",
)
"""``navgame train-joint`` (:mod:`training.joint_ppo`)."""
