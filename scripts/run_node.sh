#!/usr/bin/env bash
# Start one hydrofdi_ros node with its parameter files; extra args are ROS args:
#   scripts/run_node.sh detector -p preset:=paper -r __ns:=/left_aileron
set -euo pipefail
source "$(dirname "$0")/env.sh"
node=$1; shift
files=(--params-file "$root/config/actuator.yaml")
if [ -f "$root/config/$node.yaml" ]; then files+=(--params-file "$root/config/$node.yaml"); fi
exec "$venv/bin/$node" --ros-args "${files[@]}" "$@"
