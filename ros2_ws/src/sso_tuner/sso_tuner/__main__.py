"""``python -m sso_tuner``: see ``sso_tuner.cli``."""

import sys

from colpitts_graph.interrupt import exit_on_interrupt, raise_on_interrupt

exit_on_interrupt("sso_tuner")  # while importing: no import traceback

from sso_tuner.cli import main  # noqa: E402

raise_on_interrupt()  # from here on the command's own one-line handling
sys.exit(main())
