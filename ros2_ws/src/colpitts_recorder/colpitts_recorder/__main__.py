"""``python -m colpitts_recorder DIR [options]``."""

import sys

from colpitts_graph.interrupt import exit_with_parent

exit_with_parent()  # started by the launcher: finish the bag (SIGTERM) if the launcher dies

from colpitts_recorder.cli import main  # noqa: E402

sys.exit(main())
