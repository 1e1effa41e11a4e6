"""The tuner as a ROS 2 node: ``ros2 run sso_tuner tuner --ros-args -p algorithm:=sso -p push:=true``.

A one-shot job, not a server: at start-up it reads its parameters, runs one tuning (``sso_tuner.tuning``), logs
the result as one JSON line, optionally sets k1 and k3 on the controller in one ``SetParametersAtomically``
call (``sso_tuner.push``), and exits. Exit status: 0 done, 1 the push failed (the result is logged first),
2 a bad parameter. Staying up after the run would serve nothing: the result is in the log and, when pushed, in
the controller's parameters. The parameters are read-only for the same reason: they are read once.
"""

from __future__ import annotations

import json
import sys

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from colpitts_core.scenario import Scenario
from colpitts_graph.descriptors import declare_described
from colpitts_graph.node_support import before_ros
from colpitts_graph.params import ParameterServiceError, absolute_node_name
from sso_tuner.push import DEFAULT_TARGET, push_gains
from sso_tuner.tuning import ALGORITHMS, TuningSetup, result_record, tune

NODE_NAME = "sso_tuner"
PUSH_FAILED = 1
BAD_PARAMETER = 2
_MAX_INT = 2**31 - 1


# name -> (default, description, range or None)
PARAMETERS = {
    "algorithm": ("sso", f"Optimiser: {' or '.join(ALGORITHMS)}.", None),
    "seed": (0, "Seed of the run's numpy random generator.", (0, _MAX_INT)),
    "population": (50, "Population size (sharks or particles).", (2, 100_000)),
    "iterations": (30, "Iterations (SSO stages).", (1, 100_000)),
    "dt": (1e-3, "Step size h of the simulated scenario, s.", (1e-6, 1.0)),
    "t_final": (70.0, "Horizon t_f of the TSS, s.", (1e-3, 1e6)),
    "enable_at": (0.0, "Controller on from this time in the simulated scenario, s.", (0.0, 1e6)),
    "target": (DEFAULT_TARGET, "Controller node to push k1 and k3 to.", None),
    "push": (False, "Set k1 and k3 on the target in one SetParametersAtomically call after tuning.", None),
    "push_timeout": (10.0, "Seconds to wait for the target and for its answer.", (0.01, 3600.0)),
}


class TunerNode(Node):
    """Declares the tuning parameters; ``run_once()`` tunes, logs and optionally pushes."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        value = {
            name: declare_described(self, name, default, description, value_range=value_range)
            for name, (default, description, value_range) in PARAMETERS.items()
        }
        scenario = Scenario(dt=value["dt"], t_final=value["t_final"], enable_at=value["enable_at"])
        self.setup = TuningSetup(
            algorithm=value["algorithm"],
            seed=value["seed"],
            population=value["population"],
            iterations=value["iterations"],
            scenario=scenario,
        )
        self.target = absolute_node_name(value["target"])
        self.push = value["push"]
        self.push_timeout = value["push_timeout"]

    def run_once(self) -> int:
        """Tune, log the result, push if asked; the exit status."""
        setup = self.setup
        self.get_logger().info(
            f"tuning with {setup.algorithm.upper()}: seed {setup.seed}, population "
            f"{setup.population}, {setup.iterations} iterations, dt {setup.scenario.dt} s, "
            f"t_final {setup.scenario.t_final} s, controller on from {setup.scenario.enable_at} s"
        )
        record = result_record(setup, tune(setup))
        self.get_logger().info(
            f"k1 = {record['k1']:.6e}, k3 = {record['k3']:.6f}, TSS = {record['tss']:.10g} "
            f"({record['nfev']} evaluations, {record['wall_s']:.2f} s)"
        )
        self.get_logger().info(f"result: {json.dumps(record)}")
        if not self.push:
            return 0
        try:
            push_gains(self, target=self.target, k1=record["k1"], k3=record["k3"], timeout_s=self.push_timeout)
        except ParameterServiceError as error:
            self.get_logger().error(f"push to {self.target} failed: {error}")
            return PUSH_FAILED
        self.get_logger().info(f"pushed k1, k3 to {self.target}")
        return 0


def usage() -> str:
    """The ``--help`` text: the node's parameters, each with its default."""
    lines = [f"  {name} (default {default!r}): {description}" for name, (default, description, _) in PARAMETERS.items()]
    return (
        f"usage: {NODE_NAME} [--ros-args -p NAME:=VALUE ...]\n\n{__doc__.splitlines()[0]}\n\nparameters:\n"
        + "\n".join(lines)
    )


def main(args: list[str] | None = None) -> int:
    done = before_ros(args, prog=NODE_NAME, usage=usage)  # --help: before a 50-s tune starts
    if done is not None:
        return done
    rclpy.init(args=args)
    try:
        node = TunerNode()
    except (ValueError, ParameterException) as error:
        print(f"{NODE_NAME}: error: {error}", file=sys.stderr)
        rclpy.try_shutdown()
        return BAD_PARAMETER
    status = 0
    try:
        status = node.run_once()
    except (KeyboardInterrupt, ExternalShutdownException):
        status = 130
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return status


if __name__ == "__main__":
    sys.exit(main())
