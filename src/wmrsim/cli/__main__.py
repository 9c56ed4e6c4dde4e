"""``python -m wmrsim.cli``: the ``wmrsim`` program (:func:`wmrsim.cli.main`)."""

import sys

from . import main

sys.exit(main())
