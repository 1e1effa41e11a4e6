"""``python -m colpitts_bringup``: run the synchronisation graph and summarise it.

Layouts: ``composed`` (the default) runs the three ring nodes in one node
container process (``colpitts_graph.container``: one spin loop, intra-process
delivery); ``separate`` runs one process per node. Either way they are the same
node classes with the same parameters, given as one ``--params-file`` keyed by
node name, and the run is the same scheme step for step.

Phases: start the processes; wait until the graph is connected (polling
services and endpoints, no fixed sleeps); enable at once if --enable-at is 0;
start the slave (S_0) and the master; supervise from the nodes' heartbeats
(enable ahead of --enable-at, which the controller applies exactly at that
step; notice a dead process within 0.1 s, a frozen node within
``FROZEN_AFTER_S``, a stalled ring within ``STALL_TIMEOUT_S``; a status line on
a terminal); stop the ring with SIGINT (then SIGTERM, SIGKILL), the recorder
last; read the nodes' publish logs and print the summary.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import json
import os
import signal
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import rclpy
import yaml
from rclpy.exceptions import NameValidationException
from rclpy.signals import SignalHandlerOptions
from rclpy.validate_namespace import validate_namespace
from std_srvs.srv import SetBool, Trigger

from colpitts_bringup.processes import NodeProcess, NodeSpec, describe_status, first_dead, stop
from colpitts_bringup.run_logs import IncompleteLogError, LateStepCounter, log_path, read_run
from colpitts_bringup.status import STATUS_PERIOD_S, StatusLine, status_text
from colpitts_bringup.summary import format_text, save_states, summarize
from colpitts_bringup.supervisor import RING_NODES, SupervisorNode, expected_endpoints
from colpitts_core.cli_support import USAGE_ERROR, ArgumentParser, finite_float, positive_int, run
from colpitts_core.condition_options import add_condition_options, conditions_record, with_conditions
from colpitts_core.conditions import IDEAL, Conditions
from colpitts_core.cost import divergence_message
from colpitts_core.scenario import Scenario
from colpitts_foxglove.bridge_node import DEFAULT_HOST, DEFAULT_PORT, DEFAULT_RATE_HZ, check_port_free
from colpitts_graph.node_support import BAD_PARAMETER_EXIT_STATUS, RATE_RANGE_HZ
from colpitts_graph.spinner import Spinner
from colpitts_graph.topics import (
    CONTROL_TOPIC,
    CONTROLLER_NODE,
    DEFAULT_LEAD,
    DEFAULT_WINDOW,
    FOXGLOVE_NODE,
    MASTER_NODE,
    MASTER_STATE_TOPIC,
    RECORDER_NODE,
    RING_DEPTH,
    SLAVE_NODE,
    SLAVE_STATE_TOPIC,
    SUPERVISOR_NODE,
    SYNC_ERROR_TOPIC,
    absolute_name,
    namespace_arguments,
)

PROG = "colpitts_bringup"
CONNECT_TIMEOUT_S = 60.0
STALL_TIMEOUT_S = 10.0
SERVICE_TIMEOUT_S = 10.0
DEATH_POLL_S = 0.1
FROZEN_AFTER_S = 0.9  # a heartbeat comes every 0.1 s; checked every DEATH_POLL_S, so noticed within 1 s
ENABLE_AHEAD_S = 0.5  # sim time before --enable-at at which the enable request is sent
# Another graph's nodes may take up to one participant re-announcement period of Fast DDS (3 s) to be
# discovered (measured here: 0 to 3.1 s). The launcher looks PRE_SPAWN_LOOK_S before it starts any process, and
# does not start the ring before DISCOVERY_S (--discovery-window) have passed since it joined the domain.
PRE_SPAWN_LOOK_S = 0.5
DISCOVERY_S = 3.5
RUN_FAILED = 1

LAYOUTS = ("composed", "separate")
CONTAINER = "colpitts_container"
# Each ring node: the package run with ``python -m`` in the separate layout, the class the container loads.
NODE_PACKAGES = {
    MASTER_NODE: ("colpitts_master", "colpitts_master.master_node:MasterNode"),
    SLAVE_NODE: ("colpitts_slave", "colpitts_slave.slave_node:SlaveNode"),
    CONTROLLER_NODE: ("backstepping_controller", "backstepping_controller.controller_node:ControllerNode"),
}


_signals_received: list[int] = []


class RunError(Exception):
    """The run cannot go on (a node died, the graph did not connect, the ring stalled); the message says why."""


class DomainInUseError(Exception):
    """Another graph's nodes are on this ROS domain; the message names them and says how to avoid it."""


