"""``python -m core`` / ``python -m plyteam.core``: the ``plyteam`` command."""

import sys

from .cli.main import main

sys.exit(main())
