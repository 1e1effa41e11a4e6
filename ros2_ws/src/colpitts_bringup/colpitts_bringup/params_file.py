"""The user's ``--params`` file: read within a size limit, checked before anything starts, and its node keys put in
the run's namespace.

A ``--params-file`` document maps node names (or rcl's wildcards) to a
``ros__parameters`` mapping. The launcher passes the user's after its own, so
it may set what users tune (the controller's gains, ``use_sim_time``), but not
what the launcher owns: the step, the schedule, the initial states, the loop's
conditions, the law and its adaptation gain, and its internal wiring are options of the launcher (or set by it),
which the summary states, and a run must be the run it describes.
"""

from __future__ import annotations

import os
import re
import stat

import yaml

from colpitts_bringup.supervisor import RING_NODES
from colpitts_graph.condition_parameters import CONTROLLER_CONDITIONS, CONTROLLER_LAW, SLAVE_CONDITIONS
from colpitts_graph.topics import absolute_name

# A --params-file for three nodes is a few hundred bytes; a bigger file is not one (e.g. --params /dev/zero, which
# was read whole: 24 GB).
PARAMS_FILE_MAX_BYTES = 1 << 20
SET_BY_LAUNCHER = "set by the launcher"
# Every parameter of the ring nodes that the launcher owns -> the option that sets it (or SET_BY_LAUNCHER). A
# --params file may set every other parameter: the gains k1, k2, k3 and rclpy's own (use_sim_time, ...).
LAUNCHER_OPTIONS = {
    "rate_hz": "--rate",
    "steps": "--duration",
    "enable_step": "--enable-at",
    "initial_state": "--master-x0 / --slave-x0",
    "rtf": "--rtf",
    "window": "--window",
    "lead": "--lead",
    **dict(zip(CONTROLLER_CONDITIONS, ("--delay-steps", "--noise-std", "--noise-seed"))),
    **dict.fromkeys(SLAVE_CONDITIONS, "--slave-params or --mismatch"),
    **dict(zip(CONTROLLER_LAW, ("--law", "--adaptation-gain"))),
    **dict.fromkeys(
        ("min_subscribers", "sync_error_min_subscribers", "estimates_min_subscribers", "publish_log"), SET_BY_LAUNCHER
    ),
}


class _UniqueKeyLoader(yaml.SafeLoader):
    """PyYAML's safe loader, refusing a mapping that names one key twice (PyYAML would keep the last silently)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        seen: set[object] = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            if key in seen:
                mark = key_node.start_mark
                raise yaml.constructor.ConstructorError(
                    None, None, f"key {key!r} twice in one mapping (line {mark.line + 1})", mark
                )
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def read_params_document(path: str) -> object:
    """The YAML document of the --params-file ``path``: a regular file of at most ``PARAMS_FILE_MAX_BYTES``, no key
    twice in a mapping. ValueError naming ``path`` and the problem."""
    try:
        descriptor = os.open(path, os.O_RDONLY | os.O_NONBLOCK)  # non-blocking: a FIFO must not hang the open
    except FileNotFoundError:
        raise ValueError(f"no such file: {path}") from None
    except OSError as error:
        raise ValueError(f"cannot read {path}: {error.strerror}") from None
    if not stat.S_ISREG(os.fstat(descriptor).st_mode):
        os.close(descriptor)
        raise ValueError(f"{path} is not a regular file")
    with os.fdopen(descriptor, "rb") as file:
        try:
            data = file.read(PARAMS_FILE_MAX_BYTES + 1)
        except OSError as error:
            raise ValueError(f"cannot read {path}: {error.strerror}") from None
    if len(data) > PARAMS_FILE_MAX_BYTES:
        raise ValueError(f"{path} is larger than {PARAMS_FILE_MAX_BYTES // 1024} KiB: not a --params-file")
    try:
        return yaml.load(data.decode(), Loader=_UniqueKeyLoader)
    except UnicodeDecodeError as error:
        raise ValueError(f"cannot read {path}: {error}") from None
    except yaml.YAMLError as error:
        where = getattr(error, "problem_mark", None)
        at = f" at line {where.line + 1}, column {where.column + 1}" if where is not None else ""
        raise ValueError(f"{path} is not valid YAML{at}: {getattr(error, 'problem', error)}") from None


def is_wildcard(key: str) -> bool:
    """Whether a --params-file key is one of rcl's wildcards (``/**``, ``/*/node``, ...) rather than a node name."""
    return "*" in key


