"""``python -m sitl``: run the simulated rover until SIGINT/SIGTERM."""

import sys

from sitl.cli import main

sys.exit(main())
