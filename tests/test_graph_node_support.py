"""colpitts_graph.node_support in this process: fault messages, the foreign-publisher guard, parameter checks,
run_parameters, steady timers, the program's name."""

from __future__ import annotations

import importlib.machinery
import math
import sys
import time
import types

import pytest
from in_process import spin_until
from rcl_interfaces.msg import ParameterEvent
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Int64

from colpitts_graph.node_support import (
    ForeignPublisherError,
    NonFiniteError,
    PublisherGuard,
    check_finite,
    check_overrides_declared,
    program_name,
    publish_run_parameters,
    steady_timer,
)
from colpitts_graph.spinner import Spinner
from colpitts_graph.topics import RING_QOS, RUN_PARAMETERS_QOS

pytestmark = pytest.mark.ros


def test_a_non_finite_value_blames_the_node_or_the_source_it_came_from(context):
    node = Node("controller_under_test", namespace="/lab")
    try:
        check_finite(node, "slave state", 3, (1.0, 2.0, 3.0))  # finite: nothing to say
        with pytest.raises(NonFiniteError) as computed:
            check_finite(node, "control input", 7, (math.inf,))
        with pytest.raises(NonFiniteError) as received:
            check_finite(node, "master state", 5, (1.0, math.nan, 0.0), received=("master/state", "colpitts_master"))
    finally:
        node.destroy_node()
    assert str(computed.value) == "non-finite control input at step 7: (inf,); not published, stopping"
    assert str(received.value) == (
        "non-finite master state received on /lab/master/state from /lab/colpitts_master at step 5: "
        "(1.0, nan, 0.0); stopping"
    )
    assert computed.value.node_name == received.value.node_name == "controller_under_test"


@pytest.mark.parametrize(
    ("values", "finite"),
    [
        ((1.7e308, 1.7e308, -0.0), True),  # the sum overflows, every value is finite
        ((-1.7e308, -1.7e308), True),
        ((math.inf, -math.inf), False),  # the sum is NaN
        ((1.7e308, 1.7e308, math.nan), False),
        ((-math.inf, 1.0), False),
        ((5e-324, 0.0), True),
    ],
)
def test_finite_means_every_value_finite_whatever_their_sum(context, values, finite):
    node = Node("finite_under_test")
    try:
        if finite:
            check_finite(node, "slave state", 1, values)
        else:
            with pytest.raises(NonFiniteError):
                check_finite(node, "slave state", 1, values)
    finally:
        node.destroy_node()


@pytest.mark.parametrize(
    ("namespace", "why"),
    [
        ("/elsewhere", ""),  # the expected node's name in another namespace is another node
        ("/", ", not the run's own /own_publisher, GID "),  # the same name: not the endpoint the guard pinned
    ],
)
def test_the_guard_ends_the_run_naming_a_foreign_publisher_and_not_the_expected_one(context, namespace, why):
    topic = "/guard_test/state"
    guarded = Node("guarded")
    PublisherGuard(guarded, {topic: "own_publisher"})
    own = Node("own_publisher")
    own.create_publisher(Int64, topic, RING_QOS)
    spinner = Spinner([guarded])
    nodes = [guarded, own]
    try:
        spin_until(spinner, lambda: guarded.count_publishers(topic) == 1, timeout_s=5.0)
        started = time.monotonic()
        while time.monotonic() - started < 0.3:  # three checks: the expected publisher is no intruder
            spinner.spin_once(0.05)
        nodes.append(intruder := Node("own_publisher", namespace=namespace))
        intruder.create_publisher(Int64, topic, RING_QOS)
        with pytest.raises(ForeignPublisherError) as raised:
            spin_until(spinner, lambda: False, timeout_s=5.0)  # the guard's steady timer raises out of the spin
    finally:
        spinner.close()
        for node in nodes:
            node.destroy_node()
    message = str(raised.value)
    intruder_name = f"{namespace.rstrip('/')}/own_publisher"
    assert message.startswith(f"a foreign publisher on {topic}: node {intruder_name} (GID ")
    assert why in message and message.endswith(" (only /own_publisher may publish there); stopping")
    assert raised.value.node_name == "guarded"


def test_an_override_the_node_does_not_declare_is_named(context):
    given = [Parameter("rate_hz", value=100.0), Parameter("k4", value=1.0), Parameter("kk3", value=2.0)]
    node = Node("overridden", parameter_overrides=given)
    try:
        node.declare_parameter("rate_hz", 1000.0)
        node.declare_parameter("k3", 2.5)
        with pytest.raises(ValueError) as raised:
            check_overrides_declared(node)
    finally:
        node.destroy_node()
    assert str(raised.value) == (
        "/overridden has no parameter 'k4', 'kk3' (its parameters: k3, rate_hz, start_type_description_service, "
        "use_sim_time)"
    )
    fine = Node("declared_all", parameter_overrides=[Parameter("rate_hz", value=100.0)])
    try:
        fine.declare_parameter("rate_hz", 1000.0)
        check_overrides_declared(fine)
    finally:
        fine.destroy_node()


def test_run_parameters_are_latched_for_a_subscriber_that_comes_later(context):
    node = Node("latching", namespace="/lab", parameter_overrides=[Parameter("delay_steps", value=2)])
    node.declare_parameter("delay_steps", 0)
    node.declare_parameter("noise_std", 0.5)
    node_parameters = list(node.get_parameters_by_prefix(""))
    publish_run_parameters(node)
    late = Node("late_recorder")
    got: list[ParameterEvent] = []
    late.create_subscription(ParameterEvent, "/lab/run_parameters", got.append, RUN_PARAMETERS_QOS)
    spinner = Spinner([node, late])
    try:
        spin_until(spinner, lambda: got, timeout_s=5.0)
    finally:
        spinner.close()
        node.destroy_node()
        late.destroy_node()
    [event] = got
    assert event.node == "/lab/latching"
    values = {p.name: p.value for p in event.new_parameters}
    assert list(values) == sorted(node_parameters) and {"delay_steps", "noise_std", "use_sim_time"} <= set(values)
    assert (values["delay_steps"].integer_value, values["noise_std"].double_value) == (2, 0.5)


def test_a_steady_timer_fires_while_sim_time_stands_still(context):
    # No /clock is published: a timer on the node's (sim) clock never fires.
    node = Node("sim_timed", parameter_overrides=[Parameter("use_sim_time", value=True)])
    ticks = []
    steady_timer(node, 0.02, lambda: ticks.append(node.get_clock().now().nanoseconds))
    spinner = Spinner([node])
    try:
        spin_until(spinner, lambda: len(ticks) >= 3, timeout_s=2.0)
    finally:
        spinner.close()
        node.destroy_node()
    assert ticks == [0, 0, 0]


def _main(spec_name: str | None) -> types.ModuleType:
    main = types.ModuleType("__main__")
    main.__spec__ = importlib.machinery.ModuleSpec(spec_name, None) if spec_name is not None else None
    return main


def test_program_name_is_the_module_run_else_the_script(monkeypatch):
    monkeypatch.setitem(sys.modules, "__main__", _main("colpitts_slave.__main__"))
    assert program_name() == "colpitts_slave"
    monkeypatch.setitem(sys.modules, "__main__", _main("colpitts_graph.container"))
    assert program_name() == "colpitts_graph.container"
    monkeypatch.setitem(sys.modules, "__main__", _main(None))
    monkeypatch.setattr(sys, "argv", ["/opt/ws/lib/colpitts_recorder/recorder", "bag"])
    assert program_name() == "recorder"
