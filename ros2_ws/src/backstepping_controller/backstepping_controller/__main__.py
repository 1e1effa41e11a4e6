"""``python -m backstepping_controller [--ros-args ...]``: the controller node."""

from colpitts_graph.interrupt import exit_on_interrupt

exit_on_interrupt("backstepping_controller")  # until the program's own handling is in place: no import traceback

from backstepping_controller.controller_node import main  # noqa: E402

raise SystemExit(main())
