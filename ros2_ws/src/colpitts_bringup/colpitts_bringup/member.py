"""A member of a run (``--join --nodes ...``): start this host's ring nodes with the driver's settings, watch them,
end with the run (``colpitts_bringup.placement``).

Phases: wait for the driver's ``run_settings`` in the run's namespace (``JOIN_TIMEOUT_S``); refuse in one line if
this member was given a run option the driver has otherwise, or a node the driver or another member runs; start
the nodes; then, every poll: a dead process, or a stopped or hung one (``colpitts_bringup.liveness``, this host's
kernel), fails the member, which says so on the launchers' topic so that the driver names it; the driver's
``done`` ends the member, its ``failed: ...`` or ``DRIVER_LOST_S`` of its silence end it non-zero. The driver
drives; the member never calls a node's service.
"""

from __future__ import annotations

import time

import rclpy
from rclpy.signals import SignalHandlerOptions

from colpitts_bringup import orchestration
from colpitts_bringup.config import RunConfig
from colpitts_bringup.liveness import LivenessWatch, WatchedProcess
from colpitts_bringup.node_arguments import node_specs, write_parameter_files
from colpitts_bringup.orchestration import (
    DEATH_POLL_S,
    RUN_FAILED,
    LaunchResult,
    ParametersRefusedError,
    RunError,
    graph_already_there,
    observe_processes,
    realtime_record,
)
from colpitts_bringup.placement import (
    DONE,
    DRIVER_LOST_S,
    FAILED,
    JOIN_TIMEOUT_S,
    MEMBER,
    RUNNING,
    DriverSettings,
    LauncherState,
    member_name,
)
from colpitts_bringup.processes import NodeProcess, describe_status, first_dead, stop
from colpitts_bringup.run_dir import run_directory
from colpitts_bringup.supervisor import SupervisorNode
from colpitts_bringup.transport import run_profile
from colpitts_core.cli_support import USAGE_ERROR
from colpitts_graph.identity import UNNAMED_GRACE_S
from colpitts_graph.node_support import BAD_PARAMETER_EXIT_STATUS
from colpitts_graph.realtime import Observed
from colpitts_graph.spinner import Spinner
from colpitts_graph.topics import SUPERVISOR_NODE, UNKNOWN_NODE_NAME, absolute_name


class Membership:
    """One member's part of a run: its supervisor-side node (``SupervisorNode`` under the member's name), its
    processes once started, and the driver it follows."""

    def __init__(self, config: RunConfig) -> None:
        self.config = config
        self.state = LauncherState(MEMBER, config.nodes)
        self.node = SupervisorNode(
            recording=False, namespace=config.namespace, name=member_name(config.nodes), status=self.state.status
        )
        self.spinner = Spinner([self.node])
        self.driver_name = absolute_name(SUPERVISOR_NODE, config.namespace)
        self.processes: list[NodeProcess] = []
        self.realtime: dict[str, Observed] = {}  # the processes' real-time setup, read once its nodes are up
        self.heard_at = time.monotonic()  # when the driver was last heard from

    def spin(self, seconds: float) -> None:
        """Spin for ``seconds``; KeyboardInterrupt after SIGINT or SIGTERM."""
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            if orchestration._signals_received:
                raise KeyboardInterrupt
            self.spinner.spin_once(min(left, DEATH_POLL_S))

    def wait_for_driver(self) -> DriverSettings:
        """The driver's settings, once latched in the namespace; RunError after ``JOIN_TIMEOUT_S`` without."""
        deadline = time.monotonic() + JOIN_TIMEOUT_S
        while self.node.settings is None:
            if time.monotonic() > deadline:
                raise RunError(
                    f"no driver of a run in namespace {self.config.namespace} after {JOIN_TIMEOUT_S:.0f} s: start "
                    "one (a launcher without --join), or check --peers and --discovery"
                )
            self.spin(DEATH_POLL_S)
        naming_deadline = time.monotonic() + UNNAMED_GRACE_S  # the middleware names an endpoint a moment after
        while UNKNOWN_NODE_NAME in "".join(publishers := self.node.settings_publishers()):
            if time.monotonic() > naming_deadline:
                break
            self.spin(DEATH_POLL_S)
        if publishers != [self.driver_name]:
            raise RunError(
                f"run_settings from {', '.join(publishers)}: only the driver {self.driver_name} may send them"
            )
        self.heard_at = time.monotonic()
        return DriverSettings.from_message(self.node.settings)

    def driver_verdict(self) -> tuple[int, str | None] | None:
        """(status, error) once the run is over for this member by its driver's word or silence, else None."""
        now = time.monotonic()
        beat = self.node.launchers.get(self.driver_name)
        if beat is not None:
            self.heard_at = max(self.heard_at, beat.received)
            if beat.message == DONE:
                return 0, None
            if beat.message.startswith(FAILED):
                return RUN_FAILED, f"the run ended at its driver on {beat.host}: {beat.message[len(FAILED) + 2 :]}"
        if now - self.heard_at > DRIVER_LOST_S:
            return (
                RUN_FAILED,
                f"lost the run's driver {self.driver_name}: no word from it for {now - self.heard_at:.1f} s",
            )
        return None

    def follow(self) -> tuple[int, str | None]:
        """Watch the processes and the driver until the run is over for this member: (status, error)."""
        liveness = LivenessWatch(
            [WatchedProcess(p.spec.label, p.popen.pid, p.spec.nodes) for p in self.processes],
            hang_timeout_s=self.config.hang_timeout_s,
        )
        while True:
            self.spin(DEATH_POLL_S)
            dead = first_dead(self.processes)
            if dead is not None and dead.exit_status() == BAD_PARAMETER_EXIT_STATUS:
                raise ParametersRefusedError(f"{dead.spec.label} refused its parameters (its line above says why)")
            if dead is not None:
                raise RunError(f"{dead.spec.label} (pid {dead.popen.pid}) died: {describe_status(dead.exit_status())}")
            if (verdict := self.driver_verdict()) is not None:
                return verdict
            if all(node in self.node.heartbeats for node in self.config.nodes):  # its nodes are up
                if not self.realtime:  # they locked their memory (if asked) before their first heartbeat
                    self.realtime = observe_processes(self.processes)
                now = time.monotonic()
                silent_for = {name: now - beat.received for name, beat in self.node.heartbeats.items()}
                if (failure := liveness.check(now=now, silent_for=silent_for)) is not None:
                    raise RunError(failure)

    def close(self) -> dict[str, int]:
        """Say the member's last state, stop its processes, leave the domain; process name -> exit status."""
        self.node.launcher_beat.publish()
        stopped = stop(self.processes)
        self.node.launcher_beat.flush(1.0)
        self.spinner.close()
        self.node.destroy_node()
        rclpy.try_shutdown()
        return stopped


