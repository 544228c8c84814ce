#!/usr/bin/env bash
# `lifelong sweep --on slurm` against a real one-node Slurm (Debian's slurm-wlm and munge):
# munged, slurmctld and slurmd started here on loopback inside this test's private network
# namespace, stopped and their files removed at the end. Checks:
#   1. a small sweep submitted as a job array finishes, and every run's files equal the same
#      runs made locally byte for byte;
#   2. a task told to stop (scancel --batch --signal=TERM) and requeued resumes from its
#      checkpoint and ends byte-identical to the run made in one go;
#   3. a task that fails (a bad argument in its line of the task table) is reported by --status
#      with its reason while the others finish.
# Usage (root, in a private network namespace: scripts/test.sh does this):
#   tests/interop/slurm_sweep.sh PATH/TO/lifelong
set -euo pipefail
bin=$(realpath "${1:?usage: slurm_sweep.sh PATH/TO/lifelong}")
for tool in munged slurmctld slurmd sbatch squeue scancel scontrol; do
  command -v "$tool" >/dev/null || { echo "slurm_sweep: $tool is missing (apt-get install slurm-wlm munge)" >&2; exit 1; }
done
if ip -o link show | grep -qv ': lo:'; then
  echo "slurm_sweep: this namespace has interfaces besides lo: run it in a private one (unshare -n)" >&2
  exit 1
fi
ip link set lo up
# Slurm resolves even numeric addresses with AI_ADDRCONFIG, which counts no loopback address:
# a veth pair whose both ends stay in this namespace, on a private address, satisfies it. No
# packet can leave: the namespace has no other link.
ip link add lifelong-s0 type veth peer name lifelong-s1
ip addr add 10.254.0.1/24 dev lifelong-s0
ip link set lifelong-s0 up
ip link set lifelong-s1 up

