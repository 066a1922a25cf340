"""``python -m csac_arm.cli``: the ``csac-arm`` command."""

import sys

from . import main

sys.exit(main())
