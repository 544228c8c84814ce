#!/usr/bin/env bash
# The science issue's dose-response of the input scaling: JellyBean's vision divided by N before
# the policy (`--fidelity vision_divisor=N`; 255 is the reference's quirk, 1 the corrected
# inputs), every run from one frozen binary, seed by seed:
#   stationary:  PPO on JellyBean-Base, 5e5 steps, N in 1 4 16 64 255;
#   colour_swap: PPO and PPO+ICM on Colour-Swap at the paper's 2e6 steps, N in 4 16 64 (N = 1
#                and 255 are the grid's corrected and vision_scaled_by_255 cells, same binary).
#
#   LIFELONG=/path/to/frozen/lifelong examples/dose_response.sh run OUT [SEEDS]   # default 1..5
#   PARTS=stationary LIFELONG=... examples/dose_response.sh run OUT 2              # one part only
#   examples/dose_response.sh collect OUT DEST                                     # copy CSVs
#
# As examples/seed_grid.sh (whose `collect` this one calls): an interrupted campaign is run again and `lifelong sweep` skips the
# finished runs and resumes the interrupted one; `collect` copies each finished run's small files
# into DEST/<part>/runs/ for committing.
set -euo pipefail
cmd=${1:?usage: dose_response.sh run OUT [SEEDS] | collect OUT DEST}
out=${2:?OUT: the folder of the run directories}
case $cmd in
  run)
    bin=${LIFELONG:?LIFELONG: a frozen copy of the release binary}
    seeds=${3:-1 2 3 4 5}
    parts=${PARTS:-stationary colour_swap}
    sweep() { nice -n 19 "$bin" sweep "$@" --no-ros || echo "dose_response: a run failed; run again to resume it" >&2; }
    # The short part first, for every seed: its curve answers sooner.
    case " $parts " in *" stationary "*)
      for seed in $seeds; do
        case $seed in ''|*[!0-9]*) echo "SEEDS: '$seed' is not a seed" >&2; exit 2 ;; esac
        for n in 1 4 16 64 255; do
          sweep jbw_stationary --algos ppo --fidelity "vision_divisor=$n" --seeds "$seed" --steps 500000 --out "$out/stationary"
        done
        echo "dose_response: stationary seed $seed done"
      done ;;
    esac
    case " $parts " in *" colour_swap "*)
      for seed in $seeds; do
        for n in 4 16 64; do
          sweep jbw_colour_swap --algos ppo,ppo_icm --fidelity "vision_divisor=$n" --seeds "$seed" --out "$out/colour_swap"
        done
        echo "dose_response: colour_swap seed $seed done"
      done ;;
    esac
    ;;
  collect)
    dest=${3:?DEST: the folder for the CSV files, e.g. docs/results/dose_response}
    PARTS="stationary colour_swap" exec bash "$(dirname "$0")/seed_grid.sh" collect "$out" "$dest"
    ;;
  *) echo "usage: dose_response.sh run OUT [SEEDS] | collect OUT DEST" >&2; exit 2 ;;
esac