class ParametersRefusedError(Exception):
    """A node refused its parameters when it was made (its own line on stderr says which and why)."""


GRAPH_NODES = (*RING_NODES, RECORDER_NODE, FOXGLOVE_NODE, SUPERVISOR_NODE)


def graph_already_there(counts: Counter[str], *, own: set[str]) -> list[str]:
    """The names of a run's nodes that ``counts`` (nodes per name on the domain) holds besides this run's ``own``
    (before its processes start: its supervisor only)."""
    return [name for name in GRAPH_NODES if counts[name] > (name in own)]


def look_for_another_graph(node: SupervisorNode) -> None:
    """DomainInUseError if another graph's nodes show up within ``PRE_SPAWN_LOOK_S`` (the middleware discovers in
    its own threads: nothing to spin)."""
    end = time.monotonic() + PRE_SPAWN_LOOK_S
    while time.monotonic() < end and not _signals_received:
        refuse_if_domain_in_use(node, own={SUPERVISOR_NODE})
        time.sleep(0.05)


def refuse_if_domain_in_use(node: SupervisorNode, *, own: set[str]) -> None:
    """DomainInUseError if another graph's nodes are in this run's namespace on the domain (``own``: this run's
    nodes there now)."""
    found = graph_already_there(node.node_counts(), own=own)
    if found:
        domain = os.environ.get("ROS_DOMAIN_ID", "0")
        names = ", ".join(absolute_name(name, node.get_namespace()) for name in found)
        raise DomainInUseError(
            f"another graph is running on ROS_DOMAIN_ID {domain} (found {names}); "
            "stop it, or run this one with another ROS_DOMAIN_ID or --namespace"
        )


WILDCARD_NODES = ("/**", "**")  # rcl's "every node" keys of a --params-file
# The loop's conditions are the launcher's options (--delay-steps, ...), not --params entries: the summary states
# them and a run must be the scenario they describe.
CONDITION_OPTIONS = {
    "delay_steps": "--delay-steps",
    "noise_std": "--noise-std",
    "noise_seed": "--noise-seed",
    **dict.fromkeys("abcde", "--slave-params or --mismatch"),
}


def check_namespace(text: str) -> str:
    """``text`` as an absolute ROS namespace (``run_a`` -> ``/run_a``), or ValueError naming what is wrong."""
    namespace = text if text.startswith("/") else f"/{text}"
    try:
        validate_namespace(namespace)
    except NameValidationException as error:
        raise ValueError(f"--namespace: {text!r} is not a ROS namespace: {str(error).splitlines()[0]}") from None
    return namespace


def params_in_namespace(document: dict, namespace: str) -> dict:
    """A --params-file document with its node keys (``node``, ``/node`` or ``<namespace>/node``) made the nodes'
    full names in ``namespace``: rcl matches a key to a node's full name only."""
    return {
        key if key in WILDCARD_NODES else absolute_name(key.rpartition("/")[2], namespace): section
        for key, section in document.items()
    }


def check_params_file(path: str, *, namespace: str = "/") -> dict:
    """The document of ``path``, or ValueError naming the problem unless it is a --params-file for the ring
    nodes: YAML, node name -> ``ros__parameters`` mapping, each name one of the ring's nodes (by itself or in
    ``namespace``) or a wildcard."""
    try:
        document = yaml.safe_load(Path(path).read_text())
    except FileNotFoundError:
        raise ValueError(f"--params: no such file: {path}") from None
    except (OSError, UnicodeDecodeError) as error:
        raise ValueError(f"--params: cannot read {path}: {error}") from None
    except yaml.YAMLError as error:
        where = getattr(error, "problem_mark", None)
        at = f" at line {where.line + 1}, column {where.column + 1}" if where is not None else ""
        raise ValueError(f"--params: {path} is not valid YAML{at}: {getattr(error, 'problem', error)}") from None
    if not isinstance(document, dict):
        raise ValueError(f"--params: {path} must map node names to their ros__parameters")
    allowed = {*WILDCARD_NODES, *RING_NODES}
    allowed |= {absolute_name(node, ns) for node in RING_NODES for ns in {"/", namespace}}
    for key, section in document.items():
        name = str(key)
        if name not in allowed:
            graph = ", ".join(absolute_name(node, namespace) for node in RING_NODES)
            raise ValueError(f"--params: {path} names node {name!r}, which is not in the graph ({graph})")
        if not isinstance(section, dict) or not isinstance(section.get("ros__parameters"), dict):
            raise ValueError(f"--params: {path}: node {name!r} needs a ros__parameters mapping")
        for parameter in section["ros__parameters"]:
            if parameter in CONDITION_OPTIONS:
                raise ValueError(
                    f"--params: {path} sets {parameter!r} of node {name!r}: give the loop's conditions as "
                    f"{CONDITION_OPTIONS[parameter]}"
                )
    return document


