"""``python -m kkv_analysis ...``: the ``kkv`` command (:func:`kkv_analysis.cli.main`)."""

import sys

from kkv_analysis.cli import main

if __name__ == "__main__":
    sys.exit(main())
