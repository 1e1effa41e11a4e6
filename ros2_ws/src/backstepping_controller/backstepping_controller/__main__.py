"""``python -m backstepping_controller [--ros-args ...]``: the controller node."""

from backstepping_controller.controller_node import main

raise SystemExit(main())
