"""Running the graph once (``launch``): start its processes, supervise the run, stop them, summarise.

Phases: look for another graph (the discovery window); start the processes;
wait until the graph is connected (polling services and endpoints, no fixed
sleeps) and the discovery window is over; enable at once if --enable-at is 0;
start the slave (S_0) and the master; supervise from the nodes' heartbeats
(enable ahead of --enable-at, which the controller applies exactly at that
step; notice a dead process within 0.1 s, a stopped or hung one
(``colpitts_bringup.liveness``), a publisher on the graph's topics or a node
under one of its names that is not the run's own (``colpitts_graph.identity``),
a stalled ring within ``STALL_TIMEOUT_S``; a status line on a terminal); stop
the ring with SIGTERM (then SIGKILL), the recorder last; summarise the
nodes' publish logs, pulled over each node's ``~/publish_log`` service as they
grew (``RunLogs`` over ``LogTransfer``s, ticked with every poll) and until each
is whole after the last step, before the nodes stop (the one way for nodes on
this host or another); check the nodes' latched run parameters against the
summary (``run_parameters``).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import socket
import sys
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import rclpy
from rclpy.signals import SignalHandlerOptions
from std_srvs.srv import SetBool, Trigger

from colpitts_bringup.config import RunConfig
from colpitts_bringup.liveness import LivenessWatch, WatchedProcess, remote_verdict
from colpitts_bringup.log_transfer import LogTransfer
from colpitts_bringup.node_arguments import node_specs, user_parameters, write_parameter_files
from colpitts_bringup.placement import (
    DONE,
    DRIVER,
    FAILED,
    MEMBER,
    RUNNING,
    SHORT_NAMES,
    LauncherState,
    discovery_environment,
    settings_message,
)
from colpitts_bringup.processes import NodeProcess, describe_status, first_dead, stop
from colpitts_bringup.run_dir import full_disk_note, run_directory
from colpitts_bringup.run_logs import IncompleteLogError, RunLogs, expected_records
from colpitts_bringup.run_parameters import parameter_differences, stated_parameters
from colpitts_bringup.status import STATUS_PERIOD_S, StatusLine, status_text
from colpitts_bringup.summary import StatesFile, summarize
from colpitts_bringup.supervisor import RING_NODES, SupervisorNode
from colpitts_bringup.transport import run_profile
from colpitts_core.cli_support import USAGE_ERROR
from colpitts_core.condition_options import conditions_record
from colpitts_core.cost import divergence_message
from colpitts_graph.identity import graph_publishers
from colpitts_graph.node_support import BAD_PARAMETER_EXIT_STATUS
from colpitts_graph.realtime import Observed, fifo_below, observe, split_cpus, this_thread
from colpitts_graph.spinner import Spinner
from colpitts_graph.topics import (
    CONTROLLER_NODE,
    FOXGLOVE_NODE,
    RECORDER_NODE,
    SLAVE_NODE,
    SUPERVISOR_NODE,
    absolute_name,
)
from colpitts_recorder.metadata import stopped_early

CONNECT_TIMEOUT_S = 60.0
STALL_TIMEOUT_S = 10.0
SERVICE_TIMEOUT_S = 10.0
DEATH_POLL_S = 0.1
ENABLE_AHEAD_S = 0.5  # sim time before --enable-at at which the enable request is sent
# The launcher looks for another graph for the discovery window (``RunConfig.discovery_window_s``), at least
# PRE_SPAWN_LOOK_S, before it starts any process, and again while the graph connects.
PRE_SPAWN_LOOK_S = 0.5
RUN_FAILED = 1

_signals_received: list[int] = []


class RunError(Exception):
    """The run cannot go on (a node died, the graph did not connect, the ring stalled); the message says why."""


class DomainInUseError(Exception):
    """Another graph's nodes are on this ROS domain; the message names them and says how to avoid it."""


class ParametersRefusedError(Exception):
    """A node refused its parameters when it was made (its own line on stderr says which and why)."""


GRAPH_NODES = (*RING_NODES, RECORDER_NODE, FOXGLOVE_NODE, SUPERVISOR_NODE)
# The graph's nodes that publish on its topics: a second node of one of these names is an impostor at any time of
# the run (another launcher's supervisor, which only looks and then refuses to start, is not).
PUBLISHING_NODES = tuple(name for name in GRAPH_NODES if any(name in names for names in graph_publishers().values()))


