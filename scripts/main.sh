#!/usr/bin/env bash
# The main job (README): builds the release binary and runs `lifelong demo`, which validates every
# experiment preset, runs the node graph (random policy, PPO, PPO+ICM under a colour swap) and
# walks both worlds under their shifts, then prints where the results are.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-/var/tmp/lifelong-target}
if [ ! -x "$CARGO_TARGET_DIR/release/lifelong" ]; then
  echo "main.sh: building the release binary into $CARGO_TARGET_DIR (the first build compiles burn, RustDDS and iceoryx2: about 10 minutes on 2 cores; later builds take seconds)" >&2
else
  echo "main.sh: bringing the release binary in $CARGO_TARGET_DIR up to date" >&2
fi
cargo build --release -p lifelong --quiet
exec "$CARGO_TARGET_DIR"/release/lifelong demo "$@"
