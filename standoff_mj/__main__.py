"""``python -m standoff_mj`` is the ``standoff-mj`` command."""

import sys

from standoff_mj.app.entry import main

sys.exit(main())
