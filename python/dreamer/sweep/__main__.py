"""`python -m dreamer.sweep` (see dreamer.sweep.cli)."""

import sys

from dreamer.sweep.cli import main

sys.exit(main(sys.argv[1:]))