@dataclass(frozen=True)
class RunConfig:
    """One run of the graph, validated at construction (the scenario checks duration, rate and enable time)."""

    duration: float = 70.0
    rate_hz: float = 1000.0
    rtf: float = 1.0
    layout: str = "composed"
    enable_at: float = 20.0
    window: int = DEFAULT_WINDOW
    lead: int = DEFAULT_LEAD
    priority: int = 0
    discovery_window_s: float = DISCOVERY_S
    namespace: str = "/"
    params_file: str | None = None
    record_dir: str | None = None
    foxglove_port: int | None = None  # None: no live view
    foxglove_host: str = DEFAULT_HOST
    foxglove_rate_hz: float = DEFAULT_RATE_HZ
    master_x0: tuple[float, ...] | None = None
    slave_x0: tuple[float, ...] | None = None
    conditions: Conditions = IDEAL

    def __post_init__(self) -> None:
        if self.layout not in LAYOUTS:
            raise ValueError(f"--layout must be one of {', '.join(LAYOUTS)}, got {self.layout!r}")
        low, high = RATE_RANGE_HZ
        if not low <= self.rate_hz <= high:
            raise ValueError(f"--rate must lie in [{low:.0f}, {high:.0f}] steps per second, got {self.rate_hz!r}")
        if not 0 <= self.lead < self.window <= RING_DEPTH // 2:
            raise ValueError(f"need 0 <= --lead < --window <= {RING_DEPTH // 2}, got {self.lead} and {self.window}")
        if self.priority and not (self.rtf > 0 and 1 <= self.priority <= 99):
            raise ValueError(
                "--priority needs 1..99 and --rtf > 0 (as fast as possible at real-time priority "
                f"would starve the machine), got {self.priority} with rtf {self.rtf}"
            )
        if not self.rtf >= 0:
            raise ValueError(f"--rtf must be >= 0 (0 = as fast as possible), got {self.rtf!r}")
        if not 0 <= self.discovery_window_s <= 60:
            raise ValueError(f"--discovery-window must lie in [0, 60] s, got {self.discovery_window_s!r}")
        if self.foxglove_port is not None and not 0 <= self.foxglove_port <= 65535:
            raise ValueError(f"--foxglove: a port is 0..65535 (0: any free one), got {self.foxglove_port}")
        if not 0 < self.foxglove_rate_hz < float("inf"):
            raise ValueError(f"--foxglove-rate must be > 0 messages per second, got {self.foxglove_rate_hz!r}")
        self.scenario  # noqa: B018 - validates duration and enable time as whole steps
        object.__setattr__(self, "namespace", check_namespace(self.namespace))
        if self.params_file is not None:
            check_params_file(self.params_file, namespace=self.namespace)

    @property
    def scenario(self) -> Scenario:
        return Scenario(
            dt=1.0 / self.rate_hz, t_final=self.duration, enable_at=self.enable_at, conditions=self.conditions
        )


