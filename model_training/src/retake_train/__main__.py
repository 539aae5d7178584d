"""``python -m retake_train``: see :mod:`retake_train.cli`."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
