"""``python -m runtime``: the ``rotplate`` command line (:mod:`runtime.cli.main`)."""
import sys

from .cli.main import main

if __name__ == "__main__":
    sys.exit(main())