def graph_already_there(counts: Counter[str], *, own: set[str], names: tuple[str, ...] = GRAPH_NODES) -> list[str]:
    """The ``names`` (of a run's nodes) that ``counts`` (nodes per name on the domain) holds besides this run's
    ``own`` (before its processes start: its supervisor only)."""
    return [name for name in names if counts[name] > (name in own)]


def look_for_another_graph(node: SupervisorNode, *, until: float) -> None:
    """DomainInUseError if another graph's nodes show up before ``until`` (time.monotonic(); at least
    ``PRE_SPAWN_LOOK_S`` from now). The middleware discovers in its own threads: nothing to spin. The whole
    discovery window is spent here, before any process starts: a graph found only after this run's nodes came up
    would see them as impostors of its own and end (the identity rule), so a refused launch must have started none."""
    end = max(time.monotonic() + PRE_SPAWN_LOOK_S, until)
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


class RunDriver:
    """Drives one run through its phases: spins the supervisor while watching the node processes and their
    heartbeats."""

    def __init__(
        self,
        config: RunConfig,
        node: SupervisorNode,
        processes: list[NodeProcess],
        *,
        logs: RunLogs,
        status_line: StatusLine,
        discovery_end: float,
    ) -> None:
        self.config, self.node, self.processes = config, node, processes
        self.logs, self.status_line = logs, status_line
        self.spinner = Spinner([node])
        self._enable_future = None
        self._connected = False  # set once connection_gap() is None
        self._watching = False  # set once the discovery window is over: the run's own endpoints are known
        self.discovery_end = discovery_end
        # The run's own nodes: its processes' here, and the ring nodes its members start on other hosts.
        self._own_nodes = {SUPERVISOR_NODE, *(name for process in processes for name in process.spec.nodes)}
        self._own_nodes |= set(config.remote_nodes)
        self.liveness = LivenessWatch(
            [
                WatchedProcess(p.spec.label, p.popen.pid, p.spec.nodes)
                for p in processes
                if set(p.spec.nodes) & set(RING_NODES)
            ],
            hang_timeout_s=config.hang_timeout_s,
        )
        self.stall_timeout_s = max(STALL_TIMEOUT_S, config.hang_timeout_s)
        self.realtime: dict[str, Observed] = {}  # each process's real-time setup as read back once the ring ran

    def spin_until(self, condition: Callable[[], object], *, timeout_s: float, what: Callable[[], str]) -> object:
        """Spin until ``condition()`` is truthy; RunError on a dead node, on a stopped or hung one once the graph is
        connected (a node stopped while a start call waits on it is named, not waited out), or after ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        next_poll = 0.0
        while not (result := condition()):
            now = time.monotonic()
            if now >= next_poll:
                self.check_alive()
                if self._watching:
                    self.check_identity()
                if self._connected:
                    self.check_liveness()
                self.logs.tick()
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
        if dead is not None and (reason := self.recording_stopped(dead)) is not None:
            raise RunError(f"{dead.spec.label} stopped recording: {reason}")
        if dead is not None:
            status = describe_status(dead.exit_status())
            raise RunError(f"{dead.spec.label} (pid {dead.popen.pid}) died: {status}{dead.why()}")

    def recording_stopped(self, process: NodeProcess) -> str | None:
        """Why the recorder ``process`` stopped recording before it was asked to (low disk space: the bag says,
        in its ``custom_data``), or None."""
        if process.name != RECORDER_NODE or self.config.record_dir is None:
            return None
        return stopped_early(self.config.record_dir)

    def discovery_over(self) -> bool:
        """DomainInUseError on another graph's nodes; whether the discovery window (``--discovery-window``) is
        over."""
        refuse_if_domain_in_use(self.node, own=self._own_nodes)
        return time.monotonic() >= self.discovery_end

    def check_identity(self) -> None:
        """RunError naming a publisher on the graph's watched topics that is not the run's own, or a second node
        under one of the graph's names in its namespace (the first call, once nothing else is on the domain, pins
        the run's own publishers: ``colpitts_graph.identity``)."""
        foreign = self.node.foreign_publisher()
        if foreign is not None:
            raise RunError(f"{foreign.message}: not this run's")
        found = graph_already_there(self.node.node_counts(), own=self._own_nodes, names=PUBLISHING_NODES)
        if found:
            names = ", ".join(absolute_name(name, self.node.get_namespace()) for name in found)
            raise RunError(f"a second node named {names} is on the domain: not this run's (an impostor?)")

    def check_liveness(self) -> None:
        """RunError naming a stopped or hung ring process (``colpitts_bringup.liveness``); a slow one is said once
        and goes on."""
        now = time.monotonic()
        silent_for = {name: now - beat.received for name, beat in self.node.heartbeats.items()}
        verdict = self.liveness.check(now=now, silent_for=silent_for) or self.remote_failure(now=now)
        for warning in self.liveness.warnings:
            self.status_line.clear()
            print(f"colpitts_bringup: warning: {warning}", file=sys.stderr, flush=True)
        self.liveness.warnings.clear()
        if verdict is not None:
            raise RunError(verdict)

    def members(self) -> dict[str, tuple[str, object]]:
        """remote ring node -> (its member's name, its member's latest status) for the members heard from."""
        found = {}
        for name, beat in self.node.launchers.items():
            if beat.values.get("role") == MEMBER:
                for node in beat.values.get("nodes", "").split(","):
                    if node in self.config.remote_nodes:
                        found[node] = (name, beat)
        return found

    def remote_failure(self, *, now: float) -> str | None:
        """Why the run must end for a node on another host: its member ended the run (and says why), or neither the
        node nor its member was heard from lately (``liveness.remote_verdict``); or None."""
        if not self.config.remote_nodes:
            return None
        self.spinner.spin_once(0.0)  # what came while this loop was busy: silence is judged on what was sent
        now = time.monotonic()
        members = self.members()
        for node in self.config.remote_nodes:
            member = members.get(node)
            if member is not None and member[1].message.startswith(FAILED):
                name, beat = member
                return f"the member {name} on {beat.host} ended the run: {beat.message.removeprefix(FAILED + ': ')}"
            heartbeat = self.node.heartbeats[node]
            verdict = remote_verdict(
                node,
                host=heartbeat.host,
                node_silent_s=now - heartbeat.received,
                member_silent_s=None if member is None else now - member[1].received,
            )
            if verdict is not None:
                return verdict
        return None

    def connection_gap(self) -> str | None:
        """What the run still waits for (``SupervisorNode.connection_gap``), with how to start the nodes that run
        on other hosts, or None."""
        gap = self.node.connection_gap()
        if gap is None or not self.config.remote_nodes:
            return gap
        elsewhere = ",".join(SHORT_NAMES[node] for node in self.config.remote_nodes)
        return f"{gap} (not started here: start them on their host with --join --nodes {elsewhere})"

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
            what=lambda: f"graph not connected: {self.connection_gap()}",
        )
        self._connected = True  # every node's heartbeat has come: from now on a silent node is a frozen one
        # Until the discovery window is over, another graph may still show up; its services would answer this
        # run's calls and its nodes hear this run's messages.
        window = self.config.discovery_window_s
        self.spin_until(self.discovery_over, timeout_s=window + 1.0, what=lambda: "the discovery window")
        self._watching = True
        self.check_identity()  # the snapshot: the run's own publishers, now that nothing else is there
        n, enable_step = scenario.n_steps, scenario.enable_step
        enable_requested = enable_step == 0
        if enable_requested:
            self.request_enable()
            self.spin_until(lambda: self.enable_message, timeout_s=SERVICE_TIMEOUT_S, what=lambda: "no enable response")
        self.call_until_success(node.slave_start, Trigger.Request(), timeout_s=CONNECT_TIMEOUT_S)
        self.call_until_success(node.master_start, Trigger.Request(), timeout_s=CONNECT_TIMEOUT_S)
        self.realtime = observe_processes(self.processes)  # the ring locked its memory before it could start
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
                self.check_identity()
                self.check_liveness()
                self.logs.tick()
                steps = tuple(node.step_of(name) for name in RING_NODES)
                if steps != progress:
                    progress, progress_at = steps, now
                elif now - progress_at > self.stall_timeout_s:
                    where = ", ".join(f"{name} at step {step}" for name, step in zip(RING_NODES, steps))
                    raise RunError(f"ring stalled for {self.stall_timeout_s:.0f} s: {where}")
                next_poll = now + DEATH_POLL_S
            if self.status_line.active and now - status_at >= STATUS_PERIOD_S:
                slave_step = node.step_of(SLAVE_NODE)
                self.show_status(rate_hz=(slave_step - status_step) / (now - status_at))
                status_at, status_step = now, slave_step
        self.check_identity()  # the heartbeats that said "done" were the run's own
        self.spin_until(
            lambda: self.enable_message is not None,
            timeout_s=SERVICE_TIMEOUT_S,
            what=lambda: "no response from the enable service",
        )
        self.spin_until(  # latched as each node started: here long since, unless a node never sent them
            lambda: set(RING_NODES) <= set(node.run_parameters),
            timeout_s=SERVICE_TIMEOUT_S,
            what=lambda: f"no run_parameters from {', '.join(sorted(set(RING_NODES) - set(node.run_parameters)))}",
        )
        if node.recorder_counts is not None:
            self.wait_for_recorder()
        self.collect_logs()

    def collect_logs(self) -> None:
        """Pull the rest of every node's publish log, until each is whole or its transfer failed (``RunLogs.finish``
        says which); RunError if they make no progress for ``STALL_TIMEOUT_S``."""
        transfers = list(self.logs.sources.values())
        for transfer in transfers:
            transfer.finishing = True
        last, progress_at = None, time.monotonic()

        def collected() -> bool:
            nonlocal last, progress_at
            self.logs.consume()
            if (progress := [transfer.received for transfer in transfers]) != last:
                last, progress_at = progress, time.monotonic()
            elif time.monotonic() - progress_at > self.stall_timeout_s:
                problems = "; ".join(problem for transfer in transfers if (problem := transfer.problem()))
                raise RunError(f"the publish logs stopped coming for {self.stall_timeout_s:.0f} s: {problems}")
            return all(transfer.whole or transfer.error is not None for transfer in transfers)

        self.spin_until(collected, timeout_s=math.inf, what=lambda: "the publish logs")

    def show_status(self, *, rate_hz: float) -> None:
        """One refresh of the status line from the latest heartbeats and the logs' late steps."""
        controller = self.node.heartbeats[CONTROLLER_NODE].values
        self.status_line.show(
            status_text(
                t=max(self.node.step_of(SLAVE_NODE), 0) * self.config.scenario.dt,
                rate_hz=rate_hz,
                error_norm=float(controller.get("error_norm", "nan")),
                enabled=controller.get("enabled") == "True",
                late=self.logs.late if self.config.rtf > 0 else None,
            )
        )

    def wait_for_recorder(self) -> None:
        """Keep the publishers alive until the recorder wrote every step: an exiting publisher takes its
        unacknowledged samples along. RunError if the recorder makes no progress for ``STALL_TIMEOUT_S``."""
        scenario, node = self.config.scenario, self.node
        expected = node.recorder_expected(scenario.n_steps, adaptive=scenario.law.is_adaptive)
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


