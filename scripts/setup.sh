#!/usr/bin/env bash
# Create (or refresh) the project's virtual environment in .venv:
# ROS 2 Jazzy wheels, numpy, rosbags, mcap, the test tools and the project
# itself (editable). Idempotent: a stamp of the requirement files says when
# the environment is current, and nothing is reinstalled then.
# Where a system ROS 2 Jazzy is sourced (ROS_DISTRO=jazzy and its rclpy is
# importable), the venv sees the system site-packages and uses that rclpy.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
venv="$root/.venv"
python=${PYTHON:-python3}

system_ros=0
if [ "${ROS_DISTRO:-}" = "jazzy" ] && "$python" -c 'import rclpy' 2>/dev/null; then
  system_ros=1
fi
stamp_src=$(cat requirements.txt requirements-core.txt requirements-dev.txt setup.py; echo "system_ros=$system_ros")
stamp=$(printf '%s' "$stamp_src" | sha256sum | cut -d' ' -f1)
if [ -f "$venv/.hydrofdi-stamp" ] && [ "$(cat "$venv/.hydrofdi-stamp")" = "$stamp" ] \
   && "$venv/bin/python" -c 'import rclpy, numpy, rosbags, mcap, hydrofdi_ros' 2>/dev/null; then
  echo "setup: .venv is current"
  exit 0
fi

echo "setup: creating the environment in $venv"
"$python" -c 'import sys; sys.exit(0 if (3, 10) <= sys.version_info[:2] <= (3, 12) else 1)' || {
  echo "setup: ROS 2 Jazzy wheels need CPython 3.10-3.12; $python is $("$python" -V 2>&1)" >&2; exit 1; }
if [ "$system_ros" = 1 ]; then
  "$python" -m venv --system-site-packages "$venv"
else
  "$python" -m venv "$venv"
fi
pip() { "$venv/bin/python" -m pip --disable-pip-version-check -q "$@"; }
pip install --upgrade pip
if [ "$system_ros" = 1 ]; then
  echo "setup: using the sourced ROS 2 Jazzy ($(command -v ros2 || echo rclpy))"
else
  echo "setup: installing ROS 2 Jazzy wheels"
  pip install -r requirements.txt
fi
echo "setup: installing numpy, rosbags, mcap and the test tools"
pip install -r requirements-core.txt -r requirements-dev.txt
pip install --no-deps --no-build-isolation -e .
echo "$stamp" > "$venv/.hydrofdi-stamp"
echo "setup: done"
