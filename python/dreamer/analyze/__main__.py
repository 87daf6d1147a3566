"""`python -m dreamer.analyze` (see dreamer.analyze.cli)."""

from dreamer.analyze.cli import main

main()