work=$(mktemp -d /tmp/lifelong-slurm.XXXXXX)
cleanup() {
  for pid in slurmd slurmctld munged; do
    [ -f "$work/$pid.pid" ] && kill "$(cat "$work/$pid.pid")" 2>/dev/null || true
  done
  sleep 1
  rm -rf "$work"
}
trap cleanup EXIT
mkdir -p "$work/state" "$work/spool"
head -c 1024 /dev/urandom > "$work/munge.key"
chmod 400 "$work/munge.key"
cat > "$work/slurm.conf" <<EOF
ClusterName=lifelongtest
SlurmctldHost=localhost(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$work/munge.socket
CredType=cred/munge
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/slurmctld.log
SlurmdLogFile=$work/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SchedulerType=sched/builtin
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
KillWait=10
NodeName=localhost NodeAddr=127.0.0.1 CPUs=2 State=UNKNOWN
PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF=$work/slurm.conf
munged -f -S "$work/munge.socket" --key-file="$work/munge.key" --log-file="$work/munged.log" \
  --pid-file="$work/munged.pid" --seed-file="$work/munged.seed"
slurmctld -f "$SLURM_CONF"
slurmd -f "$SLURM_CONF" -N localhost
for _ in $(seq 60); do
  sinfo --noheader -o %t 2>/dev/null | grep -q idle && break
  sleep 0.5
done
sinfo --noheader -o %t | grep -q idle || { echo "slurm_sweep: the node never came up" >&2; tail "$work"/*.log >&2; exit 1; }
cd "$work"

# Polls --status until every run is done (or a limit), printing the last status on failure.
wait_done() {
  local what=$1 limit=$2; shift 2
  for _ in $(seq "$limit"); do
    if "$bin" sweep "$@" --on slurm --status > status.txt 2>&1; then return 0; fi
    sleep 1
  done
  echo "slurm_sweep: $what: not done after ${limit} s" >&2
  cat status.txt >&2; squeue >&2 || true; tail -5 slurm-store/slurm/*/*.log >&2 || true
  exit 1
}
# The run directories of a store (one build, scale, fidelity, budget) in name order.
runs_of() { find "$1/runs" -mindepth 6 -maxdepth 6 -name run.json -printf '%h\n' | sort; }
# Compares two run directories' files that a run's bytes determine.
same_run() {
  for f in metrics.csv train.csv actions.u8 shifts.csv changepoints.csv detection.csv detector_signals.csv; do
    if [ -f "$1/$f" ] || [ -f "$2/$f" ]; then
      cmp "$1/$f" "$2/$f" || { echo "slurm_sweep: $f differs: $1 vs $2" >&2; exit 1; }
    fi
  done
}

# 1. A small sweep on the cluster and the same here.
sweep=(cartpole_stationary --algos random,ppo --seeds 1..2 --steps 4096 --no-ros)
"$bin" sweep "${sweep[@]}" --store slurm-store --on slurm --cpus-per-task 1 --time 10 | tee submit.txt
grep -q "submitted job array [0-9]*: 4 task(s), 1 CPU(s) and 10 min each" submit.txt
wait_done "the small sweep" 240 "${sweep[@]}" --store slurm-store
grep -q "4 run(s): 4 done, 0 running, 0 pending, 0 failed, 0 not submitted" status.txt
"$bin" sweep "${sweep[@]}" --store local-store > local.txt
mapfile -t on_slurm < <(runs_of slurm-store)
mapfile -t here < <(runs_of local-store)
[ "${#on_slurm[@]}" = 4 ] && [ "${#here[@]}" = 4 ] || { echo "slurm_sweep: expected 4 runs each: ${on_slurm[*]} / ${here[*]}" >&2; exit 1; }
for i in 0 1 2 3; do same_run "${on_slurm[$i]}" "${here[$i]}"; done
grep -q '"array_task_id"' "${on_slurm[0]}/run.json" || { echo "slurm_sweep: run.json lacks the Slurm job" >&2; exit 1; }
# Submitted again: nothing is left to run.
"$bin" sweep "${sweep[@]}" --store slurm-store --on slurm --cpus-per-task 1 --time 10 | grep -q "every run has finished: nothing to submit"
echo "slurm_sweep: 4 runs on Slurm, byte-identical to the same runs made here"

# 2. Stopped with SIGTERM mid-run and requeued: it resumes and ends as the run made in one go.
cat > long.yaml <<'EOF'
name: slurm_requeue
world: {kind: cartpole}
algorithm: ppo
seeds: [1]
total_steps: 40960
checkpoint_interval: 2048
EOF
long=(long.yaml --algos ppo --seeds 1 --no-ros)
"$bin" sweep "${long[@]}" --store slurm-store --on slurm --cpus-per-task 1 --time 10 > submit2.txt
job=$(grep -o 'submitted job array [0-9]*' submit2.txt | grep -o '[0-9]*$')
# Its directory appears when its task starts.
run_dir=slurm-store/runs/*/x1/as_configured/40960_steps/slurm_requeue-ppo-seed1
for _ in $(seq 240); do
  ls $run_dir/checkpoints/learner-*.ckpt >/dev/null 2>&1 && break
  sleep 0.5
done
run_dir=$(echo $run_dir)
ls "$run_dir"/checkpoints/learner-*.ckpt >/dev/null 2>&1 || { echo "slurm_sweep: no checkpoint before the stop" >&2; exit 1; }
scancel --batch --signal=TERM "${job}_0"
for _ in $(seq 120); do
  [ -z "$(squeue --noheader --array --jobs="$job" 2>/dev/null)" ] && break
  sleep 0.5
done
grep -q '"status": "interrupted"' "$run_dir/run.json" || { echo "slurm_sweep: the stopped run is not interrupted:" >&2; cat "$run_dir/run.json" >&2; exit 1; }
scontrol requeue "${job}_0"
# Slurm makes a requeued job eligible only some time later (its BeginTime): now, for the test.
scontrol update JobId="${job}_0" StartTime=now
wait_done "the requeued run" 240 "${long[@]}" --store slurm-store
"$bin" sweep "${long[@]}" --store local-store > local2.txt
same_run "$run_dir" "$(runs_of local-store | grep slurm_requeue)"
grep -q '"restart_count": "1"' "$run_dir/run.json" || { echo "slurm_sweep: run.json does not record the requeue:" >&2; cat "$run_dir/run.json" >&2; exit 1; }
echo "slurm_sweep: a task stopped by SIGTERM and requeued resumed and ended byte-identical"

# 3. A task that fails is reported with its reason; the others finish.
bad=(cartpole_stationary --algos random --seeds 3..5 --steps 2048 --no-ros)
"$bin" sweep "${bad[@]}" --store slurm-store --on slurm --cpus-per-task 1 --time 10 --sbatch-arg=--hold > submit3.txt
job=$(grep -o 'submitted job array [0-9]*' submit3.txt | grep -o '[0-9]*$')
table=$(dirname "$(grep -lx "$job" slurm-store/slurm/*/job_id)")/tasks.jsonl
# The middle task asks for an algorithm preset that does not exist.
sed -i '2s/"--algo","random"/"--algo","no_such_algorithm"/' "$table"
grep -q no_such_algorithm "$table"
scontrol release "$job"
for _ in $(seq 240); do
  [ -z "$(squeue --noheader --array --jobs="$job" 2>/dev/null)" ] && break
  sleep 0.5
done
"$bin" sweep "${bad[@]}" --store slurm-store --on slurm --status > status3.txt || true
cat status3.txt
grep -q "3 run(s): 2 done, 0 running, 0 pending, 1 failed, 0 not submitted" status3.txt
grep "random seed 4: failed" status3.txt | grep -q "no_such_algorithm"
echo "slurm_sweep: a failing task is named with its reason, the other two finished"
