"""``python -m aero_bench``: the ``aero-bench`` command."""

import sys

from aero_bench.cli import main

sys.exit(main())
