#!/usr/bin/env bash
# Reactive Exploration live: a short multi-process PPO+ICM run with a colour swap at step 20480.
# Eclipse Cyclone DDS (an independent DDS implementation) subscribes to the run's changepoint
# topic and must receive a detection of the ICM's forward-model error within three rollouts
# (6144 steps) after the swap. The ICM trains 2 passes per rollout here (the paper's 10 cost
# 3x the wall time; what is tested is the signal and its path, not the paper's schedule).
# rclpy turns the learner's entropy coefficient as `ros2 param set` would, and the run's MCAP
# recording is read back by Foxglove's own Python readers.
# Run inside a private network namespace with the ROS venv (scripts/test.sh does both).
#   usage: icm_run.sh LIFELONG_BINARY
set -euo pipefail
bin=$1
here=$(cd "$(dirname "$0")/../.." && pwd)
work=$(mktemp -d)
trap 'kill $(jobs -p) 2>/dev/null || true; rm -rf "$work"' EXIT
export ROS_DOMAIN_ID=38 ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST RUST_LOG=warn,rustdds=off PYTHONUNBUFFERED=1
ns=/icm_interop/seed1
swap=20480

cat > "$work/icm.yaml" <<YAML
name: icm_interop
world: {kind: jellybean}
shifts:
  - kind: colour_swap
    schedule: {kind: once, at: $swap}
algorithm: {preset: ppo_icm, curiosity: {epochs: 2}}
total_steps: 36864
ros: {namespace: $ns}
YAML

python3 -u "$here/tests/interop/cyclone_peer.py" echo-changepoints --ns $ns --detected-only \
  --component icm/forward_error --count 1 --timeout 240 > "$work/cyclone.log" 2> "$work/cyclone.err" &
echo_pid=$!
"$bin" run "$work/icm.yaml" --out "$work/runs" > "$work/run.log" 2>&1 &
run_pid=$!
if python3 -u "$here/tests/interop/rclpy_params.py" $ns learner algorithm.ent_coef 0.001 -1 > "$work/params.log" 2>&1; then
  echo "$(cat "$work/params.log")"
else
  echo "FAIL rclpy_params"; cat "$work/params.log"
  if kill -0 $run_pid 2>/dev/null; then echo "  the run was still going"
  else echo "  the run had ended:"; tail -n 3 "$work/run.log"; fi
  exit 1
fi
if ! wait $run_pid; then
  echo "FAIL run"; cat "$work/run.log"; exit 1
fi
echo "ok   run: $(grep -E '^[0-9]+ steps' "$work/run.log")"
if ! wait $echo_pid; then
  echo "FAIL cyclone received no ICM changepoint"; cat "$work/cyclone.log" "$work/cyclone.err"
  cat "$work"/runs/*/changepoints.csv; exit 1
fi
line=$(tail -n 1 "$work/cyclone.log")
step=$(echo "$line" | sed -E 's/.*step ([0-9]+).*/\1/')
if [ "$step" -ge $swap ] && [ "$step" -le $((swap + 6144)) ]; then
  echo "ok   cyclone: $line (the swap was at $swap)"
else
  echo "FAIL cyclone: $line, expected a step in [$swap, $((swap + 6144))]"; exit 1
fi
dir=$(ls -d "$work"/runs/*)
for f in curiosity.csv detection.csv train.csv; do
  [ -s "$dir/$f" ] || { echo "FAIL $f missing"; exit 1; }
done
echo "ok   detection.csv: $(grep 'icm/forward_error' "$dir/detection.csv")"
# The header and one row: the value taken (the refused one and the declared values are no rows).
if [ "$(wc -l < "$dir/params.csv")" = 2 ] \
  && grep -qE '^[0-9]+,learner,algorithm.ent_coef,0,0.001$' "$dir/params.csv"; then
  echo "ok   params.csv: $(tail -n 1 "$dir/params.csv")"
else
  echo "FAIL params.csv: expected the header and one algorithm.ent_coef row"; cat "$dir/params.csv" 2>&1; exit 1
fi
python3 -u "$here/tests/interop/read_mcap.py" "$dir"