def node_parameters(config: RunConfig, *, log_dir: Path) -> dict[str, dict]:
    """The ring nodes' parameters as a ``--params-file`` document, keyed by the nodes' full names.

    Each node needs ``min_subscribers`` matches on its topic before it publishes, and appends its
    publish log in ``log_dir``; the controller switches on exactly at the scenario's enable step. The loop's
    conditions go to the nodes that realise them: the delay and the noise to the controller, the slave's own
    parameters to the slave.
    """
    endpoints = expected_endpoints(recording=config.record_dir is not None, viewing=config.foxglove_port is not None)
    scenario = config.scenario

    def parameters(node: str, topic: str, initial_state: tuple[float, ...] | None) -> dict:
        values = {
            "rate_hz": float(config.rate_hz),
            "min_subscribers": len(endpoints[topic][1]),
            "publish_log": str(log_path(log_dir, node)),
        }
        if initial_state is not None:
            values["initial_state"] = [float(v) for v in initial_state]
        return values

    master = parameters(MASTER_NODE, MASTER_STATE_TOPIC, config.master_x0)
    master |= {"rtf": float(config.rtf), "steps": scenario.n_steps, "window": config.window, "lead": config.lead}
    conditions = config.conditions
    slave = parameters(SLAVE_NODE, SLAVE_STATE_TOPIC, config.slave_x0)
    if conditions.slave_params is not None:
        slave |= dict(zip("abcde", conditions.slave_params.as_tuple()))
    controller = parameters(CONTROLLER_NODE, CONTROL_TOPIC, None) | {
        "sync_error_min_subscribers": len(endpoints[SYNC_ERROR_TOPIC][1]),
        "enable_step": scenario.enable_step,
        "delay_steps": conditions.delay_steps,
        "noise_std": conditions.noise_std,
        "noise_seed": conditions.noise_seed,
    }
    by_node = {MASTER_NODE: master, SLAVE_NODE: slave, CONTROLLER_NODE: controller}
    return {absolute_name(node, config.namespace): {"ros__parameters": values} for node, values in by_node.items()}


def write_parameter_files(config: RunConfig, *, log_dir: Path) -> tuple[Path, ...]:
    """The run's --params-file documents in ``log_dir``: the launcher's, then the user's ``--params`` (which
    overrides it) with its keys in the run's namespace."""
    files = [(log_dir / "parameters.yaml", node_parameters(config, log_dir=log_dir))]
    if config.params_file is not None:
        user = check_params_file(config.params_file, namespace=config.namespace)
        files.append((log_dir / "user_parameters.yaml", params_in_namespace(user, config.namespace)))
    for path, document in files:
        path.write_text(yaml.safe_dump(document))
    return tuple(path for path, _ in files)


def node_specs(config: RunConfig, *, params_files: Sequence[Path]) -> list[NodeSpec]:
    """The processes of a run: the ring (one container, or one process per node), the live view's bridge and,
    when recording, the recorder last, all in the run's namespace. Every ring process gets ``params_files`` in
    order."""
    in_namespace = namespace_arguments(config.namespace)
    ros_args = ("--ros-args", *in_namespace)
    for path in params_files:
        ros_args += ("--params-file", str(path))
    if config.layout == "composed":
        components = tuple(NODE_PACKAGES[node][1] for node in RING_NODES)
        specs = [NodeSpec(CONTAINER, "colpitts_graph.container", (*components, *ros_args), config.priority, RING_NODES)]
    else:
        specs = [NodeSpec(node, NODE_PACKAGES[node][0], ros_args, config.priority, (node,)) for node in RING_NODES]
    if config.foxglove_port is not None:
        bridge_parameters = {
            "port": config.foxglove_port,
            "host": config.foxglove_host,
            "forward_rate_hz": float(config.foxglove_rate_hz),
        }
        bridge_args = (
            "--ros-args",
            *in_namespace,
            *(a for k, v in bridge_parameters.items() for a in ("-p", f"{k}:={v}")),
        )
        specs.append(NodeSpec(FOXGLOVE_NODE, "colpitts_foxglove", bridge_args, nodes=(FOXGLOVE_NODE,)))
    if config.record_dir is not None:
        recorder_args = (config.record_dir, "--ros-args", *in_namespace) if in_namespace else (config.record_dir,)
        specs.append(NodeSpec(RECORDER_NODE, "colpitts_recorder", recorder_args, nodes=(RECORDER_NODE,)))
    return specs


