#!/usr/bin/env bash
# A live run watched and steered by two independent DDS implementations: real rclpy (ROS 2 Jazzy,
# Fast DDS) and Eclipse Cyclone DDS. Each sees the run's changepoints and shift events, and a
# shift each injects is applied at a logged step; a bad command is refused with its reason;
# rclpy also reads the run's /clock (sim time = step) and its nodes' lines on /rosout, and lists
# its five nodes and what the env node publishes from the ROS graph (ros2 node list / info).
# Run inside a private network namespace with the ROS venv and lifelong_msgs sourced
# (scripts/test.sh does all three).   usage: live_run.sh LIFELONG_BINARY
set -euo pipefail
bin=$1
passed=0 failed=0
here=$(cd "$(dirname "$0")/../.." && pwd)
work=$(mktemp -d)
trap 'kill $(jobs -p) 2>/dev/null || true; rm -rf "$work"' EXIT
export ROS_DOMAIN_ID=37 ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST RUST_LOG=warn,rustdds=off PYTHONUNBUFFERED=1
ns=/interop/seed1

cat > "$work/interop.yaml" <<'YAML'
name: interop
description: "Reward inversion every 20480 steps (10 rollouts), for the live interop test; it runs until the test stops it."
world: {kind: jellybean}
shifts:
  - kind: reward_inversion
    schedule: {kind: toggle, period: 20480}
algorithm: random
total_steps: 50000000
ros: {namespace: /interop/seed1}
YAML

# The run is far longer than the test (50M steps, about 1.5 h here): the peers below never race its
# end however fast or loaded the machine is, and the test stops it with SIGTERM once they are done,
# which is also how a user stops a run (files flushed, status interrupted, exit 130).
py=(python3 -u)
# rclpy's graph check starts first, as a ROS user's tool left running would. With
# ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST there is no multicast: Fast DDS probes only the first
# few participant slots of the domain by unicast, and RustDDS the first 12, so a tool that
# starts after a dozen participants (the run's seven, the peers below, the tools of the checks)
# lands on a slot neither probes, and sees only the nodes on the first slots (in 3 of 9 runs
# with debug binaries, whose nodes start later than the Python peers: docs/ros.md).
"${py[@]}" "$here/tests/interop/rclpy_graph.py" $ns > "$work/rclpy_graph.log" 2>&1 &
graph_rclpy=$!
"$bin" run "$work/interop.yaml" --out "$work/runs" > "$work/run.log" 2>&1 &
run_pid=$!

"${py[@]}" "$here/examples/rclpy/echo_changepoints.py" --ns $ns --detected-only --count 1 --timeout 90 > "$work/rclpy_echo.log" 2>&1 &
echo_rclpy=$!
"${py[@]}" "$here/tests/interop/cyclone_peer.py" echo-changepoints --ns $ns --detected-only --count 1 --timeout 90 > "$work/cyclone_echo.log" 2>&1 &
echo_cyclone=$!
"${py[@]}" "$here/tests/interop/cyclone_peer.py" echo-shifts --ns $ns --count 1 --timeout 90 > "$work/cyclone_shifts.log" 2>&1 &
shifts_cyclone=$!
# A burst: 1,000 commands in about a second, each through the env and back (a rotation of 45
# degrees, refused there, so the run keeps its room for the injections below), every one answered.
"${py[@]}" "$here/tests/interop/cyclone_peer.py" flood --ns $ns --count 1000 --kind rotation --degrees 45 --id flood --timeout 90 > "$work/cyclone_flood.log" 2>&1 &
flood_cyclone=$!

ok() { echo "ok   $*"; passed=$((passed + 1)); }
fail() { echo "FAIL $*"; failed=$((failed + 1)); }
expect() { # expect CODE NAME COMMAND...
  local want=$1 name=$2; shift 2
  set +e; "$@" > "$work/$name.log" 2>&1; local got=$?; set -e
  if [ "$got" = "$want" ]; then ok "$name (exit $got): $(tail -n 1 "$work/$name.log")"
  else fail "$name: exit $got, expected $want"; cat "$work/$name.log"; fi
}
expect 0 rclpy_inject "${py[@]}" "$here/examples/rclpy/inject_shift.py" --ns $ns rotation --degrees 180 --duration 20000 --id rclpy-rot --timeout 60
# ROS's default publisher profile (reliable, volatile), as `ros2 topic pub` and a plain rclpy
# create_publisher(..., 10) use: the scheduler's volatile reader matches it too.
expect 0 rclpy_inject_volatile "${py[@]}" "$here/examples/rclpy/inject_shift.py" --ns $ns reward_inversion --duration 1000 --id rclpy-volatile --volatile --timeout 60
expect 2 rclpy_inject_bad "${py[@]}" "$here/examples/rclpy/inject_shift.py" --ns $ns rotation --degrees 45 --id rclpy-bad --timeout 60
expect 0 cyclone_inject "${py[@]}" "$here/tests/interop/cyclone_peer.py" inject --ns $ns --kind gw_swap --duration 20000 --id cyclone-gw --timeout 60
# An id used before: the old answer in the results' history is not taken for the new command's.
expect 2 rust_inject_reused_id "$bin" inject gw_swap --ns $ns --duration 100 --id cyclone-gw --timeout 30
# A stranger (Cyclone DDS) answers "accepted" to forged-1 every 20 ms and writes progress and
# changepoints at step 2^64-1: inject reports the scheduler's refusal (a cartpole command for a
# jellybean run) and warns of the forged answers; the run's recording keeps none of it (below).
"${py[@]}" "$here/tests/interop/cyclone_peer.py" forge --ns $ns --id forged-1 --timeout 15 > "$work/cyclone_forge.log" 2>&1 &
forge_cyclone=$!
sleep 2
expect 2 rust_inject_forged_answers "$bin" inject gw_swap --world cartpole --ns $ns --id forged-1 --timeout 30
if grep -q "forged-1: rejected: world is" "$work/rust_inject_forged_answers.log" \
   && grep -q "answer(s) to forged-1 on $ns/shift/result from participants other than the scheduler's" "$work/rust_inject_forged_answers.log"; then
  ok "forged answers ignored: $(grep -o 'ignored [0-9]* answer(s)' "$work/rust_inject_forged_answers.log")"