def _interrupt(signum: int, frame: object) -> None:
    """SIGINT (Ctrl-C) or SIGTERM: noted here, acted on by the supervision loop (``RunDriver.check_alive``).

    Raising KeyboardInterrupt from the handler could land inside an rclpy binding, which turns it into a
    RuntimeError and a traceback.
    """
    _signals_received.append(signum)


def _run_logs(config: RunConfig, node: SupervisorNode, *, log_dir: Path, save_states: bool) -> RunLogs:
    """The consumer of the run's publish logs, pulled by ``node`` from each ring node, keeping the states in
    ``log_dir`` for ``--save-states``."""
    scenario = config.scenario
    records = expected_records(scenario.n_steps)
    return RunLogs(
        {name: LogTransfer(node, name, records=records[name]) for name in RING_NODES},
        n_steps=scenario.n_steps,
        dt=scenario.dt,
        delay_steps=scenario.conditions.delay_steps,
        rtf=config.rtf,
        states=StatesFile(log_dir, n_steps=scenario.n_steps, dt=scenario.dt) if save_states else None,
    )


@dataclass(frozen=True)
class LaunchResult:
    """How a run ended: its exit status, its summary (when the run got to its last step and its logs were
    complete) and, unless the status is 0, why it failed."""

    status: int
    summary: dict | None = None
    error: str | None = None

    def __post_init__(self) -> None:
        if (self.status == 0) != (self.error is None):
            raise ValueError(f"a run fails (status {self.status}) exactly when it says why (error {self.error!r})")
        if self.status == 0 and self.summary is None:
            raise ValueError("a run that succeeded has a summary")


