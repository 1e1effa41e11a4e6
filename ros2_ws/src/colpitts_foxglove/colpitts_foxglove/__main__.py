"""``python -m colpitts_foxglove [--ros-args -p port:=8765 -p host:=127.0.0.1 -p forward_rate_hz:=100.0
-p max_clients:=8]``."""

from colpitts_graph.interrupt import exit_on_interrupt

exit_on_interrupt("colpitts_foxglove")  # until the program's own handling is in place: no import traceback

from colpitts_foxglove.bridge_node import main  # noqa: E402

raise SystemExit(main())
