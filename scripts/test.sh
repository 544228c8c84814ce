#!/usr/bin/env bash
# The test command (README, .ci/run): formatting, lints, every Rust test, and the ROS 2 interop
# checks against real rclpy (ROS 2 Jazzy wheels from PyPI) with lifelong_msgs built by colcon.
#   LIFELONG_SKIP_ROS=1 scripts/test.sh    skips the rclpy part (no PyPI access)
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-/var/tmp/lifelong-target}
export CARGO_TERM_COLOR=${CARGO_TERM_COLOR:-never}

# Runs a command in a private network namespace with only loopback up, when we may (root with
# unshare): whatever it starts can reach no network. Tests that open DDS must run this way.
isolated() {
  if [ "$(id -u)" = 0 ] && command -v unshare >/dev/null && command -v ip >/dev/null; then
    unshare -n sh -c 'ip link set lo up && exec "$@"' isolated "$@"
  else
    echo "test.sh: not root or no unshare/ip: running without a private network namespace" >&2
    "$@"
  fi
}

echo "== cargo fmt --check"
cargo fmt --all -- --check
echo "== the vendored ros2-client is 0.12.1 plus patches/ros2-client.diff"
bash scripts/check_ros2_client_patch.sh
echo "== cargo clippy"
cargo clippy --workspace --all-targets --quiet -- -D warnings
echo "== cargo build (tests, examples, benches)"
cargo build --workspace --all-targets --quiet
echo "== cargo test"
isolated cargo test --workspace --offline --quiet 2>&1 | tee "$CARGO_TARGET_DIR/test.log"

# Slurm: a sweep submitted as a job array to a one-node cluster started by the test itself.
#   LIFELONG_SKIP_SLURM=1 scripts/test.sh    skips it (no slurm-wlm and munge, and no apt)
if [ "${LIFELONG_SKIP_SLURM:-0}" = 1 ]; then
  echo "== Slurm skipped (LIFELONG_SKIP_SLURM=1)"
else
  echo "== Slurm: a sweep as a job array on a one-node cluster (slurm-wlm, munge)"
  if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends slurm-wlm munge >/dev/null \
      || { echo "test.sh: cannot install slurm-wlm and munge: LIFELONG_SKIP_SLURM=1 skips this part" >&2; exit 1; }
  fi
  isolated bash tests/interop/slurm_sweep.sh "$CARGO_TARGET_DIR/debug/lifelong"
fi

if [ "${LIFELONG_SKIP_ROS:-0}" = 1 ]; then
  echo "== ROS 2 interop skipped (LIFELONG_SKIP_ROS=1)"
  exit 0
fi
echo "== ROS 2 interop: lifelong_msgs built by colcon, round-tripped through rclpy"
mapfile -t ros < <(scripts/ros_venv.sh)
venv=${ros[0]}; install=${ros[1]}
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
"$CARGO_TARGET_DIR"/debug/examples/cdr_samples > "$work/samples.jsonl"
# The ROS setup scripts read unset variables: no `set -u` while sourcing them.
# shellcheck disable=SC1091
( set +u && source "$venv/bin/activate" && source "$install/setup.bash" \
  && isolated python3 tests/interop/msgs_roundtrip.py "$work/samples.jsonl" "$work/rclpy.jsonl" )
"$CARGO_TARGET_DIR"/debug/examples/cdr_samples --check "$work/rclpy.jsonl"

echo "== ROS 2 interop: a live run watched and steered by rclpy (Fast DDS) and Cyclone DDS"
# shellcheck disable=SC1091
( set +u && source "$venv/bin/activate" && source "$install/setup.bash" \
  && isolated bash tests/interop/live_run.sh "$CARGO_TARGET_DIR/debug/lifelong" )

echo "== ROS 2 interop: a PPO+ICM run's changepoints reach Cyclone DDS near the true shift"
# shellcheck disable=SC1091
( set +u && source "$venv/bin/activate" && isolated bash tests/interop/icm_run.sh "$CARGO_TARGET_DIR/debug/lifelong" )

echo "== No DDS packet leaves loopback with the default config"
if [ "$(id -u)" = 0 ]; then
  command -v tcpdump >/dev/null || apt-get install -y -qq tcpdump >/dev/null 2>&1 \
    || { apt-get update -qq >/dev/null 2>&1 && apt-get install -y -qq tcpdump >/dev/null; }
  bash tests/interop/no_leak.sh "$CARGO_TARGET_DIR/debug/lifelong"
else
  echo "test.sh: not root: the veth capture test needs a network namespace of its own; skipped" >&2
fi
