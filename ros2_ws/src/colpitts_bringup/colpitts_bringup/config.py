"""What one run of the graph is (``RunConfig``), validated as it is made: every bad value is refused before any
process starts, in the words of the command line's options."""

from __future__ import annotations

from dataclasses import dataclass

from rclpy.exceptions import NameValidationException
from rclpy.validate_namespace import validate_namespace

from colpitts_bringup.liveness import DEFAULT_HANG_TIMEOUT_S, HANG_TIMEOUT_RANGE_S
from colpitts_bringup.params_file import check_params_file
from colpitts_core.adaptive import PAPER_LAW, Law
from colpitts_core.checks import integer, is_finite_real
from colpitts_core.conditions import IDEAL, Conditions
from colpitts_core.scenario import Scenario
from colpitts_foxglove.bridge_node import DEFAULT_HOST, DEFAULT_MAX_CLIENTS, DEFAULT_RATE_HZ, MAX_CLIENTS_RANGE
from colpitts_graph.node_support import RATE_RANGE_HZ
from colpitts_graph.topics import DEFAULT_LEAD, DEFAULT_WINDOW, MAX_WINDOW, RING_NODES, lead_window_admissible

LAYOUTS = ("composed", "separate")
# ROS 2's own discovery settings (ROS_AUTOMATIC_DISCOVERY_RANGE): --discovery localhost|subnet.
DISCOVERY_RANGES = {"localhost": "LOCALHOST", "subnet": "SUBNET"}
# Another graph's nodes may take up to one participant re-announcement period of Fast DDS (3 s) to be
# discovered (measured here: 0 to 3.1 s): by default the ring does not start before DISCOVERY_S have passed since
# the launcher joined the domain (--discovery-window).
DISCOVERY_S = 3.5


def check_namespace(text: str) -> str:
    """``text`` as an absolute ROS namespace (``run_a`` -> ``/run_a``), or ValueError naming what is wrong."""
    namespace = text if text.startswith("/") else f"/{text}"
    try:
        validate_namespace(namespace)
    except NameValidationException as error:
        raise ValueError(f"--namespace: {text!r} is not a ROS namespace: {str(error).splitlines()[0]}") from None
    if "__" in namespace:  # rclpy's check lets it pass; rcl's lexer then refuses the remap __ns:= with a traceback
        raise ValueError(f"--namespace: {text!r} is not a ROS namespace: '__' is reserved (rcl's tokens)")
    return namespace


