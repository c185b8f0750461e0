"""``python -m navgame.cli``: the same as the ``navgame`` command."""

import sys

from navgame.cli import main

sys.exit(main())
