"""``python -m ftsmc.cli``: the ``ftsmc`` command."""

import sys

from . import main

sys.exit(main())
