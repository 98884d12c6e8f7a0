"""``python -m warpsph ...``: the ``warpsph`` command (:func:`warpsph.cli.main`)."""

import sys

from warpsph.cli import main

if __name__ == "__main__":
    sys.exit(main())
