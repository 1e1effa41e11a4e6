"""``python -m colpitts_analysis COMMAND BAG [options]``."""

import sys

from colpitts_analysis.cli import main

sys.exit(main())
