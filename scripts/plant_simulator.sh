#!/usr/bin/env bash
# Start the plant_simulator node alone; extra args are ROS args (e.g. -p name:=value).
exec bash "$(dirname "$0")/run_node.sh" plant_simulator "$@"
