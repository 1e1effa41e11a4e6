"""The standard parameter services of a ring node, made so that ``ros2 param load`` of the node's own dump applies
cleanly and the values of one request take effect together.

``ros2 param load NODE FILE`` sends every parameter of the file in one ``set_parameters`` request (the non-atomic
service), and rclpy's service sets each of them on its own. Loading a ``ros2 param dump`` of the controller so
reported three failures, its read-only ``rate_hz`` and ``min_subscribers`` and rclpy's own
``start_type_description_service``, although the file gives them the values they have; and it validated and applied
k1, k2 and k3 one at a time (three updates, three parameter events at one step). ``RingParameterService`` keeps
rclpy's services and replaces the handling of ``set_parameters`` only:

- a read-only parameter given the value it has succeeds ("read-only; unchanged") and is not set; any other value
  is refused as before (rclpy's reason);
- the other parameters of the request are set in one ``set_parameters_atomically``: the node's callbacks see them
  together (one check of the gains, one update, one parameter event). If that set is refused, each is set on its
  own, so that the results say which one failed and the others are applied, as rclpy's service would.
"""

from __future__ import annotations

from rcl_interfaces.msg import SetParametersResult
from rcl_interfaces.srv import SetParameters
from rclpy.exceptions import ParameterNotDeclaredException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_service import ParameterService

UNCHANGED_REASON = "read-only; unchanged"


def _is_unchanged_read_only(node: Node, parameter: Parameter) -> bool:
    return (
        node.has_parameter(parameter.name)
        and node.describe_parameter(parameter.name).read_only
        and node.get_parameter(parameter.name).get_parameter_value() == parameter.get_parameter_value()
    )


def _set_atomically(node: Node, parameters: list[Parameter]) -> SetParametersResult:
    try:
        return node.set_parameters_atomically(parameters)
    except ParameterNotDeclaredException as error:
        return SetParametersResult(successful=False, reason=str(error))


class RingParameterService(ParameterService):
    """rclpy's parameter services for ``node`` (made with ``start_parameter_services=False``), with the
    ``set_parameters`` handling described in the module docstring."""

    def _set_parameters_callback(
        self, request: SetParameters.Request, response: SetParameters.Response
    ) -> SetParameters.Response:
        node = self._get_node()
        parameters = [Parameter.from_parameter_msg(p) for p in request.parameters]
        unchanged = [_is_unchanged_read_only(node, p) for p in parameters]
        to_set = [p for p, same in zip(parameters, unchanged, strict=True) if not same]
        together = _set_atomically(node, to_set) if to_set else SetParametersResult(successful=True)
        if together.successful:
            set_results = iter([together] * len(to_set))
        else:
            set_results = iter([_set_atomically(node, [p]) for p in to_set])
        unchanged_result = SetParametersResult(successful=True, reason=UNCHANGED_REASON)
        response.results = [unchanged_result if same else next(set_results) for same in unchanged]
        return response
