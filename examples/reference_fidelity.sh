#!/usr/bin/env bash
# The paper's claims re-measured with the reference code's quirks (docs/fidelity.md), at the
# paper's scale (2e6 steps, shifts every 5e5), seed by seed so that an interrupted sweep still
# leaves paired results:
#
#   Colour-Swap  PPO and PPO+ICM with every quirk (`--fidelity reference`: the policy's inputs
#                divided by 255 and the ICM on the reference's pairs), and PPO+ICM with the
#                scaling alone (true pairs), so the report says which of the two the result needs;
#   Rotation     PPO and PPO+ICM with every quirk, and both as corrected;
#   stationary   PPO with and without the scaling (what the paper's "5e5 steps suffice to
#                converge" means under each).
#
#   examples/reference_fidelity.sh [OUT] [colour_swap|rotation|stationary ...]
#   SEEDS="4 5" examples/reference_fidelity.sh OUT rotation    # only some seeds (default 1-5)
#
# Runs go one after another (each run's five processes fill two cores): about 10 min a PPO run
# and 17-20 min a PPO+ICM run on a 2-core machine with nothing else running. Run the script
# again after an interruption: `lifelong sweep` skips finished runs and resumes interrupted ones
# from their last checkpoint. Set LIFELONG to a copy of the release binary that no build will
# replace while the runs go on; `nice` it if you work beside it. Then `lifelong report OUT/<part>`.
set -euo pipefail
out=${1:-runs/reference_fidelity}
shift || true
parts=("$@")
[ ${#parts[@]} -gt 0 ] || parts=(colour_swap rotation stationary)
bin=${LIFELONG:-}
if [ -z "$bin" ]; then
  cargo build --release -q -p lifelong
  bin=${CARGO_TARGET_DIR:-target}/release/lifelong
fi
# A failed run (a node starved past its patience, say) does not stop the rest: the next call of
# this script resumes it from its last checkpoint.
sweep() { "$bin" sweep "$@" --no-ros || echo "reference_fidelity: a run failed; run the script again to resume it" >&2; }
for part in "${parts[@]}"; do
  for seed in ${SEEDS:-1 2 3 4 5}; do
    case $seed in
      ''|*[!0-9]*) echo "SEEDS: '$seed' is not a seed: expected non-negative integers, e.g. SEEDS=\"4 5\"" >&2; exit 2 ;;
    esac
    case $part in
      colour_swap)
        sweep jbw_colour_swap --algos ppo,ppo_icm --fidelity reference --seeds "$seed" --out "$out/colour_swap"
        sweep jbw_colour_swap --algos ppo_icm --fidelity vision_scaled_by_255 --seeds "$seed" --out "$out/colour_swap"
        ;;
      rotation)
        sweep jbw_rotation --algos ppo,ppo_icm --fidelity reference --seeds "$seed" --out "$out/rotation"
        sweep jbw_rotation --algos ppo,ppo_icm --fidelity corrected --seeds "$seed" --out "$out/rotation"
        ;;
      stationary)
        sweep jbw_stationary --algos ppo --fidelity reference --seeds "$seed" --out "$out/stationary"
        sweep jbw_stationary --algos ppo --fidelity corrected --seeds "$seed" --out "$out/stationary"
        ;;
      *) echo "unknown part $part: expected colour_swap, rotation or stationary" >&2; exit 2 ;;
    esac
  done
  "$bin" report "$out/$part"
done
