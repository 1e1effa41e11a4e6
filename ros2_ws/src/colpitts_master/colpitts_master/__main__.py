"""``python -m colpitts_master [--ros-args ...]``: the master node."""

from colpitts_master.master_node import main

raise SystemExit(main())
