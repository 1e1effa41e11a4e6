"""A stand-in for the controller's parameter surface, for the parameter-command tests.

Declares the doubles k1, k2, k3 with descriptions and ranges and validates a set the way the controller must
(together, with ``colpitts_core.gains.check_gains``). Run as ``python tests/param_target_node.py [NODE_NAME]``.
"""

from __future__ import annotations

import sys

import rclpy
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter

from colpitts_core.gains import PAPER_GAINS, InvalidGainsError, check_gains, gain_ranges
from colpitts_core.model import PAPER_PARAMS

INITIAL_GAINS = {"k1": PAPER_GAINS.k1, "k2": PAPER_GAINS.k2, "k3": PAPER_GAINS.k3}
RANGES = gain_ranges(b=PAPER_PARAMS.b, k3_max=1.0e3)
DESCRIPTIONS = {
    "k1": f"first backstepping gain, 0 <= k1 < b = {PAPER_PARAMS.b}",
    "k2": "second backstepping gain, must be 0",
    "k3": "third backstepping gain, k3 >= 0",
}


class ParamTargetNode(Node):
    """Gains k1, k2, k3 as parameters; a set is accepted only if the resulting triple is admissible."""

    def __init__(self, node_name: str) -> None:
        super().__init__(node_name)
        for name, value in INITIAL_GAINS.items():
            low, high = RANGES[name]
            descriptor = ParameterDescriptor(
                description=DESCRIPTIONS[name],
                floating_point_range=[FloatingPointRange(from_value=low, to_value=high, step=0.0)],
            )
            self.declare_parameter(name, value, descriptor)
        self.add_on_set_parameters_callback(self.on_set_parameters)

    def on_set_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        # Validate the triple as it would be after the set, so that k1 and k3 can be changed together.
        gains = {name: self.get_parameter(name).value for name in INITIAL_GAINS}
        gains.update({p.name: p.value for p in parameters if p.name in gains})
        try:
            check_gains(gains["k1"], gains["k2"], gains["k3"], b=PAPER_PARAMS.b)
        except InvalidGainsError as error:
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)


def main(args: list[str] | None = None) -> None:
    rclpy.init(args=args)
    node_name = sys.argv[1] if len(sys.argv) > 1 else "param_target"
    node = ParamTargetNode(node_name)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
