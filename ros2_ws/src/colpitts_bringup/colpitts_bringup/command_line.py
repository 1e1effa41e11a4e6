"""The launcher's command line: argparse -> ``CommandLine`` (the ``RunConfig`` and how to report the run).

Everything that can be checked before a process starts is checked here or in
``RunConfig``: one line and exit 2, nothing started.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from colpitts_bringup.config import DEFAULT_PRIORITY, DISCOVERY_RANGES, DISCOVERY_S, LAYOUTS, RunConfig
from colpitts_bringup.liveness import DEFAULT_HANG_TIMEOUT_S, STOPPED_AFTER_S
from colpitts_bringup.placement import DRIVER_OPTIONS, NODE_CHOICES, parse_nodes, parse_peers
from colpitts_core.cli_support import (
    ArgumentParser,
    check_ros_domain_id,
    check_writable,
    comma_floats,
    finite_float,
    positive_int,
)
from colpitts_core.condition_options import add_condition_options, add_law_options, law_from, with_conditions
from colpitts_foxglove.bridge_node import (
    DEFAULT_HOST,
    DEFAULT_MAX_CLIENTS,
    DEFAULT_PORT,
    DEFAULT_RATE_HZ,
    check_port_free,
    is_loopback,
)
from colpitts_graph.topics import DEFAULT_LEAD, DEFAULT_WINDOW, RING_NODES
from colpitts_recorder.cli import add_split_options

PROG = "colpitts_bringup"


@dataclass(frozen=True)
class CommandLine:
    """What the command line asks for: the run, and how to report it (``--json``, ``--save-states FILE``), with
    the warnings about it the launcher prints (one line each) before it starts."""

    config: RunConfig
    as_json: bool = False
    save_path: str | None = None
    warnings: tuple[str, ...] = ()
    # The run options given on the command line (RunConfig field -> value): a member checks them against its
    # driver's (``placement.DriverSettings.member_config``).
    given_run_options: dict[str, object] = dataclasses.field(default_factory=dict)


def recorder_available() -> bool:
    """Whether ``python -m colpitts_recorder`` can run here."""
    try:
        return importlib.util.find_spec("colpitts_recorder.__main__") is not None
    except ImportError:
        return False


def _state(text: str) -> tuple[float, float, float]:
    """argparse type: an oscillator state x,y,z."""
    return comma_floats(text, (3,))  # type: ignore[return-value]


# argparse destination -> the RunConfig field of a run option a member shares with its driver.
_RUN_OPTION_FIELDS = {
    "duration": "duration",
    "rate": "rate_hz",
    "rtf": "rtf",
    "enable_at": "enable_at",
    "window": "window",
    "lead": "lead",
    "master_x0": "master_x0",
    "slave_x0": "slave_x0",
    **dict.fromkeys(("delay_steps", "slave_params", "mismatch", "noise_std", "noise_seed"), "conditions"),
    **dict.fromkeys(("law", "adaptation_gain"), "law"),
}


def given_options(parser: argparse.ArgumentParser, argv: Sequence[str] | None) -> set[str]:
    """The destinations of the options ``argv`` gives (already parsed once: no error), defaults left out."""
    defaults = {action: action.default for action in parser._actions}
    try:
        for action in defaults:
            action.default = argparse.SUPPRESS
        return set(vars(parser.parse_args(argv)))
    finally:
        for action, default in defaults.items():
            action.default = default


def parse_args(argv: Sequence[str] | None) -> CommandLine:
    """What ``argv`` (None: ``sys.argv[1:]``) asks for; UsageError or ValueError naming what is wrong."""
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
    add_split_options(parser)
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
        "--foxglove-max-clients",
        type=positive_int,
        metavar="N",
        help=f"with --foxglove: clients served at once, one more is refused until one leaves "
        f"(default {DEFAULT_MAX_CLIENTS})",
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
        default=None,
        metavar="0..99",
        help=f"real time only: run the ring nodes and the launcher under SCHED_FIFO at this priority (default "
        f"{DEFAULT_PRIORITY} composed, 0 separate; 0: none); refused without the right, which the summary says",
    )
    parser.add_argument(
        "--lock-memory",
        action="store_true",
        help="real time only: the ring's processes lock their memory in RAM (mlockall); refused, the summary says",
    )
    parser.add_argument(
        "--pin-cpus",
        action="store_true",
        help="real time only: the ring's processes on the last CPU alone, the launcher, recorder and live view on "
        "the others",
    )
    parser.add_argument(
        "--discovery-window",
        type=finite_float,
        default=DISCOVERY_S,
        metavar="S",
        help=f"look this long for another graph on the domain before the ring starts (default {DISCOVERY_S} s: "
        "Fast DDS re-announces participants every 3 s); shorter only on a domain known to be this run's alone",
    )
    parser.add_argument(
        "--hang-timeout",
        type=finite_float,
        default=DEFAULT_HANG_TIMEOUT_S,
        metavar="S",
        help=f"end the run when a node sent no heartbeat for S seconds and its process did not run meanwhile "
        f"(default {DEFAULT_HANG_TIMEOUT_S:g}); a stopped process is named after {STOPPED_AFTER_S:g} s, and a slow "
        "one (it runs, its heartbeats are late) never",
    )
    parser.add_argument("--master-x0", type=_state, metavar="X,Y,Z", help="master initial state")
    parser.add_argument("--slave-x0", type=_state, metavar="X,Y,Z", help="slave initial state")
    add_condition_options(parser)
    add_law_options(parser)
    parser.add_argument("--save-states", metavar="FILE.npz", help="write the received states and inputs")
    parser.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    parser.add_argument(
        "--nodes",
        type=parse_nodes,
        metavar="LIST",
        help=f"start only these ring nodes here (comma-separated: {', '.join(NODE_CHOICES)}; default all), in the "
        "chosen layout; without --join this launcher drives the run and waits for the others on the domain",
    )
    parser.add_argument(
        "--join",
        action="store_true",
        help="be a member of the run that a launcher without --join drives in this namespace (elsewhere): start "
        "--nodes with its settings, end with its run",
    )
    parser.add_argument(
        "--discovery",
        choices=tuple(DISCOVERY_RANGES),
        default="localhost",
        help="ROS_AUTOMATIC_DISCOVERY_RANGE for the run's processes: localhost (default: this host, and the "
        "--peers) or subnet (every host on the local network)",
    )
    parser.add_argument(
        "--peers",
        type=parse_peers,
        metavar="ADDR[,ADDR...]",
        help="ROS_STATIC_PEERS for the run's processes: hosts to discover beyond --discovery (the other hosts' "
        "addresses)",
    )
    args = parser.parse_args(argv)
    check_ros_domain_id()
    given = given_options(parser, argv)
    if args.join:
        if args.nodes is None:
            raise ValueError("--join needs --nodes: the ring nodes this member starts (e.g. --nodes master)")
        refused = [option for option in DRIVER_OPTIONS if option[2:].replace("-", "_") in given]
        if refused:
            raise ValueError(
                f"--join: {', '.join(refused)} belong(s) to the run's driver (a member records, views, saves and "
                "reads --params nothing: give them to the launcher without --join)"
            )
    if args.save_states is not None:
        if not Path(args.save_states).resolve().parent.is_dir():
            raise ValueError(f"--save-states: no such directory: {Path(args.save_states).parent}")
        if Path(args.save_states).is_dir():
            raise ValueError(f"--save-states: {args.save_states} is a directory; name a file (.npz)")
        check_writable(args.save_states, what="--save-states")
    if args.record is not None:
        if not recorder_available():
            raise ValueError("--record needs the colpitts_recorder package (python -m colpitts_recorder), not found")
        from colpitts_recorder.bag_writer import BagWriterError, check_new_bag_directory
        from colpitts_recorder.free_space import DEFAULT_MIN_FREE_SPACE, low_space

        try:  # before any process starts, not after every node was spawned
            check_new_bag_directory(args.record)
        except BagWriterError as error:
            raise ValueError(f"--record: {error}") from None
        check_writable(args.record, what="--record")
        if (low := low_space(args.record, DEFAULT_MIN_FREE_SPACE)) is not None:
            raise ValueError(f"--record: not recording: {low}")
    if args.foxglove is None and (args.foxglove_host, args.foxglove_rate, args.foxglove_max_clients) != (None,) * 3:
        raise ValueError("--foxglove-host, --foxglove-rate and --foxglove-max-clients need --foxglove")
    config = RunConfig(
        duration=args.duration,
        rate_hz=args.rate,
        rtf=args.rtf,
        layout=args.layout,
        enable_at=args.enable_at,
        window=args.window,
        lead=args.lead,
        priority=args.priority,
        lock_memory=args.lock_memory,
        pin_cpus=args.pin_cpus,
        discovery_window_s=args.discovery_window,
        hang_timeout_s=args.hang_timeout,
        namespace=args.namespace,
        params_file=args.params,
        record_dir=args.record,
        max_bag_size=args.max_bag_size,
        max_bag_duration=args.max_bag_duration,
        foxglove_port=args.foxglove,
        foxglove_host=args.foxglove_host or DEFAULT_HOST,
        foxglove_rate_hz=DEFAULT_RATE_HZ if args.foxglove_rate is None else args.foxglove_rate,
        foxglove_max_clients=DEFAULT_MAX_CLIENTS if args.foxglove_max_clients is None else args.foxglove_max_clients,
        master_x0=args.master_x0,
        slave_x0=args.slave_x0,
        nodes=args.nodes or RING_NODES,
        join=args.join,
        discovery=args.discovery,
        peers=args.peers or (),
    )
    config = dataclasses.replace(
        config, conditions=with_conditions(config.scenario, args).conditions, law=law_from(args)
    )
    given_run_options = {field: getattr(config, field) for dest, field in _RUN_OPTION_FIELDS.items() if dest in given}
    warnings = []
    if config.foxglove_port is not None:  # before any process starts, not once the bridge fails to bind
        check_port_free(config.foxglove_host, config.foxglove_port)
        if not is_loopback(config.foxglove_host):
            warnings.append(
                f"--foxglove-host {config.foxglove_host}: the live view is open to the network (anyone who can "
                "reach this machine can connect to it and watch the run)"
            )
    return CommandLine(
        config,
        as_json=args.json,
        save_path=args.save_states,
        warnings=tuple(warnings),
        given_run_options=given_run_options,
    )
