#!/usr/bin/env bash
# Start the fault_model node alone; extra args are ROS args (e.g. -p name:=value).
exec bash "$(dirname "$0")/run_node.sh" fault_model "$@"
