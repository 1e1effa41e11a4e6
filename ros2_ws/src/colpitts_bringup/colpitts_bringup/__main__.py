"""``python -m colpitts_bringup [--duration 70] [--rate 1000] [--rtf 1] [--enable-at 20] ...``: run the graph."""

from colpitts_graph.interrupt import exit_on_interrupt

exit_on_interrupt(
    "colpitts_bringup", json_flag=True
)  # until the program's own handling is in place: no import traceback

from colpitts_bringup.launcher import entry_point  # noqa: E402

raise SystemExit(entry_point())
