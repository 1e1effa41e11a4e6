"""``python -m colpitts_bringup [--duration 70] [--rate 1000] [--rtf 1] [--enable-at 20] ...``: run the graph."""

from colpitts_bringup.launcher import entry_point

raise SystemExit(entry_point())
