# Sourced by the scripts: project root in $root, the venv made or refreshed
# by setup.sh when missing or stale, and local-only DDS discovery.
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
bash "$root/scripts/setup.sh" >&2
venv="$root/.venv"
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
