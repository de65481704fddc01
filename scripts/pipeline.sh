#!/usr/bin/env bash
# Run one scenario through the pipeline: plant simulator, Fault Model and
# detector as separate processes on simulated time; print a summary.
#   scripts/pipeline.sh [--fault-time S] [--seed N] [--duration S] [--manoeuvre M]
#                       [--time-scale X] [--preset P] [--namespace NS]
#                       [--record DIR | --no-record] [-- extra ROS args for the plant simulator]
# --time-scale 20 (the default) runs 20x faster than real time (0: as fast as
# possible, with --no-record only: the recorder's log times fall off the stamps).
# Every run is recorded by the bag recorder into a new bag
# directory, runs/<date>-<time>-seed<N> by default (--record DIR names it and
# must not exist; --no-record skips it), the nodes' logs beside it in DIR.logs.
set -euo pipefail
source "$(dirname "$0")/env.sh"
plant_args=() detector_args=() namespace='' record='' seed=0 no_record=0
value() { [ $# -ge 2 ] || { echo "pipeline: $1 needs a value" >&2; exit 2; }; }
while [ $# -gt 0 ]; do
  case $1 in
    --fault-time) value "$@"; plant_args+=(-p "fault_time:=$2"); shift 2 ;;
    --seed) value "$@"; plant_args+=(-p "seed:=$2"); seed=$2; shift 2 ;;
    --duration) value "$@"; plant_args+=(-p "duration:=$2"); shift 2 ;;
    --manoeuvre) value "$@"; plant_args+=(-p "manoeuvre:=$2"); shift 2 ;;
    --time-scale) value "$@"; plant_args+=(-p "time_scale:=$2"); shift 2 ;;
    --preset) value "$@"; detector_args+=(-p "preset:=$2"); shift 2 ;;
    --namespace) value "$@"; namespace=$2; shift 2 ;;
    --record) value "$@"; record=$2; shift 2 ;;
    --no-record) no_record=1; shift ;;
    --) shift; plant_args+=("$@"); break ;;
    -h|--help) sed -n '2,11p' "$0"; exit 0 ;;
    *) echo "pipeline: unknown option $1" >&2; exit 2 ;;
  esac
done
common=(-p use_sim_time:=true)
if [ -n "$namespace" ]; then common+=(-r "__ns:=$namespace"); fi
scale=$(printf '%s\n' "${plant_args[@]}" | sed -n 's/^time_scale:=//p' | tail -1)
if [ "$no_record" = 0 ] && [[ ${scale:-20} =~ ^[+-]?(0+\.?0*|\.0+)([eE][+-]?[0-9]+)?$ ]]; then
  echo "pipeline: --time-scale 0 outruns the recorder's clock (its log times, by which the" \
       "ground truth is placed, fall tens of seconds off the stamps): record at a finite" \
       "time scale (20 by default), or pass --no-record" >&2; exit 2
fi
if [ "$no_record" = 0 ]; then
  record=${record:-$root/runs/$(date +%Y%m%d-%H%M%S)-seed$seed}
  record=${record%/}
  if [ -e "$record" ]; then echo "pipeline: $record exists already: name a new bag" >&2; exit 2; fi
  mkdir -p "$(dirname "$record")"
  logs=$record.logs; mkdir -p "$logs"
else
  logs=$(mktemp -d)
fi
nodes=() names=() recorder_pid=''
# End processes with SIGTERM (a background job of a script ignores SIGINT),
# and SIGKILL what is still up after 10 s.
end() { kill -TERM "$@" 2>/dev/null || true
        for _ in $(seq 100); do
          alive=0; for pid in "$@"; do kill -0 "$pid" 2>/dev/null && alive=1; done
          [ "$alive" = 1 ] || break; sleep 0.1
        done
        kill -KILL "$@" 2>/dev/null || true; wait "$@" 2>/dev/null || true; }
# Stop the nodes, the recorder last so that it keeps their final outputs.
stop() { if [ ${#nodes[@]} -gt 0 ]; then end "${nodes[@]}"; fi
         if [ -n "$recorder_pid" ]; then sleep 0.5; end "$recorder_pid"; fi
         nodes=() recorder_pid=''; }
trap stop EXIT
trap 'stop; exit 143' TERM
trap 'stop; exit 130' INT
run() { local name=$1; shift; bash "$root/scripts/run_node.sh" "$name" "${common[@]}" "$@" \
          > "$logs/$name.log" 2>&1 & nodes+=($!); names+=("$name"); }
# A node that ends before the flight is over failed (at start-up, a bad parameter): say
# which, with its log, and stop the others.
failed() { echo "pipeline: $1 stopped (exit code $2) before the flight was over:" >&2
           sed 's/^/  /' "$logs/$1.log" >&2; exit 1; }

if [ "$no_record" = 0 ]; then
  "$venv/bin/recorder" --ros-args "${common[@]}" -p "output:=$record" \
    > "$logs/recorder.log" 2>&1 & recorder_pid=$!
fi
run detector "${detector_args[@]}"
run fault_model
run plant_simulator -p time_scale:=20.0 -p publish_clock:=true -p wait_for_pipeline:=true \
  "${plant_args[@]}"
plant=${nodes[-1]}
while kill -0 "$plant" 2>/dev/null; do
  for k in "${!nodes[@]}"; do
    pid=${nodes[$k]}
    if [ "$pid" != "$plant" ] && ! kill -0 "$pid" 2>/dev/null; then
      code=0; wait "$pid" || code=$?; failed "${names[$k]}" "$code"
    fi
  done
  if [ -n "$recorder_pid" ] && ! kill -0 "$recorder_pid" 2>/dev/null; then
    code=0; wait "$recorder_pid" || code=$?; recorder_pid=''; failed recorder "$code"
  fi
  sleep 0.2
done
code=0; wait "$plant" || code=$?
[ "$code" = 0 ] || failed plant_simulator "$code"
sleep 0.5  # the last outputs in flight
stop; trap - EXIT TERM INT
echo "pipeline summary (logs in $logs)"
grep -ho 'plant_simulator\]: .*' "$logs/plant_simulator.log" | sed 's/^/  /' || true
grep -ho 'detector[.a-z]*\]: .*' "$logs/detector.log" | sed 's/^/  /' || true
grep -q 'fault flag up' "$logs/detector.log" || echo "  detector: the fault flag never rose"
if [ "$no_record" = 0 ]; then
  grep -ho 'recorder[.a-z]*\]: .*' "$logs/recorder.log" | sed 's/^/  /' || true
  echo "  bag: $record"
else
  rm -rf "$logs"
fi