class Run:
    """Drives one run: spins the supervisor while watching the node processes and their heartbeats."""

    def __init__(
        self,
        config: RunConfig,
        node: SupervisorNode,
        processes: list[NodeProcess],
        *,
        late_steps: LateStepCounter,
        status_line: StatusLine,
        discovery_end: float,
    ) -> None:
        self.config, self.node, self.processes = config, node, processes
        self.late_steps, self.status_line = late_steps, status_line
        self.spinner = Spinner([node])
        self._enable_future = None
        self.discovery_end = discovery_end

    def spin_until(self, condition: Callable[[], object], *, timeout_s: float, what: Callable[[], str]) -> object:
        """Spin until ``condition()`` is truthy; RunError on a dead node or after ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        next_poll = 0.0
        while not (result := condition()):
            now = time.monotonic()
            if now >= next_poll:
                self.check_alive()
                if now > deadline:
                    raise RunError(f"timed out after {timeout_s:.0f} s: {what()}")
                next_poll = now + DEATH_POLL_S
            self.spinner.spin_once(DEATH_POLL_S)
        return result

    def check_alive(self) -> None:
        """KeyboardInterrupt after SIGINT/SIGTERM; RunError if a node process has ended."""
        if _signals_received:
            raise KeyboardInterrupt
        dead = first_dead(self.processes)
        if dead is not None and dead.exit_status() == BAD_PARAMETER_EXIT_STATUS:
            raise ParametersRefusedError(f"{dead.spec.label} refused its parameters (its line above says why)")
        if dead is not None:
            raise RunError(f"{dead.spec.label} (pid {dead.popen.pid}) died: {describe_status(dead.exit_status())}")

    def discovery_over(self) -> bool:
        """DomainInUseError on another graph's nodes; whether the discovery window (``--discovery-window``) is
        over."""
        own = {SUPERVISOR_NODE, *(name for process in self.processes for name in process.spec.nodes)}
        refuse_if_domain_in_use(self.node, own=own)
        return time.monotonic() >= self.discovery_end

    def check_heartbeats(self) -> None:
        """RunError naming the ring nodes (and their process) that sent no heartbeat for ``FROZEN_AFTER_S``."""
        silent = self.node.silent(longer_than_s=FROZEN_AFTER_S)
        if silent:
            holders = sorted(
                f"{p.spec.label}, pid {p.popen.pid}" for p in self.processes if set(p.spec.nodes) & set(silent)
            )
            raise RunError(
                f"no heartbeat from {', '.join(silent)} for {FROZEN_AFTER_S} s: frozen? ({'; '.join(holders)})"
            )

    def call(self, client, request, *, timeout_s: float = SERVICE_TIMEOUT_S):
        """Call a service and wait for the response while watching the processes."""
        future = client.call_async(request)
        self.spin_until(future.done, timeout_s=timeout_s, what=lambda: f"no response from {client.srv_name}")
        return future.result()

    def pause(self, seconds: float) -> None:
        """Keep spinning (and watching) for ``seconds``: the pause between two polls of a refusing service."""
        end = time.monotonic() + seconds
        self.spin_until(lambda: time.monotonic() >= end, timeout_s=seconds + 1.0, what=lambda: "pause")

    def call_until_success(self, client, request, *, timeout_s: float):
        """Call a Trigger service until it answers success (a node refuses while it is not connected)."""
        deadline = time.monotonic() + timeout_s
        while not (response := self.call(client, request)).success:
            if time.monotonic() > deadline:
                raise RunError(f"{client.srv_name} refused for {timeout_s:.0f} s: {response.message}")
            self.pause(0.05)
        return response

    def request_enable(self) -> None:
        """Enable the controller now, without waiting: the supervisor keeps watching while the call is in flight."""
        self._enable_future = self.node.enable.call_async(SetBool.Request(data=True))

    @property
    def enable_message(self) -> str | None:
        """The enable service's answer, once it came (polled: the spinner runs no done-callbacks)."""
        future = self._enable_future
        return future.result().message if future is not None and future.done() else None

    def execute(self) -> None:
        """Connect, start, supervise to the last step."""
        node, scenario = self.node, self.config.scenario
        self.spin_until(
            lambda: node.connection_gap() is None,
            timeout_s=CONNECT_TIMEOUT_S,
            what=lambda: f"graph not connected: {node.connection_gap()}",
        )
        # Until the discovery window is over, another graph may still show up; its services would answer this
        # run's calls and its nodes hear this run's messages.
        window = self.config.discovery_window_s
        self.spin_until(self.discovery_over, timeout_s=window + 1.0, what=lambda: "the discovery window")
        n, enable_step = scenario.n_steps, scenario.enable_step
        enable_requested = enable_step == 0
        if enable_requested:
            self.request_enable()
            self.spin_until(lambda: self.enable_message, timeout_s=SERVICE_TIMEOUT_S, what=lambda: "no enable response")
        self.call_until_success(node.slave_start, Trigger.Request(), timeout_s=CONNECT_TIMEOUT_S)
        self.call_until_success(node.master_start, Trigger.Request(), timeout_s=CONNECT_TIMEOUT_S)
        # The controller applies an early request at exactly enable_step (and waits there for a late one).
        request_from = enable_step - round(ENABLE_AHEAD_S * self.config.rate_hz)
        progress, progress_at, next_poll = None, time.monotonic(), 0.0
        status_at, status_step = time.monotonic(), 0
        while not all(node.step_of(name) >= n for name in RING_NODES):
            self.spinner.spin_once(DEATH_POLL_S)
            if not enable_requested and node.step_of(CONTROLLER_NODE) >= request_from:
                enable_requested = True
                self.request_enable()
            now = time.monotonic()
            if now >= next_poll:
                self.check_alive()
                self.check_heartbeats()
                steps = tuple(node.step_of(name) for name in RING_NODES)
                if steps != progress:
                    progress, progress_at = steps, now
                elif now - progress_at > STALL_TIMEOUT_S:
                    where = ", ".join(f"{name} at step {step}" for name, step in zip(RING_NODES, steps))
                    raise RunError(f"ring stalled for {STALL_TIMEOUT_S:.0f} s: {where}")
                next_poll = now + DEATH_POLL_S
            if self.status_line.active and now - status_at >= STATUS_PERIOD_S:
                slave_step = node.step_of(SLAVE_NODE)
                self.show_status(rate_hz=(slave_step - status_step) / (now - status_at))
                status_at, status_step = now, slave_step
        self.spin_until(
            lambda: self.enable_message is not None,
            timeout_s=SERVICE_TIMEOUT_S,
            what=lambda: "no response from the enable service",
        )
        if node.recorder_counts is not None:
            self.wait_for_recorder()

    def show_status(self, *, rate_hz: float) -> None:
        """One refresh of the status line from the latest heartbeats and the logs' late steps."""
        controller = self.node.heartbeats[CONTROLLER_NODE].values
        self.status_line.show(
            status_text(
                t=max(self.node.step_of(SLAVE_NODE), 0) * self.config.scenario.dt,
                rate_hz=rate_hz,
                error_norm=float(controller.get("error_norm", "nan")),
                enabled=controller.get("enabled") == "True",
                late=self.late_steps.update() if self.config.rtf > 0 else None,
            )
        )

    def wait_for_recorder(self) -> None:
        """Keep the publishers alive until the recorder wrote every step: an exiting publisher takes its
        unacknowledged samples along. RunError if the recorder makes no progress for ``STALL_TIMEOUT_S``."""
        expected, node = self.node.recorder_expected(self.config.scenario.n_steps), self.node
        last, progress_at = None, time.monotonic()
        while True:
            counts = json.loads(
                self.call_until_success(node.recorder_counts, Trigger.Request(), timeout_s=SERVICE_TIMEOUT_S).message
            )
            missing = {topic: n - counts.get(topic, 0) for topic, n in expected.items() if counts.get(topic, 0) < n}
            if not missing:
                return
            if counts != last:
                last, progress_at = counts, time.monotonic()
            elif time.monotonic() - progress_at > STALL_TIMEOUT_S:
                raise RunError(f"the recorder is missing messages: {missing}")
            self.pause(0.05)


