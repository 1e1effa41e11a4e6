"""``python -m colpitts_slave [--ros-args ...]``: the slave node."""

from colpitts_graph.interrupt import exit_on_interrupt

exit_on_interrupt("colpitts_slave")  # until the program's own handling is in place: no import traceback

from colpitts_slave.slave_node import main  # noqa: E402

raise SystemExit(main())
