#!/usr/bin/env bash
# The main job (README): builds the release binary and runs `lifelong demo`, which validates every
# experiment preset, runs the node graph (random policy, PPO, PPO+ICM under a colour swap) and
# walks both worlds under their shifts, then prints where the results are.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-/var/tmp/lifelong-target}
cargo build --release -p lifelong --quiet
exec "$CARGO_TARGET_DIR"/release/lifelong demo "$@"