def recorder_available() -> bool:
    """Whether ``python -m colpitts_recorder`` can run here."""
    try:
        return importlib.util.find_spec("colpitts_recorder.__main__") is not None
    except ImportError:
        return False


def _interrupt(signum: int, frame: object) -> None:
    """SIGINT (Ctrl-C) or SIGTERM: noted here, acted on by the supervision loop (``Run.check_alive``).

    Raising KeyboardInterrupt from the handler could land inside an rclpy binding, which turns it into a
    RuntimeError and a traceback.
    """
    _signals_received.append(signum)


def launch(
    config: RunConfig, *, save_path: str | None = None, status_line: StatusLine | None = None
) -> tuple[int, dict | None, str | None]:
    """Run the graph once: (exit status, summary or None, error message or None)."""
    for sig in (signal.SIGINT, signal.SIGTERM):  # explicitly: a background job inherits SIGINT ignored
        signal.signal(sig, _interrupt)
    # Before rclpy starts its threads, so that they inherit it: FIFO nodes must not starve the liveness checks.
    if config.priority:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(config.priority))
    status_line = status_line or StatusLine(sys.stdout, active=False)
    with tempfile.TemporaryDirectory(prefix="colpitts_run_") as tmp:
        log_dir = Path(tmp)
        params_files = write_parameter_files(config, log_dir=log_dir)
        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
        node = SupervisorNode(
            recording=config.record_dir is not None,
            viewing=config.foxglove_port is not None,
            namespace=config.namespace,
        )
        discovery_end = time.monotonic() + config.discovery_window_s
        try:
            look_for_another_graph(node)
        except DomainInUseError as error:
            node.destroy_node()
            rclpy.try_shutdown()
            return USAGE_ERROR, None, str(error)
        processes = [NodeProcess(spec) for spec in node_specs(config, params_files=params_files)]
        ring = [p for p in processes if p.name != RECORDER_NODE]
        recorder = [p for p in processes if p.name == RECORDER_NODE]
        status, error = 0, None
        run = Run(
            config,
            node,
            processes,
            late_steps=LateStepCounter(log_dir),
            status_line=status_line,
            discovery_end=discovery_end,
        )
        try:
            run.execute()
        except RunError as failure:
            status, error = RUN_FAILED, str(failure)
        except (DomainInUseError, ParametersRefusedError) as refusal:
            status, error = USAGE_ERROR, str(refusal)
        except KeyboardInterrupt:
            status, error = 130, "interrupted"
        finally:
            status_line.clear()
            stopped = stop(ring)
            stopped.update(stop(recorder, grace_s=30.0))
            run.spinner.close()
            node.destroy_node()
            rclpy.try_shutdown()
        if status != 0:
            return status, None, error
        failed = {p.spec.label: stopped[p.name] for p in processes if stopped[p.name] != 0}
        if failed:
            return (
                RUN_FAILED,
                None,
                "; ".join(f"{label} ended with {describe_status(code)}" for label, code in failed.items()),
            )
        scenario = config.scenario
        try:
            record, stats = read_run(log_dir, n_steps=scenario.n_steps, dt=scenario.dt, rtf=config.rtf)
        except IncompleteLogError as incomplete:
            return RUN_FAILED, None, f"the run is incomplete: {incomplete}"
    if save_path is not None:
        save_states(save_path, record)
    bag = str(Path(config.record_dir).resolve()) if config.record_dir is not None else None
    summary = summarize(record, stats=stats, layout=config.layout, bag=bag)
    summary |= {"namespace": config.namespace, "conditions": conditions_record(config.conditions, dt=scenario.dt)}
    summary["enable_response"] = run.enable_message
    return 0, summary, None


