"""A run's configuration as its processes and their arguments: the ring nodes' parameters (``--params-file``
documents, keyed by the nodes' full names) and the processes to start (``NodeSpec``), in either layout.

``composed`` runs the three ring nodes in one node container process (``colpitts_graph.container``: one spin
loop, intra-process delivery); ``separate`` runs one process per node. Either way they are the same node classes
with the same parameters, so the run is the same scheme step for step.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import yaml

from colpitts_bringup.config import RunConfig
from colpitts_bringup.params_file import check_params_file, params_in_namespace
from colpitts_bringup.processes import NodeSpec
from colpitts_bringup.supervisor import expected_endpoints
from colpitts_graph.condition_parameters import condition_parameters
from colpitts_graph.realtime import fifo_below
from colpitts_graph.topics import (
    CONTROL_TOPIC,
    CONTROLLER_NODE,
    ESTIMATES_TOPIC,
    FOXGLOVE_NODE,
    MASTER_NODE,
    MASTER_STATE_TOPIC,
    RECORDER_NODE,
    SLAVE_NODE,
    SLAVE_STATE_TOPIC,
    SYNC_ERROR_TOPIC,
    absolute_name,
    namespace_arguments,
)
from colpitts_recorder.cli import split_arguments

CONTAINER = "colpitts_container"
# Each ring node: the package run with ``python -m`` in the separate layout, the class the container loads.
NODE_PACKAGES = {
    MASTER_NODE: ("colpitts_master", "colpitts_master.master_node:MasterNode"),
    SLAVE_NODE: ("colpitts_slave", "colpitts_slave.slave_node:SlaveNode"),
    CONTROLLER_NODE: ("backstepping_controller", "backstepping_controller.controller_node:ControllerNode"),
}


def node_parameters(config: RunConfig) -> dict[str, dict]:
    """The ring nodes' parameters as a ``--params-file`` document, keyed by the nodes' full names.

    Each node needs ``min_subscribers`` matches on its topic before it publishes; it keeps its publish log on its
    own host, in a directory of its own (the file may go to a node on another host), and the launcher pulls it over
    the node's ``~/publish_log`` service; the controller switches on exactly at the scenario's
    enable step. The loop's conditions go to the nodes that realise them: the delay, the noise and the law (with
    its adaptation gain) to the controller, the slave's own parameters to the slave.
    """
    endpoints = expected_endpoints(recording=config.record_dir is not None, viewing=config.foxglove_port is not None)
    scenario = config.scenario

    def parameters(node: str, topic: str, initial_state: tuple[float, ...] | None) -> dict:
        values = {
            "rate_hz": float(config.rate_hz),
            "min_subscribers": len(endpoints[topic][1]),
        }
        if initial_state is not None:
            values["initial_state"] = [float(v) for v in initial_state]
        return values

    master = parameters(MASTER_NODE, MASTER_STATE_TOPIC, config.master_x0)
    master |= {"rtf": float(config.rtf), "steps": scenario.n_steps, "window": config.window, "lead": config.lead}
    conditions = condition_parameters(scenario)
    slave = parameters(SLAVE_NODE, SLAVE_STATE_TOPIC, config.slave_x0) | conditions[SLAVE_NODE]
    controller = parameters(CONTROLLER_NODE, CONTROL_TOPIC, None) | {
        "sync_error_min_subscribers": len(endpoints[SYNC_ERROR_TOPIC][1]),
        "estimates_min_subscribers": len(endpoints[ESTIMATES_TOPIC][1]),
        "enable_step": scenario.enable_step,
        **conditions[CONTROLLER_NODE],
    }
    by_node = {MASTER_NODE: master, SLAVE_NODE: slave, CONTROLLER_NODE: controller}
    return {absolute_name(node, config.namespace): {"ros__parameters": values} for node, values in by_node.items()}


def user_parameters(config: RunConfig) -> dict | None:
    """The user's ``--params`` document with its keys in the run's namespace (a member's: its driver's), or None."""
    if config.params_file is None:
        return config.params_document
    return params_in_namespace(check_params_file(config.params_file, namespace=config.namespace), config.namespace)


def write_parameter_files(config: RunConfig, *, log_dir: Path) -> tuple[Path, ...]:
    """The run's --params-file documents in ``log_dir``: the launcher's, then the user's ``--params`` (which
    overrides it) with its keys in the run's namespace."""
    files = [(log_dir / "parameters.yaml", node_parameters(config))]
    if (user := user_parameters(config)) is not None:
        files.append((log_dir / "user_parameters.yaml", user))
    for path, document in files:
        path.write_text(yaml.safe_dump(document))
    return tuple(path for path, _ in files)


def node_specs(
    config: RunConfig,
    *,
    params_files: Sequence[Path],
    cpus: tuple[frozenset[int], frozenset[int]] | None = None,
) -> list[NodeSpec]:
    """The processes of a run on this host: its ring nodes (``--nodes``: one container, or one process per node)
    and, at the run's driver, the live view's bridge and, when recording, the recorder last, all in the run's
    namespace. Every ring process gets ``params_files`` in order and ``config.fifo_priority`` (the recorder and the
    bridge ``fifo_below`` it), and locks its memory with ``config.lock_memory`` in real time. ``cpus``: (the
    ring's, the others'), ``colpitts_graph.realtime.split_cpus``; None: not pinned."""
    in_namespace = namespace_arguments(config.namespace)
    ros_args = ("--ros-args", *in_namespace)
    for path in params_files:
        ros_args += ("--params-file", str(path))
    nodes = config.nodes
    if config.layout == "composed":
        components = tuple(NODE_PACKAGES[node][1] for node in nodes)
        specs = [NodeSpec(CONTAINER, "colpitts_graph.container", (*components, *ros_args), nodes=nodes)]
    else:
        specs = [NodeSpec(node, NODE_PACKAGES[node][0], ros_args, nodes=(node,)) for node in nodes]
    ring_cpus, other_cpus = cpus or (frozenset(), frozenset())
    others_priority = fifo_below(config.fifo_priority, 2)
    lock = config.lock_memory and config.rtf > 0
    specs = [replace(spec, fifo_priority=config.fifo_priority, cpus=ring_cpus, lock_memory=lock) for spec in specs]
    if config.join:  # the recorder and the live view are the driver's
        return specs
    if config.foxglove_port is not None:
        bridge_parameters = {
            "port": config.foxglove_port,
            "host": config.foxglove_host,
            "forward_rate_hz": float(config.foxglove_rate_hz),
            "max_clients": config.foxglove_max_clients,
        }
        bridge_args = (
            "--ros-args",
            *in_namespace,
            *(a for k, v in bridge_parameters.items() for a in ("-p", f"{k}:={v}")),
        )
        specs.append(
            NodeSpec(FOXGLOVE_NODE, "colpitts_foxglove", bridge_args, others_priority, (FOXGLOVE_NODE,), other_cpus)
        )
    if config.record_dir is not None:
        recorder_args = (config.record_dir, *split_arguments(config.max_bag_size, config.max_bag_duration))
        recorder_args += ("--ros-args", *in_namespace) if in_namespace else ()
        specs.append(
            NodeSpec(RECORDER_NODE, "colpitts_recorder", recorder_args, others_priority, (RECORDER_NODE,), other_cpus)
        )
    return specs
