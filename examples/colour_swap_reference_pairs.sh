#!/usr/bin/env bash
# Does the paper's PPO+ICM result depend on how its code pairs the ICM's training data? The
# reference trains the ICM on each state with the *next transition in the shuffled minibatch*'s
# state (docs/paper_setup.md section 7: a bug); this crate trains on true successors. This runs PPO+ICM with the
# reference's pairs (preset ppo_icm_reference_pairs) on the paper's Colour-Swap for the first
# interval after the first swap (1e6 steps, the swap at 5e5), seeds 1-3, and reports it beside
# the PPO and PPO+ICM runs of examples/colour_swap_headline.sh paper over the same 1e6 steps.
#
#   examples/colour_swap_reference_pairs.sh [HEADLINE_DIR] [OUT]
#
# About 10 min a run on 2 cores with nothing else running. Finished runs are skipped.
set -euo pipefail
headline=${1:-runs/colour_swap_headline_paper}
out=${2:-runs/colour_swap_reference_pairs}
bin=${LIFELONG:-}
if [ -z "$bin" ]; then
  cargo build --release -q -p lifelong
  bin=${CARGO_TARGET_DIR:-target}/release/lifelong
fi
mkdir -p "$out"
for seed in 1 2 3; do
  dir="$out/jbw_colour_swap-ppo_icm_reference_pairs-seed$seed"
  if grep -q '"status": "finished"' "$dir/run.json" 2>/dev/null; then
    echo "== seed $seed: finished before, skipped"; continue
  fi
  echo "== ppo_icm_reference_pairs seed $seed"
  "$bin" run jbw_colour_swap --algo ppo_icm_reference_pairs --steps 1000000 --seed $seed \
    --no-ros --out "$out" --force | tail -n 3
done
# One directory with all three algorithms, compared over their common first 1e6 steps.
cmp="$out/compared_first_1e6"
mkdir -p "$cmp"
for seed in 1 2 3; do
  for run in "$headline/jbw_colour_swap-ppo-seed$seed" "$headline/jbw_colour_swap-ppo_icm-seed$seed" \
             "$out/jbw_colour_swap-ppo_icm_reference_pairs-seed$seed"; do
    [ -d "$run" ] && ln -sfn "$(cd "$run" && pwd)" "$cmp/$(basename "$run")"
  done
done
"$bin" report "$cmp" --until 1000000
