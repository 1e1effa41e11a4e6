"""The second line of defence for a run's summary: the parameters the ring nodes ran with (their latched
``run_parameters``) against the ones the summary states.

The launcher refuses a ``--params`` file that sets what it owns (``params_file``); should a node still run with
another step, schedule, initial state, condition or gain (a way round that check, a node started by hand), the
summary would describe a run that did not happen. So after the run every value the launcher set, the gains the
controller logged at step 0 and the initial states the oscillators logged are compared with what each node
published as it started; any difference fails the run, naming it.
"""

from __future__ import annotations

import numpy as np

from colpitts_bringup.config import RunConfig
from colpitts_bringup.node_arguments import node_parameters
from colpitts_bringup.supervisor import RING_NODES
from colpitts_core.run_record import RunFacts
from colpitts_graph.topics import CONTROLLER_NODE, MASTER_NODE, SLAVE_NODE, absolute_name


def stated_parameters(config: RunConfig, *, facts: RunFacts) -> dict[str, dict[str, object]]:
    """node -> {parameter: value} the summary states the run had: each parameter the launcher set, the controller's
    gains at step 0 and the oscillators' initial states, as the nodes logged them."""
    document = node_parameters(config)
    stated = {node: dict(document[absolute_name(node, config.namespace)]["ros__parameters"]) for node in RING_NODES}
    stated[CONTROLLER_NODE] |= {gain: facts.gains[0][gain] for gain in ("k1", "k2", "k3")}
    stated[MASTER_NODE]["initial_state"] = list(facts.master_x0)
    stated[SLAVE_NODE]["initial_state"] = list(facts.slave_x0)
    return stated


def _same(ran: object, stated: object) -> bool:
    if isinstance(ran, str) or isinstance(stated, str):
        return ran == stated
    try:
        return np.array_equal(np.asarray(ran, dtype=float), np.asarray(stated, dtype=float))
    except (TypeError, ValueError):
        return ran == stated


def parameter_differences(stated: dict[str, dict[str, object]], ran: dict[str, dict[str, object]]) -> list[str]:
    """What differs between the ``stated`` parameters (``stated_parameters``) and those the nodes ``ran`` with
    (node -> their ``run_parameters``), one phrase each; empty if nothing does."""
    differences = []
    for node, values in stated.items():
        if node not in ran:
            differences.append(f"{node} published no run_parameters")
            continue
        for name, value in values.items():
            if name not in ran[node]:
                differences.append(f"{node} has no parameter {name}")
            elif not _same(ran[node][name], value):
                differences.append(f"{node} ran with {name} = {ran[node][name]!r}, the summary states {value!r}")
    return differences
