#!/usr/bin/env bash
# The science issue's grid at the paper's scale (2e6 steps, shifts every 5e5), seed by seed, every
# cell from one binary: {corrected inputs, inputs divided by 255} x {PPO, PPO+ICM} on Colour-Swap
# and on Rotation, and on Colour-Swap PPO+ICM with the reference's ICM pairs under the scaling
# too (docs/fidelity.md). Nine runs a seed; about 80 minutes a seed on 2 cores with nothing beside.
#
#   LIFELONG=/path/to/frozen/lifelong examples/seed_grid.sh run OUT [SEEDS]     # default 1..10
#   PARTS=rotation LIFELONG=... examples/seed_grid.sh run OUT 2                   # one part only
#   examples/seed_grid.sh collect OUT DEST                                        # copy CSVs
#
# `run` goes seed by seed (all nine cells of seed 1, then seed 2, ...), so an interrupted campaign
# leaves whole seeds; run it again and `lifelong sweep` skips finished runs and resumes the
# interrupted one from its checkpoint. LIFELONG must be a copy of a release binary that no build
# replaces (each run.json records its commit, profile and kernel; `lifelong report` warns when a
# comparison mixes them). `collect` copies each finished run's small files (no action log, no
# checkpoints, no detector signals) into DEST/<part>/runs/, for committing seed by seed.
set -euo pipefail
cmd=${1:?usage: seed_grid.sh run OUT [SEEDS] | collect OUT DEST}
out=${2:?OUT: the folder of the run directories}
case $cmd in
  run)
    bin=${LIFELONG:?LIFELONG: a frozen copy of the release binary}
    seeds=${3:-1 2 3 4 5 6 7 8 9 10}
    # A part of a seed is run on one machine, whole: a session that ends mid-part loses the
    # part's runs with its machine, and the next runs that part again (PARTS=rotation, say).
    parts=${PARTS:-colour_swap rotation}
    # `nice` orders processes within one scheduling group only: Linux's autogroups give every
    # session (a terminal, a `setsid` job) an equal share whatever its nice, so a campaign started
    # with setsid takes up to a core from a build in another terminal. Its group's weight is left
    # alone on purpose: at autogroup nice 19 under a two-core build the learner and curiosity
    # nodes got so little CPU that the env waited out its 60 s patience for an action and the run
    # failed (Rotation ppo_icm seed 3, 2026-12-23; rerun from the start).
    sweep() { nice -n 19 "$bin" sweep "$@" --no-ros || echo "seed_grid: a run failed; run again to resume it" >&2; }
    for seed in $seeds; do
      case $seed in ''|*[!0-9]*) echo "SEEDS: '$seed' is not a seed" >&2; exit 2 ;; esac
      case " $parts " in *" colour_swap "*)
        sweep jbw_colour_swap --algos ppo,ppo_icm --fidelity corrected --seeds "$seed" --out "$out/colour_swap"
        sweep jbw_colour_swap --algos ppo,ppo_icm --fidelity vision_scaled_by_255 --seeds "$seed" --out "$out/colour_swap"
        sweep jbw_colour_swap --algos ppo_icm --fidelity reference --seeds "$seed" --out "$out/colour_swap" ;;
      esac
      case " $parts " in *" rotation "*)
        sweep jbw_rotation --algos ppo,ppo_icm --fidelity corrected --seeds "$seed" --out "$out/rotation"
        sweep jbw_rotation --algos ppo,ppo_icm --fidelity vision_scaled_by_255 --seeds "$seed" --out "$out/rotation" ;;
      esac
      echo "seed_grid: seed $seed done"
    done
    ;;
  collect)
    dest=${3:?DEST: the folder for the CSV files, e.g. docs/results/grid}
    # PARTS names other parts (examples/dose_response.sh collects its own with it).
    for part in ${PARTS:-colour_swap rotation}; do
      for run in "$out/$part"/*/; do
        [ -f "$run/run.json" ] && grep -q '"status": "finished"' "$run/run.json" || continue
        to="$dest/$part/runs/$(basename "$run")"
        mkdir -p "$to"
        for f in config.resolved.json run.json metrics.csv train.csv shifts.csv changepoints.csv \
                 detection.csv commands.csv curiosity.csv params.csv; do
          [ -f "$run/$f" ] && cp "$run/$f" "$to/"
        done
      done
    done
    ;;
  *) echo "unknown command $cmd: expected run or collect" >&2; exit 2 ;;
esac
