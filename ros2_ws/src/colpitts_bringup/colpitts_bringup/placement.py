"""Where a run's nodes live: one run over several hosts, one driver and its members.

The launcher started without ``--join`` is the run's *driver*: it starts the ring nodes of ``--nodes`` here, waits
for the others on the domain (in its namespace), drives the run (parameters, start, enable), supervises it and
prints its one summary. A launcher started with ``--join --nodes ...`` is a *member*: it starts its nodes with the
run's settings, which it takes from the driver, and ends with the run, or within ``DRIVER_LOST_S`` of losing it.

Between them, two topics in the run's namespace, both the launchers' own:

- ``run_settings`` (latched, std_msgs/String, JSON): the driver's run as the members must run it, published once
  the driver's look for another graph is over (``settings_message``). A member started first waits for it.
- ``launchers`` (diagnostic_msgs/DiagnosticArray, 10 Hz, as the nodes' heartbeats): each launcher's state (the
  driver's ``running`` / ``done`` / ``failed: ...``, a member's ``running`` / ``failed: ...``), its host and pid,
  and a member's nodes. A member ends when its driver ends the run or falls silent; the driver hears from a
  member what that member's kernel says of its processes (``LAUNCHER_STATE``), and names a remote node cut off
  when neither it nor its member has been heard from (``colpitts_bringup.liveness.remote_verdict``).

The nodes do not know where the others are: DDS connects them (``--discovery``, ``--peers``).
"""

from __future__ import annotations

import argparse
import dataclasses
import ipaddress
import json
import os
import re
from collections.abc import Mapping

from colpitts_bringup.config import DISCOVERY_RANGES, RunConfig
from colpitts_core.adaptive import Law
from colpitts_core.conditions import Conditions
from colpitts_core.model import ColpittsParams
from colpitts_graph.topics import CONTROLLER_NODE, MASTER_NODE, RING_NODES, SLAVE_NODE

# --nodes master,slave,controller: the ring nodes by their short names.
NODE_CHOICES = {"master": MASTER_NODE, "slave": SLAVE_NODE, "controller": CONTROLLER_NODE}
SHORT_NAMES = {node: short for short, node in NODE_CHOICES.items()}
# A member whose driver was not heard from for this long ends (its nodes with it); within 5 s with the polls.
DRIVER_LOST_S = 3.0
# A member waits this long for a driver to appear before it gives up.
JOIN_TIMEOUT_S = 120.0
DRIVER = "driver"
MEMBER = "member"
# The launchers' states (the ``message`` of their status on LAUNCHERS_TOPIC).
RUNNING, DONE, FAILED = "running", "done", "failed"

# The run options that every host of a run shares: a member takes them from its driver, and refuses to run if it
# was given one with another value (RunConfig field -> the option).
RUN_OPTIONS = {
    "duration": "--duration",
    "rate_hz": "--rate",
    "rtf": "--rtf",
    "enable_at": "--enable-at",
    "window": "--window",
    "lead": "--lead",
    "master_x0": "--master-x0",
    "slave_x0": "--slave-x0",
    "conditions": "--delay-steps, --slave-params, --mismatch, --noise-std or --noise-seed",
    "law": "--law or --adaptation-gain",
}
# What the driver alone has: a member given one of these refuses (the record, the live view, the parameter file
# and the run's saved states are the driver's).
DRIVER_OPTIONS = (
    "--record",
    "--max-bag-size",
    "--max-bag-duration",
    "--foxglove",
    "--foxglove-host",
    "--foxglove-rate",
    "--foxglove-max-clients",
    "--params",
    "--save-states",
)
# The settings the driver sends besides RUN_OPTIONS: what the nodes' wiring depends on (the recorder and the
# live view subscribe to the ring's topics, so the publishers wait for them).
_WIRING = ("record_dir", "foxglove_port", "namespace")
_HOST = re.compile(r"^[A-Za-z0-9]([A-Za-z0-9.-]*[A-Za-z0-9])?$")


def parse_nodes(text: str) -> tuple[str, ...]:
    """``--nodes master,slave`` (argparse type): the ring nodes' names, in the ring's order; ArgumentTypeError
    naming a bad one."""
    names = [part.strip() for part in text.split(",")]
    unknown = [name for name in names if name not in NODE_CHOICES]
    if unknown:
        raise argparse.ArgumentTypeError(f"{', '.join(map(repr, unknown))}: choose from {', '.join(NODE_CHOICES)}")
    if len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(f"{text!r} names a node twice")
    return tuple(node for node in RING_NODES if SHORT_NAMES[node] in names)


def parse_peers(text: str) -> tuple[str, ...]:
    """``--peers ADDR[,ADDR...]`` (argparse type): addresses or host names for ROS_STATIC_PEERS;
    ArgumentTypeError naming a bad one."""
    peers = tuple(part.strip() for part in text.split(","))
    for peer in peers:
        try:
            ipaddress.ip_address(peer)
        except ValueError:
            if not _HOST.match(peer):
                raise argparse.ArgumentTypeError(f"{peer!r} is not an IP address or a host name") from None
    return peers


