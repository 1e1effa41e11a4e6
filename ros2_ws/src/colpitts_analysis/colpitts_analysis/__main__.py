"""``python -m colpitts_analysis COMMAND BAG [options]``."""

import sys

from colpitts_graph.interrupt import exit_on_interrupt, raise_on_interrupt

exit_on_interrupt("colpitts_analysis")  # while importing: no import traceback

from colpitts_analysis.cli import main  # noqa: E402

raise_on_interrupt()  # from here on the command's own one-line handling
sys.exit(main())
