"""Each package's package.xml declares what its modules import: the workspace's packages, ROS packages and the
Python libraries that have a rosdep key, so colcon orders the build and rosdep installs what a node needs."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

SOURCES = Path(__file__).resolve().parents[1] / "ros2_ws" / "src"
PACKAGES = sorted(p.parent.name for p in SOURCES.glob("*/package.xml"))
ROS_PACKAGES = {"rclpy", "rcl_interfaces", "rosgraph_msgs", "builtin_interfaces", "rosidl_runtime_py"}
# Python libraries with a rosdep key; the others (numba, mcap, foxglove-sdk) come from requirements/ only.
ROSDEP_KEYS = {
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "yaml": "python3-yaml",
    "matplotlib": "python3-matplotlib",
}


def imported_modules(package: str) -> set[str]:
    """The top-level names of every absolute import in ``package``'s modules (setup.py aside)."""
    names: set[str] = set()
    for path in (SOURCES / package / package).rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names.update(alias.name.split(".")[0] for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names.add(node.module.split(".")[0])
    return names - {package}


def required_keys(package: str) -> set[str]:
    """What ``package``'s imports need declared: workspace and ROS packages by name, libraries by rosdep key."""
    needed = set()
    for name in imported_modules(package):
        if name in PACKAGES or name in ROS_PACKAGES or name.endswith(("_msgs", "_srvs")):
            needed.add(name)
        elif name in ROSDEP_KEYS:
            needed.add(ROSDEP_KEYS[name])
    return needed


def declared_keys(package: str) -> set[str]:
    manifest = (SOURCES / package / "package.xml").read_text()
    return set(re.findall(r"<(?:exec_|build_)?depend>\s*([^<\s]+)\s*</", manifest))


@pytest.mark.parametrize("package", PACKAGES)
def test_a_package_declares_every_package_it_imports(package):
    assert required_keys(package) - declared_keys(package) == set()


def test_the_check_sees_the_imports():
    assert PACKAGES and {"colpitts_core", "python3-numpy"} <= required_keys("colpitts_graph")
    assert "colpitts_core" not in required_keys("colpitts_core")
