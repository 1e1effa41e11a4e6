"""Names and QoS of the synchronisation graph, shared by the nodes, the launcher, the recorder and tools.

The lockstep ring (master -> controller -> slave -> controller ...) must not
lose a message: a lost state or control input would stall the ring. So the
ring topics are reliable and volatile with a keep-last depth far above the
pipelining window (the master runs at most ``DEFAULT_WINDOW`` steps ahead of
the slave, so at most that many samples of a topic are ever unacknowledged by
a node of the ring). The depth must also outlast the middleware's repair of a
sample the transport dropped on the way to a reader outside the ring (a
recorder): the reader asks for it again only after the writer's next heartbeat
(Fast DDS's default: every 3 s; 50 ms in the graph's node processes,
``colpitts_graph.dds_profile``), and keep-last would push the sample out first. With
depth 1000 a hole of a few samples in a recorder's /clock or /master/state at
~1,300 steps/s was never repaired; it was dropped exactly when the writer had
published 1000 more. 10,000 is over 3 s at the as-fast-as-possible rate (and
10 s at 1 kHz).
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_parameter_events

# Node names. A graph may run under a ROS namespace (``--namespace``); the names below are relative to it.
MASTER_NODE = "colpitts_master"
SLAVE_NODE = "colpitts_slave"
CONTROLLER_NODE = "backstepping_controller"
SUPERVISOR_NODE = "colpitts_supervisor"
RECORDER_NODE = "colpitts_recorder"
FOXGLOVE_NODE = "colpitts_foxglove"  # the live view's bridge to a Foxglove WebSocket (colpitts_foxglove)
RING_NODES = (MASTER_NODE, SLAVE_NODE, CONTROLLER_NODE)
# What the graph API names an endpoint whose node is not discovered yet (it gets its name a moment later).
UNKNOWN_NODE_NAME = "_NODE_NAME_UNKNOWN_"

# Topics. The ring's are relative, so that a graph under a namespace has its own; /clock is absolute as every
# ROS tool expects it (a namespaced graph remaps it to <namespace>/clock), and so are /parameter_events and
# /diagnostics, which rclpy and the diagnostics tools use domain-wide (heartbeats carry the node's full name); a
# namespaced graph remaps /clock and /diagnostics into its namespace (``namespace_arguments``).
MASTER_STATE_TOPIC = "master/state"
SLAVE_STATE_TOPIC = "slave/state"
CONTROL_TOPIC = "controller/u"
SYNC_ERROR_TOPIC = "sync_error"  # e = master - slave of every step, published by the controller
# The adaptive law's estimates of every control input (colpitts_msgs/ParameterEstimates), published by the
# controller under the adaptive law only.
ESTIMATES_TOPIC = "controller/estimates"
CLOCK_TOPIC = "/clock"
PARAMETER_EVENTS_TOPIC = "/parameter_events"
DIAGNOSTICS_TOPIC = "/diagnostics"  # the nodes' heartbeats (colpitts_graph.heartbeat)
# Each node's parameters as it started (published by node_support.spin_nodes: the ring's nodes, the live view).
RUN_PARAMETERS_TOPIC = "run_parameters"
# The launchers' own (colpitts_bringup.placement): a run's settings as its driver latches them for its members
# (std_msgs/String, JSON), and each launcher's state (DiagnosticArray, as the heartbeats).
RUN_SETTINGS_TOPIC = "run_settings"
LAUNCHERS_TOPIC = "launchers"

# Services (relative, like the topics).
ENABLE_SERVICE = f"{CONTROLLER_NODE}/enable"  # std_srvs/srv/SetBool
MASTER_START_SERVICE = f"{MASTER_NODE}/start"  # std_srvs/srv/Trigger
SLAVE_START_SERVICE = f"{SLAVE_NODE}/start"  # std_srvs/srv/Trigger
RECORDER_COUNTS_SERVICE = f"{RECORDER_NODE}/counts"  # std_srvs/srv/Trigger, JSON {topic: messages written}
# A channel of the recorder's bags (no topic on the graph): the publishers it saw on the recorded topics, each as
# one DiagnosticStatus (name: the topic, message: the node, hardware_id: the GID; level ERROR if not the run's).
RECORDED_PUBLISHERS_CHANNEL = f"{RECORDER_NODE}/publishers"


def absolute_name(name: str, namespace: str = "/") -> str:
    """The fully qualified name of the graph's topic, service or node ``name`` when it runs in ``namespace``
    (an absolute ``name`` stays as it is): what a bag, the graph API and ``ros2`` show."""
    return name if name.startswith("/") else f"{namespace.rstrip('/')}/{name}"


def clock_topic(namespace: str) -> str:
    """The clock of a graph run in ``namespace``: /clock in the root, ``<namespace>/clock`` otherwise."""
    return absolute_name(CLOCK_TOPIC.lstrip("/"), namespace)


def diagnostics_topic(namespace: str) -> str:
    """The heartbeats of a graph run in ``namespace``: /diagnostics in the root, ``<namespace>/diagnostics``
    otherwise, so that every publisher on it is the graph's own (``colpitts_graph.identity``)."""
    return absolute_name(DIAGNOSTICS_TOPIC.lstrip("/"), namespace)


def namespace_arguments(namespace: str) -> tuple[str, ...]:
    """The ``--ros-args`` that put a process's nodes in ``namespace``, with their own clock and heartbeat topic
    there (nothing for the root namespace)."""
    if namespace == "/":
        return ()
    return (
        *("-r", f"__ns:={namespace}", "-r", f"{CLOCK_TOPIC}:={clock_topic(namespace)}"),
        *("-r", f"{DIAGNOSTICS_TOPIC}:={diagnostics_topic(namespace)}"),
    )


