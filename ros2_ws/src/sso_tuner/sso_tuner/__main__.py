"""``python -m sso_tuner``: see ``sso_tuner.cli``."""

import sys

from sso_tuner.cli import main

sys.exit(main())