def wildcard_matches(key: str, full_name: str) -> bool:
    """Whether the wildcard ``key`` matches the node ``full_name`` as rcl matches it: ``/*`` one name token,
    ``/**`` any number of them."""
    pattern = re.escape(key if key.startswith("/") else f"/{key}").replace(r"/\*", r"(/\w+)")
    return re.fullmatch(pattern.replace(r"(/\w+)\*", r"(/\w+)*"), full_name) is not None


def node_key(key: str, namespace: str) -> str:
    """A --params-file key as rcl matches it in ``namespace``: a wildcard with its leading slash, a node name
    (``node``, ``/node`` or ``<namespace>/node``) as the node's full name."""
    if is_wildcard(key):
        return key if key.startswith("/") else f"/{key}"
    return absolute_name(key.rpartition("/")[2], namespace)


def params_in_namespace(document: dict, namespace: str) -> dict:
    """A --params-file document with its keys as ``node_key`` writes them: rcl matches a key to a node's full name
    only."""
    return {node_key(key, namespace): section for key, section in document.items()}


def _owned_by_launcher(path: str, settings: list[tuple[str, str]]) -> str:
    """The one-line refusal of ``settings`` ((node key, parameter) pairs that the launcher owns)."""
    named = "; ".join(f"{parameter} of {key} ({_how(parameter)})" for key, parameter in settings)
    return f"--params: {path} sets what the launcher owns: {named}; --params may set the gains k1, k2, k3"


def _how(parameter: str) -> str:
    option = LAUNCHER_OPTIONS[parameter]
    return option if option == SET_BY_LAUNCHER else f"use {option}"


def check_params_file(path: str, *, namespace: str = "/") -> dict:
    """The document of ``path``, or ValueError naming the problem unless it is a --params-file for the ring
    nodes: YAML (``read_params_document``), node name -> ``ros__parameters`` mapping, each name one of the ring's
    nodes (by itself or in ``namespace``, once) or a wildcard that matches one, and no parameter the launcher owns
    (``LAUNCHER_OPTIONS``)."""
    try:
        document = read_params_document(path)
    except ValueError as error:
        raise ValueError(f"--params: {error}") from None
    if not isinstance(document, dict):
        raise ValueError(f"--params: {path} must map node names to their ros__parameters")
    full_names = [absolute_name(node, namespace) for node in RING_NODES]
    allowed = {*RING_NODES} | {absolute_name(node, ns) for node in RING_NODES for ns in {"/", namespace}}
    spelt: dict[str, str] = {}
    owned: list[tuple[str, str]] = []
    for key, section in document.items():
        name = str(key)
        matches_one = any(wildcard_matches(name, full) for full in full_names) if is_wildcard(name) else False
        if not (matches_one or name in allowed):
            raise ValueError(
                f"--params: {path} names node {name!r}, which is not in the graph ({', '.join(full_names)})"
            )
        first = spelt.setdefault(node_key(name, namespace), name)
        if first != name:
            raise ValueError(
                f"--params: {path} gives node {node_key(name, namespace)} twice, as {first!r} and {name!r}"
            )
        if not isinstance(section, dict) or not isinstance(section.get("ros__parameters"), dict):
            raise ValueError(f"--params: {path}: node {name!r} needs a ros__parameters mapping")
        owned += [(name, str(parameter)) for parameter in section["ros__parameters"] if parameter in LAUNCHER_OPTIONS]
    if owned:
        raise ValueError(_owned_by_launcher(path, owned))
    return document
