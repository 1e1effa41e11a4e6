"""``python -m colpitts_recorder DIR [options]``."""

import sys

from colpitts_recorder.cli import main

sys.exit(main())
