"""Hand tuned gains to a running controller over the standard parameter services (as ``ros2 param set`` does)."""

from __future__ import annotations

from rclpy.node import Node

from colpitts_graph.params import set_parameters_atomically, wait_for_node_parameters
from colpitts_graph.topics import CONTROLLER_NODE

DEFAULT_TARGET = f"/{CONTROLLER_NODE}"


def push_gains(node: Node, *, target: str, k1: float, k3: float, timeout_s: float) -> None:
    """Set k1 and k3 on ``target`` in one ``SetParametersAtomically`` call (both or neither are applied).

    Waits up to ``timeout_s`` for the node's parameter services, then up to ``timeout_s`` for the answer.

    Raises
    ------
    colpitts_graph.params.ParameterServiceError
        If the node is not there or does not answer in time; ``ParameterRejectedError`` (a subclass) with the
        node's reason if it refuses the values.
    """
    wait_for_node_parameters(node, target=target, timeout_s=timeout_s)
    set_parameters_atomically(node, target=target, values={"k1": float(k1), "k3": float(k3)}, timeout_s=timeout_s)