def launch_member(
    config: RunConfig,
    *,
    given: dict[str, object],
    cpus: tuple[frozenset[int], frozenset[int]] | None = None,
    not_applied: list[str] | None = None,
) -> LaunchResult:
    """Be a member of the run driven in ``config.namespace``: its exit status, and why it failed (``cpus``: as
    ``node_specs`` takes them; ``not_applied``: the launcher's own real-time setup that was refused). Its nodes'
    publish logs stay on this host; the driver pulls them over each node's ``~/publish_log`` service. Its summary
    has this host's ``realtime``, as the driver's has the driver's."""
    not_applied = list(not_applied or [])
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    member = Membership(config)
    status, error, summary = 0, None, None
    try:
        driver = member.wait_for_driver()
        config = driver.member_config(config, given=given)
        if found := graph_already_there(member.node.node_counts(), own=set(), names=config.nodes):
            names = ", ".join(absolute_name(name, config.namespace) for name in found)
            raise ValueError(f"--join: {names} already run(s) in this run (another member's?)")
        with (
            run_directory(n_steps=config.scenario.n_steps) as log_dir,
            run_profile(config, run_dir=log_dir),  # for its nodes
        ):
            params_files = write_parameter_files(config, log_dir=log_dir)
            specs = node_specs(config, params_files=params_files, cpus=cpus)
            member.processes = [NodeProcess(spec) for spec in specs]
            not_applied += [f"{p.spec.label}: {why}" for p in member.processes for why in p.refused]
            member.state.state = RUNNING
            status, error = member.follow()
        summary = {
            "role": MEMBER,
            "nodes": list(config.nodes),
            "driver": f"{driver.host} (pid {driver.pid})",
            "layout": config.layout,
            "realtime": realtime_record(member.realtime, not_applied, asked=config.fifo_choice),
        }
    except ValueError as refusal:
        status, error = USAGE_ERROR, str(refusal)
    except ParametersRefusedError as refusal:
        status, error = USAGE_ERROR, str(refusal)
    except RunError as failure:
        status, error = RUN_FAILED, str(failure)
    except KeyboardInterrupt:
        status, error = 130, "interrupted"
    finally:
        if error is not None and member.processes:  # the run's to end; a member refused before it started is not
            member.state.fail(error)
        elif error is not None:
            member.state.state = f"refused: {error}"
        stopped = member.close()
    failed = [p for p in member.processes if stopped[p.name] != 0]
    if status == 0 and failed:
        ended = "; ".join(f"{p.spec.label} ended with {describe_status(stopped[p.name])}{p.why()}" for p in failed)
        return LaunchResult(RUN_FAILED, error=ended)
    return LaunchResult(status, summary if status == 0 else None, error)
