"""``python -m fwexp <command> [hydra overrides]``; the commands and the wrapper are in :mod:`fwexp.cli`."""
import sys

from fwexp.cli import main

if __name__ == "__main__":
    sys.exit(main())