def _state(text: str) -> tuple[float, float, float]:
    parts = text.split(",")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"a state is three comma-separated numbers x,y,z, got {text!r}")
    return tuple(finite_float(p) for p in parts)  # type: ignore[return-value]


def parse_args(argv: Sequence[str] | None) -> tuple[RunConfig, bool, str | None]:
    parser = ArgumentParser(prog=PROG, description="Run the master-slave Colpitts synchronisation graph.")
    parser.add_argument("--duration", type=finite_float, default=70.0, help="sim time to run, s (default 70)")
    parser.add_argument("--rate", type=finite_float, default=1000.0, help="steps per second, 1/h (default 1000)")
    parser.add_argument("--rtf", type=finite_float, default=1.0, help="real-time factor, 0 = as fast as possible")
    parser.add_argument(
        "--layout",
        choices=LAYOUTS,
        default="composed",
        help="composed: the ring nodes in one container process (default); separate: one process per node",
    )
    parser.add_argument("--enable-at", type=finite_float, default=20.0, help="sim time of the enable call, s")
    parser.add_argument("--params", metavar="FILE.yaml", help="a --ros-args --params-file for the nodes")
    parser.add_argument(
        "--namespace",
        default="/",
        metavar="NS",
        help="run the graph under this ROS namespace (its topics, services, parameters, clock and recorder), so "
        "that graphs on one domain do not hear each other (default: the root namespace)",
    )
    parser.add_argument("--record", metavar="DIR", help="record a bag into DIR (colpitts_recorder)")
    parser.add_argument(
        "--foxglove",
        type=int,
        nargs="?",
        const=DEFAULT_PORT,
        metavar="PORT",
        help=f"serve the run live to Foxglove on a WebSocket at this port (default {DEFAULT_PORT}; 0: any free port, "
        "the bridge logs which; colpitts_foxglove)",
    )
    parser.add_argument(
        "--foxglove-host",
        metavar="HOST",
        help=f"with --foxglove: the address the server binds (default {DEFAULT_HOST}: this machine only)",
    )
    parser.add_argument(
        "--foxglove-rate",
        type=finite_float,
        metavar="HZ",
        help=f"with --foxglove: messages per second of sim time forwarded per topic (default {DEFAULT_RATE_HZ:g})",
    )
    parser.add_argument(
        "--window",
        type=positive_int,
        default=DEFAULT_WINDOW,
        help=f"steps the master may run ahead of the slave (default {DEFAULT_WINDOW})",
    )
    parser.add_argument(
        "--lead",
        type=int,
        default=DEFAULT_LEAD,
        help=f"real time: steps M_k is published before t_k (default {DEFAULT_LEAD}), < window",
    )
    parser.add_argument(
        "--priority",
        type=int,
        default=0,
        metavar="1..99",
        help="real time only: run the ring nodes under SCHED_FIFO at this priority (needs the right)",
    )
    parser.add_argument(
        "--discovery-window",
        type=finite_float,
        default=DISCOVERY_S,
        metavar="S",
        help=f"look this long for another graph on the domain before the ring starts (default {DISCOVERY_S} s: "
        "Fast DDS re-announces participants every 3 s); shorter only on a domain known to be this run's alone",
    )
    parser.add_argument("--master-x0", type=_state, metavar="X,Y,Z", help="master initial state")
    parser.add_argument("--slave-x0", type=_state, metavar="X,Y,Z", help="slave initial state")
    add_condition_options(parser)
    parser.add_argument("--save-states", metavar="FILE.npz", help="write the received states and inputs")
    parser.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    args = parser.parse_args(argv)
    if args.save_states is not None:
        if not Path(args.save_states).resolve().parent.is_dir():
            raise ValueError(f"--save-states: no such directory: {Path(args.save_states).parent}")
        if Path(args.save_states).is_dir():
            raise ValueError(f"--save-states: {args.save_states} is a directory; name a file (.npz)")
    if args.record is not None:
        if not recorder_available():
            raise ValueError("--record needs the colpitts_recorder package (python -m colpitts_recorder), not found")
        from colpitts_recorder.bag_writer import BagWriterError, check_new_bag_directory

        try:  # before any process starts, not after every node was spawned
            check_new_bag_directory(args.record)
        except BagWriterError as error:
            raise ValueError(f"--record: {error}") from None
    if args.foxglove is None and (args.foxglove_host, args.foxglove_rate) != (None, None):
        raise ValueError("--foxglove-host and --foxglove-rate need --foxglove")
    config = RunConfig(
        duration=args.duration,
        rate_hz=args.rate,
        rtf=args.rtf,
        layout=args.layout,
        enable_at=args.enable_at,
        window=args.window,
        lead=args.lead,
        priority=args.priority,
        discovery_window_s=args.discovery_window,
        namespace=args.namespace,
        params_file=args.params,
        record_dir=args.record,
        foxglove_port=args.foxglove,
        foxglove_host=args.foxglove_host or DEFAULT_HOST,
        foxglove_rate_hz=DEFAULT_RATE_HZ if args.foxglove_rate is None else args.foxglove_rate,
        master_x0=args.master_x0,
        slave_x0=args.slave_x0,
    )
    config = dataclasses.replace(config, conditions=with_conditions(config.scenario, args).conditions)
    if config.foxglove_port is not None:  # before any process starts, not once the bridge fails to bind
        check_port_free(config.foxglove_host, config.foxglove_port)
    return config, args.json, args.save_states


def main(argv: Sequence[str] | None = None) -> int:
    config, as_json, save_path = parse_args(argv)
    status_line = StatusLine(sys.stdout, active=sys.stdout.isatty() and not as_json)
    status, summary, error = launch(config, save_path=save_path, status_line=status_line)
    if summary is not None and summary["diverged_at_step"] is not None:
        status, error = RUN_FAILED, divergence_message(summary["diverged_at_step"], summary["dt"])
    if error is not None:
        print(f"{PROG}: error: {error}", file=sys.stderr)
    if summary is not None:
        print(json.dumps(summary, allow_nan=False) if as_json else format_text(summary), flush=True)
    return status


def entry_point() -> int:
    return run(main, None, prog=PROG)