DEFAULT_PRIORITY = 20  # SCHED_FIFO of the ring in real time: above every ordinary process, below the kernel's own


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
    priority: int | None = None  # SCHED_FIFO priority of the ring in real time; None: see fifo_priority
    lock_memory: bool = False  # real time: the ring's processes mlockall their memory
    pin_cpus: bool = False  # real time: the ring's processes on one CPU, everything else on the others
    discovery_window_s: float = DISCOVERY_S
    hang_timeout_s: float = DEFAULT_HANG_TIMEOUT_S
    namespace: str = "/"
    params_file: str | None = None
    record_dir: str | None = None
    max_bag_size: int = 0  # bytes per .mcap of the bag before it splits; 0: never
    max_bag_duration: float = 0.0  # s of log time per .mcap of the bag before it splits; 0: never
    foxglove_port: int | None = None  # None: no live view
    foxglove_host: str = DEFAULT_HOST
    foxglove_rate_hz: float = DEFAULT_RATE_HZ
    foxglove_max_clients: int = DEFAULT_MAX_CLIENTS
    master_x0: tuple[float, ...] | None = None
    slave_x0: tuple[float, ...] | None = None
    conditions: Conditions = IDEAL
    law: Law = PAPER_LAW  # the controller's law and its adaptation gain (--law, --adaptation-gain)
    # Placement (colpitts_bringup.placement): the ring nodes this launcher starts here; ``join``: a member of a run
    # whose driver (a launcher without --join, elsewhere) has the others and drives it.
    nodes: tuple[str, ...] = RING_NODES
    join: bool = False
    # A member's copy of the driver's --params document (already checked there, keys in the run's namespace).
    params_document: dict | None = None
    discovery: str = "localhost"
    peers: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.layout not in LAYOUTS:
            raise ValueError(f"--layout must be one of {', '.join(LAYOUTS)}, got {self.layout!r}")
        low, high = RATE_RANGE_HZ
        if not low <= self.rate_hz <= high:
            raise ValueError(f"--rate must lie in [{low:.0f}, {high:.0f}] steps per second, got {self.rate_hz!r}")
        if not lead_window_admissible(self.lead, self.window):
            raise ValueError(f"need 0 <= --lead < --window <= {MAX_WINDOW}, got {self.lead} and {self.window}")
        if self.priority is not None and not (self.priority == 0 or (self.rtf > 0 and 1 <= self.priority <= 99)):
            raise ValueError(
                "--priority needs 1..99 (0: none) and --rtf > 0 (as fast as possible at real-time priority "
                f"would starve the machine), got {self.priority} with rtf {self.rtf}"
            )
        if not self.rtf >= 0:
            raise ValueError(f"--rtf must be >= 0 (0 = as fast as possible), got {self.rtf!r}")
        if not 0 <= self.discovery_window_s <= 60:
            raise ValueError(f"--discovery-window must lie in [0, 60] s, got {self.discovery_window_s!r}")
        low_s, high_s = HANG_TIMEOUT_RANGE_S
        if not low_s <= self.hang_timeout_s <= high_s:
            raise ValueError(f"--hang-timeout must lie in [{low_s:g}, {high_s:g}] s, got {self.hang_timeout_s!r}")
        if self.foxglove_port is not None and not 0 <= self.foxglove_port <= 65535:
            raise ValueError(f"--foxglove: a port is 0..65535 (0: any free one), got {self.foxglove_port}")
        if not 0 < self.foxglove_rate_hz < float("inf"):
            raise ValueError(f"--foxglove-rate must be > 0 messages per second, got {self.foxglove_rate_hz!r}")
        low, high = MAX_CLIENTS_RANGE
        integer("--foxglove-max-clients", self.foxglove_max_clients, minimum=low, maximum=high)
        if (self.max_bag_size or self.max_bag_duration) and self.record_dir is None:
            raise ValueError("--max-bag-size and --max-bag-duration need --record")
        if not (is_finite_real(self.max_bag_duration) and self.max_bag_duration >= 0):
            raise ValueError(f"--max-bag-duration must be >= 0 s, got {self.max_bag_duration!r}")
        integer("--max-bag-size", self.max_bag_size, minimum=0)
        if not self.nodes or len(set(self.nodes)) != len(self.nodes) or not set(self.nodes) <= set(RING_NODES):
            raise ValueError(f"--nodes: each of {', '.join(RING_NODES)} at most once, got {', '.join(self.nodes)}")
        object.__setattr__(self, "nodes", tuple(node for node in RING_NODES if node in self.nodes))
        if self.discovery not in DISCOVERY_RANGES:
            raise ValueError(f"--discovery must be one of {', '.join(DISCOVERY_RANGES)}, got {self.discovery!r}")
        if not isinstance(self.law, Law):
            raise ValueError(f"law must be a colpitts_core.adaptive.Law, got {type(self.law).__name__}")
        self.scenario  # noqa: B018 - validates duration and enable time as whole steps
        object.__setattr__(self, "namespace", check_namespace(self.namespace))
        if self.params_file is not None:
            check_params_file(self.params_file, namespace=self.namespace)

    @property
    def fifo_priority(self) -> int:
        """The ring's SCHED_FIFO priority (0: none): ``priority``, by default ``DEFAULT_PRIORITY`` in real time in
        the composed layout. Not by default in the separate one: three ring processes above everything else on two
        cores starved the recorder (20-s 1-kHz runs with --record on the quiet machine: 2 of 3 lost 196-5,758
        messages a topic; with --priority 0, 3 of 3 whole)."""
        if self.priority is not None:
            return self.priority
        return DEFAULT_PRIORITY if self.rtf > 0 and self.layout == "composed" else 0

    @property
    def fifo_choice(self) -> str:
        """``fifo_priority`` and why, in words (the summary's): the option, or the default and its reason."""
        if self.priority is not None:
            return f"SCHED_FIFO {self.priority} (--priority)" if self.priority else "none (--priority 0)"
        if self.rtf == 0:
            return "none as fast as possible (a FIFO ring would starve the machine)"
        if self.layout == "composed":
            return f"SCHED_FIFO {DEFAULT_PRIORITY} (the composed layout's default in real time)"
        return "none (the separate layout's default: three FIFO ring processes starved the recorder on two cores)"

    @property
    def remote_nodes(self) -> tuple[str, ...]:
        """The ring nodes that run on other hosts (each started there by a member: ``--join``)."""
        return tuple(node for node in RING_NODES if node not in self.nodes)

    @property
    def scenario(self) -> Scenario:
        return Scenario(
            dt=1.0 / self.rate_hz,
            t_final=self.duration,
            enable_at=self.enable_at,
            conditions=self.conditions,
            law=self.law,
        )