# Message types as ROS type strings (the recorder writes them into the bag).
OSCILLATOR_STATE_TYPE = "colpitts_msgs/msg/OscillatorState"
CONTROL_INPUT_TYPE = "colpitts_msgs/msg/ControlInput"
SYNC_ERROR_TYPE = "colpitts_msgs/msg/SyncError"
PARAMETER_ESTIMATES_TYPE = "colpitts_msgs/msg/ParameterEstimates"
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
PARAMETER_EVENT_TYPE = "rcl_interfaces/msg/ParameterEvent"
DIAGNOSTIC_ARRAY_TYPE = "diagnostic_msgs/msg/DiagnosticArray"

# The master may publish step k only once the slave has published step k - DEFAULT_WINDOW + 1.
DEFAULT_WINDOW = 32
# In real time the master publishes M_k (and /clock t_k) this many steps before t_k (see colpitts_master): the
# ring has lead + 1 periods to finish a step, so a wake-up delayed by a few ms (seen up to 6 ms on an idle 2-core
# VM) does not make it late. Composed, 1 kHz, 20 s, two runs each side by side: lead 2 81-100 late steps,
# lead 5 2-18, lead 10 1-2. Sim time (/clock) therefore leads the wall clock by up to lead * h: 10 ms at 1 kHz.
DEFAULT_LEAD = 10
RING_DEPTH = 10_000
# The admissible window and lead, 0 <= lead < window <= MAX_WINDOW: the master declares the two ranges and checks
# lead < window, the launcher checks all three (lead_window_admissible) before any process starts.
MAX_WINDOW = RING_DEPTH // 2
WINDOW_RANGE = (1, MAX_WINDOW)
LEAD_RANGE = (0, MAX_WINDOW - 1)


def lead_window_admissible(lead: int, window: int) -> bool:
    """Whether 0 <= lead < window <= MAX_WINDOW (so window is in WINDOW_RANGE and lead in LEAD_RANGE)."""
    return LEAD_RANGE[0] <= lead < window <= WINDOW_RANGE[1]


RING_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=RING_DEPTH,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
"""QoS of /master/state, /slave/state and /controller/u (publishers and subscribers)."""

CLOCK_QOS = RING_QOS
"""QoS of the /clock publisher (every step) and of a recorder's /clock subscription.

Reliable and deep, unlike the best-effort depth-1 /clock of rclcpp's ClockQoS that simulators use: a reliable
writer serves both rclpy's TimeSource (best effort, depth 1: it gets the latest tick, never waits) and a
recorder that must log every tick (reliable, its holes repaired). Best effort would save nothing here: the
composed ring ran 9.7-10.8 k steps/s with a best-effort depth-1 /clock and 10.2-10.9 k with this one (as fast as
possible, three runs each side by side), since a writer without reliable readers keeps no acknowledgement state.
"""

DIAGNOSTICS_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
"""QoS of /diagnostics: reliable, as diagnostics publishers are by default; 100 deep, ten seconds of heartbeats."""

RUN_PARAMETERS_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
"""QoS of run_parameters: latched (transient local, the last sample of each node's publisher), so that a recorder
that joins after the nodes were made still gets every node's parameters; /parameter_events has the changes."""

PARAMETER_EVENTS_QOS = qos_profile_parameter_events
"""rclpy's own /parameter_events profile (reliable, keep-last 1000, volatile)."""

RECORDED_TOPICS: dict[str, tuple[str, QoSProfile]] = {
    MASTER_STATE_TOPIC: (OSCILLATOR_STATE_TYPE, RING_QOS),
    SLAVE_STATE_TOPIC: (OSCILLATOR_STATE_TYPE, RING_QOS),
    CONTROL_TOPIC: (CONTROL_INPUT_TYPE, RING_QOS),
    SYNC_ERROR_TOPIC: (SYNC_ERROR_TYPE, RING_QOS),
    ESTIMATES_TOPIC: (PARAMETER_ESTIMATES_TYPE, RING_QOS),
    CLOCK_TOPIC: (CLOCK_TYPE, CLOCK_QOS),
    PARAMETER_EVENTS_TOPIC: (PARAMETER_EVENT_TYPE, PARAMETER_EVENTS_QOS),
    RUN_PARAMETERS_TOPIC: (PARAMETER_EVENT_TYPE, RUN_PARAMETERS_QOS),
}
"""What a recorder subscribes to: topic -> (ROS type string, QoS of its subscription)."""

VIEWED_TOPICS: dict[str, str] = {
    MASTER_STATE_TOPIC: OSCILLATOR_STATE_TYPE,
    SLAVE_STATE_TOPIC: OSCILLATOR_STATE_TYPE,
    CONTROL_TOPIC: CONTROL_INPUT_TYPE,
    SYNC_ERROR_TOPIC: SYNC_ERROR_TYPE,
    ESTIMATES_TOPIC: PARAMETER_ESTIMATES_TYPE,
}
"""What the live view (colpitts_foxglove) forwards: topic -> ROS type string."""

VIEWER_DEPTH = 1000
VIEWER_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=VIEWER_DEPTH,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)
"""QoS of a viewer's subscriptions: best effort, so that a ring writer never waits for (or repairs samples to) a
viewer; keep-last deep enough for the samples that queue while the viewer sleeps between its takes (10 ms: 100 at
10,000 steps/s), and a viewer that falls further behind just loses the oldest."""
