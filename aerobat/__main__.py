"""``python -m aerobat``: the ``aerobat`` command (:mod:`aerobat.cli`)."""

import sys

from aerobat.cli import main

sys.exit(main())
