#!/usr/bin/env bash
# Regenerate the example bags in bags/: one faulty flight (disconnection at
# 22 s) and one nominal flight of the default roll scenario, recorded by the
# pipeline (plant simulator, Fault Model, detector, recorder).
set -euo pipefail
source "$(dirname "$0")/env.sh"
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$((RANDOM % 100 + 100))}
rm -rf "$root/bags/faulty_roll" "$root/bags/nominal_roll"
bash "$root/scripts/pipeline.sh" --fault-time 22 --seed 0 --record "$root/bags/faulty_roll"
bash "$root/scripts/pipeline.sh" --fault-time -1 --seed 0 --record "$root/bags/nominal_roll"
rm -rf "$root/bags/faulty_roll.logs" "$root/bags/nominal_roll.logs"   # the nodes' logs
du -sh "$root/bags/faulty_roll" "$root/bags/nominal_roll"
