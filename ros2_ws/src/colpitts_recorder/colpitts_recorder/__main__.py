"""``python -m colpitts_recorder DIR [options]``."""

import sys

from colpitts_graph.interrupt import exit_on_interrupt

# Until the recorder's own handling is in place: Ctrl-C is one line, not an import traceback. Also: started by
# the launcher, finish the bag (SIGTERM) if the launcher dies.
exit_on_interrupt("colpitts_recorder")

from colpitts_recorder.cli import main  # noqa: E402

sys.exit(main())
