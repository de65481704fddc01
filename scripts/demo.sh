#!/usr/bin/env bash
# The main job: the whole chain on a faulty flight. The plant simulator, the
# Fault Model and the detector run as separate processes on simulated time,
# the recorder writes the run to an MCAP bag, then the bag is evaluated
# offline with the same detector and plotted (the paper's Figs. 2 and 3).
#   scripts/demo.sh [BAG_DIR]      (default: runs/demo-<date>-<time>)
set -euo pipefail
case ${1:-} in
  -h|--help) sed -n '2,6p' "$0"; exit 0 ;;
  -*) echo "demo: unknown option $1 (scripts/demo.sh [BAG_DIR])" >&2; exit 2 ;;
esac
source "$(dirname "$0")/env.sh"
bag=${1:-$root/runs/demo-$(date +%Y%m%d-%H%M%S)}
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$((RANDOM % 100 + 100))}
fault_time=22
echo "demo: roll manoeuvre at 12 kPa, disconnection at t = $fault_time s, 60 s flight at 0.1 s"
bash "$root/scripts/pipeline.sh" --fault-time "$fault_time" --seed 0 --record "$bag"
echo
echo "demo: offline evaluation of the recorded bag"
"$venv/bin/hydrofdi" evaluate "$bag" --json "$bag.json"
"$venv/bin/hydrofdi" plot "$bag" --out "$bag.png"
echo
echo "demo: bag $bag, evaluation $bag.json, plot $bag.png"
