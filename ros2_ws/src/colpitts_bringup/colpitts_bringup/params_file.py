"""The user's ``--params`` file: checked before anything starts, and its node keys put in the run's namespace.

A ``--params-file`` document maps node names (or rcl's wildcards) to a
``ros__parameters`` mapping. The launcher passes the user's after its own, so
it may override the launcher's values, but not the loop's conditions: those are
options of the launcher, which the summary states.
"""

from __future__ import annotations

from pathlib import Path

import yaml

from colpitts_bringup.supervisor import RING_NODES
from colpitts_graph.condition_parameters import CONTROLLER_CONDITIONS, SLAVE_CONDITIONS
from colpitts_graph.topics import absolute_name

WILDCARD_NODES = ("/**", "**")  # rcl's "every node" keys of a --params-file
# The loop's conditions are the launcher's options (--delay-steps, ...), not --params entries: the summary states
# them and a run must be the scenario they describe.
CONDITION_OPTIONS = {
    **dict(zip(CONTROLLER_CONDITIONS, ("--delay-steps", "--noise-std", "--noise-seed"))),
    **dict.fromkeys(SLAVE_CONDITIONS, "--slave-params or --mismatch"),
}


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