else fail "forged answers"; cat "$work/rust_inject_forged_answers.log"; fi
expect 0 rust_echo "$bin" echo shifts --ns $ns --count 1 --timeout 60
expect 0 rclpy_clock "${py[@]}" "$here/tests/interop/rclpy_clock.py"
expect 0 rclpy_rosout "${py[@]}" "$here/tests/interop/rclpy_rosout.py" interop.seed1.env "shift reward_inversion"
# A live setting turned as `ros2 param set` turns it: refused out of range, taken in range.
expect 0 rclpy_params "${py[@]}" "$here/tests/interop/rclpy_params.py" $ns curiosity changepoint.threshold 10.5 -1
# A second run on the same namespace and domain is refused from the ROS graph, and leaves nothing.
expect 1 second_run_same_ns "$bin" run "$work/interop.yaml" --out "$work/second" --steps 1000
# Refused by whichever sign of the live run comes first: its plan and progress, or its
# launcher's claim on the namespace.
if grep -qE "another run is live in namespace $ns on ROS domain 37|another launcher \(pid [0-9]+\) claimed namespace $ns on ROS domain 37 first" "$work/second_run_same_ns.log" && [ ! -e "$work/second" ]; then
  ok "second run refused: $(grep -oE 'another (run is live|launcher \(pid [0-9]+\) claimed)[^(:]*' "$work/second_run_same_ns.log" | head -n 1)"
else fail "second run on $ns"; cat "$work/second_run_same_ns.log"; fi
for pair in "cyclone_forge:$forge_cyclone" "rclpy_echo:$echo_rclpy" "cyclone_echo:$echo_cyclone" "cyclone_shifts:$shifts_cyclone" "rclpy_graph:$graph_rclpy" "cyclone_flood:$flood_cyclone"; do
  name=${pair%%:*}; pid=${pair#*:}
  if wait "$pid"; then ok "$name: $(tail -n 1 "$work/$name.log")"; else fail "$name"; cat "$work/$name.log"; fi
done
# A live setting takes effect at the curiosity node's next rollout: stopping the run before it
# would leave the change unapplied and unlogged (as it should), so wait for its row first.
for _ in $(seq 1 600); do
  grep -q ',curiosity,changepoint.threshold,' "$(ls -d "$work"/runs/* | head -n 1)/params.csv" 2>/dev/null && break
  sleep 0.1
done
kill -TERM $run_pid
set +e; wait $run_pid; run_exit=$?; set -e
if [ "$run_exit" = 130 ] && grep -q 'run interrupted at step' "$work/run.log"; then ok "run stopped by SIGTERM (exit 130): $(grep -o 'run interrupted at step [0-9]*' "$work/run.log")"
else fail "run: exit $run_exit, expected 130 after SIGTERM"; cat "$work/run.log"; fi

dir=$(ls -d "$work"/runs/*)
for id in rclpy-rot rclpy-volatile cyclone-gw; do
  if grep -q ",injected,$id\$" "$dir/shifts.csv"; then ok "$id applied: $(grep ",injected,$id\$" "$dir/shifts.csv" | head -n 1)"
  else fail "$id is not in shifts.csv"; cat "$dir/shifts.csv"; fi
done
if grep -q '^rclpy-bad,rotation,0,0,0,0,.*rotation of 45 degrees' "$dir/commands.csv"; then ok "rclpy-bad refused and logged"
else fail "rclpy-bad"; cat "$dir/commands.csv"; fi
# The change applies at the curiosity node's next rollout, logged with that step.
# The header and one row: the value taken (the refused one and the declared values are no rows).
if [ "$(wc -l < "$dir/params.csv")" = 2 ] && grep -qE '^[0-9]+,curiosity,changepoint.threshold,10,10.5$' "$dir/params.csv"; then
  ok "params.csv: $(tail -n 1 "$dir/params.csv")"
else fail "params.csv: expected the header and one changepoint.threshold row"; cat "$dir/params.csv" 2>&1; fi
if grep -q "the recording left out [0-9]* messages from 1 participant outside the run" "$work/run.log" \
   && grep -q "the progress shown left out [0-9]* messages from 1 participant outside the run" "$work/run.log" \
   && python3 "$here/tests/interop/read_mcap.py" "$dir" --forged-absent > "$work/mcap_forged.log" 2>&1; then
  ok "the Cyclone forger's messages left out of the bar and of ros.mcap: $(tail -n 1 "$work/mcap_forged.log")"
else fail "forged messages"; grep -i "left out" "$work/run.log"; cat "$work/mcap_forged.log"; fi
flooded=$(grep -c '^flood-' "$dir/commands.csv" || true)
if [ "$flooded" = 1000 ]; then ok "flood: 1000 commands in commands.csv, $(grep -c '^flood-[0-9]*,rotation,0,0,0,0,' "$dir/commands.csv" || true) refused, as they should be"
else fail "flood: $flooded of 1000 commands in commands.csv"; fi
echo "interop: $passed passed, $failed failed"
[ "$failed" = 0 ]
