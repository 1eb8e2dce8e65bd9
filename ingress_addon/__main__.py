"""`python -m ingress_addon COMMAND ...`: the batch interface (see ingress_addon.cli)."""

import os
import sys

from .cli import main

if __name__ == "__main__":
    code = main()
    if "bpy" in sys.modules:
        # The bpy module's own teardown can crash (4.2.23: once a property with an update callback was
        # registered) or hang (4.5.17): the work is done and written, so leave without it.
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)
