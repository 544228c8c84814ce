#!/usr/bin/env bash
# The paper's headline (docs/paper_setup.md section 6, claim 4): on Colour-Swap, PPO collapses after the first
# swap and PPO+ICM recovers, significantly (Wilcoxon rank-sum, p < 0.05, 5 seeds).
#
#   examples/colour_swap_headline.sh [paper|quick] [OUT]
#
# paper: jbw_colour_swap as published: colours swap every 5e5 steps, 2e6 steps, seeds 1..5,
#        PPO and PPO+ICM (alpha 0.85, scale_s 0.01, the ICM trained 10 passes per rollout).
#        On a 2-core machine with nothing else running: about 10 min per PPO run and 28 min
#        per PPO+ICM run (3,300 and 1,200 steps/s), about 3 h for all ten.
# quick: one swap at 1.5e5 that stays, 3e5 steps, same seeds and algorithms: the first
#        interval after the swap is what the test compares (about 30 min in all on 2 cores).
#
# Runs go one after another (each run's five processes fill the cores). Run the script again
# after an interruption: finished runs are skipped, interrupted ones resume from their last
# checkpoint (every 1e5 steps). Then `lifelong report` writes OUT/report.md with the
# medians, the rank-sum tests and the detection summary.
set -euo pipefail
scale=${1:-quick}
out=${2:-runs/colour_swap_headline_$scale}
bin=${LIFELONG:-}
if [ -z "$bin" ]; then
  cargo build --release -q -p lifelong
  bin=${CARGO_TARGET_DIR:-target}/release/lifelong
fi
mkdir -p "$out"
case $scale in
  paper) config=jbw_colour_swap ;;
  quick)
    config=$out/colour_swap_quick.yaml
    cat > "$config" <<'YAML'
name: jbw_colour_swap_quick
description: "Colour-Swap, quick scale: one swap at 1.5e5 steps that stays, 3e5 steps."
world: {kind: jellybean}
shifts:
  - kind: colour_swap
    schedule: {kind: window, start: 150000, end: 300000}
algorithm: ppo
total_steps: 300000
YAML
    ;;
  *) echo "usage: $0 [paper|quick] [OUT]" >&2; exit 2 ;;
esac
# Seed by seed, both algorithms, so an interrupted sweep still leaves paired results.
for seed in 1 2 3 4 5; do
  for algo in ppo ppo_icm; do
    name=$( [ "$scale" = paper ] && echo jbw_colour_swap || echo jbw_colour_swap_quick )
    dir="$out/$name-$algo-seed$seed"
    if grep -q '"status": "finished"' "$dir/run.json" 2>/dev/null; then
      echo "== $algo seed $seed: finished before, skipped"; continue
    fi
    if ls "$dir"/checkpoints/learner-*.ckpt > /dev/null 2>&1; then
      echo "== $algo seed $seed: resumed from its last checkpoint"
      if "$bin" run --resume "$dir" --no-ros | tail -n 3; then continue; fi
      echo "== $algo seed $seed: could not resume; starting afresh"
    fi
    echo "== $algo seed $seed"
    "$bin" run "$config" --algo $algo --seed $seed --no-ros --out "$out" --force | tail -n 3
  done
done
"$bin" report "$out"