def observe_processes(processes: list[NodeProcess]) -> dict[str, Observed]:
    """label -> the real-time setup of each process still running, and the launcher's (``observe``)."""
    observed = {"launcher": observe(os.getpid())}
    for p in processes:
        with contextlib.suppress(ProcessLookupError, FileNotFoundError):  # it ended meanwhile: check_alive says
            observed[p.spec.label] = observe(p.popen.pid)
    return observed


def realtime_record(observed: dict[str, Observed], not_applied: list[str], *, asked: str) -> dict:
    """The summary's ``realtime``: the ring's priority as asked and why (``RunConfig.fifo_choice``), each process's
    setup as the kernel reports it, and what was refused."""
    processes = {
        label: {"fifo_priority": o.fifo_priority, "cpus": list(o.cpus), "locked_kib": o.locked_kib}
        for label, o in observed.items()
    }
    return {"asked": asked, "processes": processes, "not_applied": not_applied}


def launch(
    config: RunConfig,
    *,
    save_path: str | None = None,
    status_line: StatusLine | None = None,
    given_run_options: dict[str, object] | None = None,
) -> LaunchResult:
    """Run the graph once, as its driver (or, with ``config.join``, as a member: ``colpitts_bringup.member``, which
    checks ``given_run_options`` against the driver's); a run that diverged fails with its summary and the step
    where it diverged.

    In real time the ring runs under SCHED_FIFO at ``config.fifo_priority``, the launcher, recorder and bridge
    below it (``fifo_below``); with
    ``config.pin_cpus`` the ring's processes go on one CPU and the launcher, recorder and bridge on the others
    (``split_cpus``); with ``config.lock_memory`` the ring locks its memory. Whatever the kernel refuses is listed
    in the summary's ``realtime``.
    """
    for sig in (signal.SIGINT, signal.SIGTERM):  # explicitly: a background job inherits SIGINT ignored
        signal.signal(sig, _interrupt)
    pinned = config.pin_cpus and config.rtf > 0
    cpus = split_cpus(frozenset(os.sched_getaffinity(0))) if pinned else None
    not_applied = ["CPU affinity: fewer than two CPUs"] if pinned and cpus is None else []
    # Before rclpy starts its threads, so that they inherit it: FIFO nodes must not starve the liveness checks,
    # and the launcher's own work (the status line, the logs, the relays of the nodes' output) stays off the
    # ring's CPU.
    launcher_priority = fifo_below(config.fifo_priority, 1)
    with this_thread(fifo_priority=launcher_priority, cpus=cpus[1] if cpus else frozenset()) as refused:
        return _launch(
            config,
            save_path=save_path,
            status_line=status_line,
            cpus=cpus,
            not_applied=not_applied + refused,
            given_run_options=given_run_options,
        )


