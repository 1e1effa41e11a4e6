#!/usr/bin/env bash
# Run a command inside the project environment:
#   ./env.sh CMD ARGS...
# - the project venv (.venv) and the colcon overlay of ros2_ws,
# - ROS 2 Jazzy from the ros-jazzy-* wheels, or a system ROS 2 Jazzy already sourced,
# - DDS discovery limited to this machine, ROS_DOMAIN_ID overridable (default 42).
# A missing setup is done first (make setup), unless COLPITTS_SKIP_SETUP=1.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
VENV="${COLPITTS_VENV:-$ROOT/.venv}"

if [ "$#" -eq 0 ]; then
  echo "usage: ./env.sh CMD [ARGS...]" >&2
  exit 2
fi

if [ "${COLPITTS_SKIP_SETUP:-0}" != 1 ] && [ ! -f "$ROOT/ros2_ws/install/.built" ]; then
  make -C "$ROOT" --no-print-directory setup >&2
fi
if [ ! -x "$VENV/bin/python" ]; then
  echo "env.sh: no project venv at $VENV: run 'make setup'" >&2
  exit 2
fi

export VIRTUAL_ENV="$VENV"
export PATH="$VENV/bin:$PATH"
if [ "${ROS_DISTRO:-}" != jazzy ]; then
  # Wheel mode: the venv is the ROS prefix. Set the library path the wheels'
  # bootstrap .pth would set, so that Python is not re-executed once per process.
  py_lib="$("$VENV/bin/python" -c 'import sys; print(f"python{sys.version_info[0]}.{sys.version_info[1]}")')"
  ros_libs="$VENV/lib"
  for dir in "$VENV/lib/$py_lib/site-packages"/ros_*.libs; do
    [ -d "$dir" ] && ros_libs="$ros_libs:$dir"
  done
  export LD_LIBRARY_PATH="$ros_libs${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
  export _ROS_WHEELS_BOOTSTRAP_COMPLETE=1
  export AMENT_PREFIX_PATH="$VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
  export CMAKE_PREFIX_PATH="$VENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
  export ROS_DISTRO=jazzy ROS_VERSION=2 ROS_PYTHON_VERSION=3
fi
if [ -f "$ROOT/ros2_ws/install/local_setup.sh" ]; then
  # colcon's scripts read unset variables; relax -u while sourcing.
  set +u
  # shellcheck disable=SC1091
  COLCON_CURRENT_PREFIX="$ROOT/ros2_ws/install" . "$ROOT/ros2_ws/install/local_setup.sh"
  set -u
fi

export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-42}"
export PYTHONUNBUFFERED=1
exec "$@"
