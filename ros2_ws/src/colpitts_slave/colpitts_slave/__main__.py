"""``python -m colpitts_slave [--ros-args ...]``: the slave node."""

from colpitts_slave.slave_node import main

raise SystemExit(main())