def discovery_environment(config: RunConfig) -> dict[str, str]:
    """The environment variables of ROS 2's own discovery settings that ``--discovery`` and ``--peers`` set (for
    the launcher and every process it starts); without ``--peers`` the environment's ROS_STATIC_PEERS stays."""
    environment = {"ROS_AUTOMATIC_DISCOVERY_RANGE": DISCOVERY_RANGES[config.discovery]}
    if config.peers:
        environment["ROS_STATIC_PEERS"] = ";".join(config.peers)  # rmw's separator
    return environment


def member_name(nodes: tuple[str, ...]) -> str:
    """The node name of a member's launcher holding ``nodes``: ``colpitts_member_master``, one per set of nodes."""
    return "colpitts_member_" + "_".join(SHORT_NAMES[node] for node in nodes)


def settings_message(config: RunConfig, *, params_document: dict | None, host: str, pid: int) -> str:
    """The JSON the driver publishes on ``run_settings``: its run settings, its --params document (keys in the
    run's namespace), its nodes, host and pid."""
    settings = {field: getattr(config, field) for field in (*RUN_OPTIONS, *_WIRING)}
    settings["conditions"] = dataclasses.asdict(config.conditions)
    settings["law"] = config.law.record()
    record = {"settings": settings, "params": params_document, "nodes": list(config.nodes), "host": host, "pid": pid}
    return json.dumps(record, allow_nan=False)


@dataclasses.dataclass(frozen=True)
class DriverSettings:
    """What a member learns from its driver's ``run_settings``."""

    values: dict[str, object]  # RunConfig field -> value, as the driver runs it
    params_document: dict | None
    nodes: tuple[str, ...]
    host: str
    pid: int

    @classmethod
    def from_message(cls, text: str) -> DriverSettings:
        """The settings of ``text`` (``settings_message``); ValueError if it is not such a message."""
        try:
            record = json.loads(text)
            values = dict(record["settings"])
            conditions = dict(values["conditions"])
            if conditions["slave_params"] is not None:
                conditions["slave_params"] = ColpittsParams(**conditions["slave_params"])
            values["conditions"] = Conditions(**conditions)
            values["law"] = Law(**values["law"])
            for field in ("master_x0", "slave_x0"):
                values[field] = _tuple(values[field])
            return cls(values, record["params"], tuple(record["nodes"]), str(record["host"]), int(record["pid"]))
        except (KeyError, TypeError, ValueError) as error:
            raise ValueError(f"the driver's run_settings are not this version's: {error}") from None

    def member_config(self, config: RunConfig, *, given: Mapping[str, object]) -> RunConfig:
        """The member's run: ``config`` (its own options: layout, nodes, priority, ...) with the driver's settings.
        ValueError in one line if ``given`` (the run options the member was given: field -> value) contradicts
        them, or if one of its nodes is the driver's."""
        contradicting = [
            f"{RUN_OPTIONS[field]} {_shown(value)} (the driver's: {_shown(self.values[field])})"
            for field, value in given.items()
            if value != self.values[field]
        ]
        if contradicting:
            raise ValueError(
                f"--join: this member was given {'; '.join(contradicting)}: a member runs its driver's run "
                "(give no run options, or the driver's)"
            )
        both = [node for node in config.nodes if node in self.nodes]
        if both:
            raise ValueError(
                f"--join: the driver on {self.host} (pid {self.pid}) runs {', '.join(both)} itself; this member "
                f"may start only {', '.join(SHORT_NAMES[n] for n in RING_NODES if n not in self.nodes) or 'nothing'}"
            )
        return dataclasses.replace(config, **self.values, params_document=self.params_document)


def _tuple(value: object) -> tuple[float, ...] | None:
    return None if value is None else tuple(float(v) for v in value)  # type: ignore[union-attr]


def _shown(value: object) -> str:
    if isinstance(value, Conditions | Law):
        return str(dataclasses.asdict(value))
    if isinstance(value, tuple):
        return ",".join(f"{v:g}" for v in value)
    return f"{value:g}" if isinstance(value, float) else str(value)


class LauncherState:
    """What a launcher states of itself on the launchers' topic: its role, its state, its nodes and pid (the
    ``status`` callback of its ``SupervisorNode``)."""

    def __init__(self, role: str, nodes: tuple[str, ...]) -> None:
        self.role, self.nodes, self.state = role, nodes, "starting"

    def status(self) -> tuple[bytes, str, dict[str, object]]:
        from diagnostic_msgs.msg import DiagnosticStatus  # here: the rest of this module needs no ROS

        level = DiagnosticStatus.ERROR if self.state.startswith(FAILED) else DiagnosticStatus.OK
        return level, self.state, {"role": self.role, "nodes": ",".join(self.nodes), "pid": os.getpid()}

    def fail(self, why: str) -> None:
        self.state = f"{FAILED}: {why}"