def _launch(
    config: RunConfig,
    *,
    save_path: str | None,
    status_line: StatusLine | None,
    cpus: tuple[frozenset[int], frozenset[int]] | None,
    not_applied: list[str],
    given_run_options: dict[str, object] | None = None,
) -> LaunchResult:
    status_line = status_line or StatusLine(sys.stdout, active=False)
    os.environ.update(discovery_environment(config))  # the launcher's and its processes' (they inherit it)
    if config.join:
        from colpitts_bringup.member import launch_member  # here: member imports this module

        return launch_member(config, given=given_run_options or {}, cpus=cpus, not_applied=not_applied)
    state = LauncherState(DRIVER, config.nodes)
    with (
        run_directory(n_steps=config.scenario.n_steps) as log_dir,
        run_profile(config, run_dir=log_dir),  # the launcher's middleware settings, and its processes'
    ):
        params_files = write_parameter_files(config, log_dir=log_dir)
        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
        node = SupervisorNode(
            recording=config.record_dir is not None,
            viewing=config.foxglove_port is not None,
            namespace=config.namespace,
            status=state.status,
        )
        logs = _run_logs(config, node, log_dir=log_dir, save_states=save_path is not None)
        discovery_end = time.monotonic() + config.discovery_window_s
        try:
            look_for_another_graph(node, until=discovery_end)
        except DomainInUseError as error:
            node.destroy_node()
            rclpy.try_shutdown()
            return LaunchResult(USAGE_ERROR, error=str(error))
        # Only now, with no other graph here: a member that joins starts its nodes as the run's own.
        node.publish_settings(
            settings_message(
                config, params_document=user_parameters(config), host=socket.gethostname(), pid=os.getpid()
            )
        )
        state.state = RUNNING
        processes = [NodeProcess(spec) for spec in node_specs(config, params_files=params_files, cpus=cpus)]
        not_applied += [f"{p.spec.label}: {why}" for p in processes for why in p.refused]
        ring = [p for p in processes if p.name != RECORDER_NODE]
        recorder = [p for p in processes if p.name == RECORDER_NODE]
        status, error = 0, None
        driver = RunDriver(
            config,
            node,
            processes,
            logs=logs,
            status_line=status_line,
            discovery_end=discovery_end,
        )
        try:
            driver.execute()
        except RunError as failure:
            status, error = RUN_FAILED, f"{failure}{full_disk_note(log_dir)}"
        except (DomainInUseError, ParametersRefusedError) as refusal:
            status, error = USAGE_ERROR, str(refusal)
        except KeyboardInterrupt:
            status, error = 130, "interrupted"
        finally:
            status_line.clear()
            # The members end with the run: as soon as they hear it is over (and within DRIVER_LOST_S of silence).
            if status == 0:
                state.state = DONE
            else:
                state.fail(error or "stopped")
            node.launcher_beat.publish()
            stopped = stop(ring)
            stopped.update(stop(recorder, grace_s=30.0))
            node.launcher_beat.publish()
            node.launcher_beat.flush(1.0)
            driver.spinner.close()
            node.destroy_node()
            rclpy.try_shutdown()
        if status != 0:
            return LaunchResult(status, error=error)
        failed = [p for p in processes if stopped[p.name] != 0]
        if failed:
            ended = "; ".join(
                f"{p.spec.label} ended with {describe_status(stopped[p.name])}"
                + (f" (stopped recording: {reason})" if (reason := driver.recording_stopped(p)) else p.why())
                for p in failed
            )
            return LaunchResult(RUN_FAILED, error=ended)
        scenario = config.scenario
        placed = {absolute_name(name, config.namespace): beat.host for name, beat in node.heartbeats.items()}
        try:
            facts, stats = logs.finish()
        except IncompleteLogError as incomplete:
            return LaunchResult(RUN_FAILED, error=f"the run is incomplete: {incomplete}")
        bag = str(Path(config.record_dir).resolve()) if config.record_dir is not None else None
        summary = summarize(facts, stats=stats, layout=config.layout, bag=bag)
        summary |= {"namespace": config.namespace, "conditions": conditions_record(config.conditions, dt=scenario.dt)}
        summary["law"] = config.law.record()
        summary["nodes"] = placed
        summary["enable_response"] = driver.enable_message
        summary["realtime"] = realtime_record(driver.realtime, not_applied, asked=config.fifo_choice)
        if save_path is not None:  # from the run's directory, where the states were kept as they came
            try:  # checked writable before the run: the disk may have filled since
                logs.states.save(save_path)
            except OSError as error:
                return LaunchResult(RUN_FAILED, summary, f"--save-states: cannot write {save_path}: {error.strerror}")
    stated = stated_parameters(config, facts=facts)
    if differences := parameter_differences(stated, node.run_parameters):
        return LaunchResult(RUN_FAILED, summary, f"the run is not the one its summary states: {'; '.join(differences)}")
    if summary["diverged_at_step"] is not None:
        return LaunchResult(RUN_FAILED, summary, divergence_message(summary["diverged_at_step"], summary["dt"]))
    return LaunchResult(0, summary)
