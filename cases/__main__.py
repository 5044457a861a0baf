"""``python -m cases``: the ``landslide-vv`` command."""

import sys

from cases.cli import main

sys.exit(main())
