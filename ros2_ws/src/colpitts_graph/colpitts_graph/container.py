"""``python -m colpitts_graph.container MODULE:CLASS ... [--ros-args ...]``: several nodes in one process.

A node container in the sense of ROS 2 component containers: each ``MODULE:CLASS``
names a ``Node`` subclass that is constructed with no arguments (its own name,
parameters, services and topics), and all of them are spun by one loop
(``colpitts_graph.spinner``) in this process. The nodes exchange their
messages over the same DDS topics as separate processes would, delivered
intra-process by the middleware, and do not know that they share a process.
``--ros-args`` apply to every node, so per-node parameters go in a
``--params-file`` keyed by node name. The exit status is ``spin_nodes``'s: 0, 1 after
a fault, 2 for a bad parameter or a class that cannot be loaded.
"""

from __future__ import annotations

import importlib
import sys

from colpitts_graph.interrupt import exit_on_interrupt

if __name__ == "__main__":
    exit_on_interrupt("colpitts_graph.container")  # until spin_nodes() handles signals: no import traceback

from rclpy.node import Node
from rclpy.utilities import remove_ros_args

from colpitts_graph.node_support import BAD_PARAMETER_EXIT_STATUS, help_requested, spin_nodes

PROG = "colpitts_graph.container"


class ComponentError(ValueError):
    """A ``MODULE:CLASS`` that does not name a Node subclass; the message says why."""


def load_node_class(spec: str) -> type[Node]:
    """The Node subclass that ``spec`` (``package.module:Class``) names."""
    module_name, _, class_name = spec.partition(":")
    if not module_name or not class_name:
        raise ComponentError(f"a component is MODULE:CLASS, got {spec!r}")
    try:
        module = importlib.import_module(module_name)
    except ImportError as error:
        raise ComponentError(f"cannot import {module_name!r} for {spec!r}: {error}") from None
    node_class = getattr(module, class_name, None)
    if not (isinstance(node_class, type) and issubclass(node_class, Node)):
        raise ComponentError(f"{spec!r} is not a rclpy Node subclass")
    return node_class


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv if argv is None else argv
    specs = remove_ros_args(argv)[1:]
    if help_requested(argv):
        print(f"usage: {PROG} MODULE:CLASS [MODULE:CLASS ...] [--ros-args ...]\n\n{__doc__.split(chr(10) * 2)[1]}")
        return 0
    try:
        if not specs:
            raise ComponentError("name at least one component, MODULE:CLASS")
        node_classes = [load_node_class(spec) for spec in specs]
    except ComponentError as error:
        print(f"{PROG}: error: {error}", file=sys.stderr)
        return BAD_PARAMETER_EXIT_STATUS
    return spin_nodes(node_classes, argv)


if __name__ == "__main__":
    raise SystemExit(main())
