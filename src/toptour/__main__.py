"""``python -m toptour ...`` is the ``toptour`` command (see :mod:`toptour.cli`)."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
