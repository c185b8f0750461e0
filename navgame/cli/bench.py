"""``navgame bench``."""

from navgame.bench.sweep import add_arguments, run
from navgame.cli import Command

COMMAND = Command(help="", add_arguments=add_arguments, run=run)
