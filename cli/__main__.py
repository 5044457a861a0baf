"""``python -m cli``: the ``landslide-vv`` command."""

import sys

from cli.main import main

sys.exit(main())
