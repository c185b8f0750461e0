"""``navgame render``."""

from navgame.cli import Command
from navgame.viz.render import add_arguments, run

COMMAND = Command(help="", add_arguments=add_arguments, run=run)
