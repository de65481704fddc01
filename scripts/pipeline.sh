#!/usr/bin/env bash
# Run one scenario through the pipeline: plant simulator, Fault Model and
# detector as separate processes on simulated time; print a summary.
#   scripts/pipeline.sh [--fault-time S] [--seed N] [--duration S] [--manoeuvre M]
#                       [--time-scale X] [--preset P] [--namespace NS]
#                       [--record DIR | --no-record] [-- extra ROS args for the plant simulator]
# --time-scale 20 (the default) runs 20x faster than real time (0: as fast as
# possible; the log times of a recorded bag then lag the stamps). Every run is recorded
# by the bag recorder into a new bag directory, runs/<date>-<time>-seed<N> by
# default (--record DIR names it, --no-record skips it).
set -euo pipefail
source "$(dirname "$0")/env.sh"
plant_args=() detector_args=() namespace='' record='' seed=0 no_record=0
while [ $# -gt 0 ]; do
  case $1 in
    --fault-time) plant_args+=(-p "fault_time:=$2"); shift 2 ;;
    --seed) plant_args+=(-p "seed:=$2"); seed=$2; shift 2 ;;
    --duration) plant_args+=(-p "duration:=$2"); shift 2 ;;
    --manoeuvre) plant_args+=(-p "manoeuvre:=$2"); shift 2 ;;
    --time-scale) plant_args+=(-p "time_scale:=$2"); shift 2 ;;
    --preset) detector_args+=(-p "preset:=$2"); shift 2 ;;
    --namespace) namespace=$2; shift 2 ;;
    --record) record=$2; shift 2 ;;
    --no-record) no_record=1; shift ;;
    --) shift; plant_args+=("$@"); break ;;
    -h|--help) sed -n '2,10p' "$0"; exit 0 ;;
    *) echo "pipeline: unknown option $1" >&2; exit 2 ;;
  esac
done
common=(-p use_sim_time:=true)
if [ -n "$namespace" ]; then common+=(-r "__ns:=$namespace"); fi
logs=$(mktemp -d)
pids=()
recorder_pid=''
# End processes with SIGTERM (a background job of a script ignores SIGINT),
# and SIGKILL what is still up after 10 s.
end() { kill -TERM "$@" 2>/dev/null || true
        for _ in $(seq 100); do
          alive=0; for pid in "$@"; do kill -0 "$pid" 2>/dev/null && alive=1; done
          [ "$alive" = 1 ] || break; sleep 0.1
        done
        kill -KILL "$@" 2>/dev/null || true; wait "$@" 2>/dev/null || true; }
# Stop the nodes, the recorder last so that it keeps their final outputs.
stop() { if [ ${#pids[@]} -gt 0 ]; then end "${pids[@]}"; fi
         if [ -n "$recorder_pid" ]; then sleep 0.5; end "$recorder_pid"; fi; }
trap stop EXIT
run() { local name=$1; shift; bash "$root/scripts/run_node.sh" "$name" "${common[@]}" "$@" \
          > "$logs/$name.log" 2>&1 & pids+=($!); }

if [ "$no_record" = 0 ]; then
  record=${record:-$root/runs/$(date +%Y%m%d-%H%M%S)-seed$seed}
  mkdir -p "$(dirname "$record")"
  "$venv/bin/recorder" --ros-args "${common[@]}" -p "output:=$record" \
    > "$logs/recorder.log" 2>&1 & recorder_pid=$!
fi
run detector "${detector_args[@]}"
run fault_model
bash "$root/scripts/run_node.sh" plant_simulator "${common[@]}" -p time_scale:=20.0 \
  -p publish_clock:=true -p wait_for_pipeline:=true "${plant_args[@]}" \
  > "$logs/plant_simulator.log" 2>&1 || { cat "$logs/plant_simulator.log" >&2; exit 1; }
sleep 0.5  # the last outputs in flight
stop; trap - EXIT
echo "pipeline summary (logs in $logs)"
grep -ho 'plant_simulator\]: .*' "$logs/plant_simulator.log" | sed 's/^/  /'
grep -ho 'detector[.a-z]*\]: .*' "$logs/detector.log" | sed 's/^/  /'
if [ "$no_record" = 0 ]; then
  grep -ho 'recorder[.a-z]*\]: .*' "$logs/recorder.log" | sed 's/^/  /'
  echo "  bag: $record"
fi
