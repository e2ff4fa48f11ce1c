"""``python -m voxray``: the same as the ``voxray`` command."""

import sys

from .cli import main

sys.exit(main())
