"""`python -m ingress_addon COMMAND ...`: the batch interface (see ingress_addon.cli)."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
