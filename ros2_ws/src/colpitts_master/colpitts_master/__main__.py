"""``python -m colpitts_master [--ros-args ...]``: the master node."""

from colpitts_graph.interrupt import exit_on_interrupt

exit_on_interrupt("colpitts_master")  # until the program's own handling is in place: no import traceback

from colpitts_master.master_node import main  # noqa: E402

raise SystemExit(main())
