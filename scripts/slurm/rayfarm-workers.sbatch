#!/bin/bash
# scripts/slurm/rayfarm-workers.sbatch - one rayfarm worker per node of a Slurm allocation.
#
#   sbatch --nodes=8 scripts/slurm/rayfarm-workers.sbatch                    # master too
#   RAYFARM_MASTER=tcp://login1:5555 sbatch --nodes=8 --export=ALL scripts/slurm/rayfarm-workers.sbatch
#
# With RAYFARM_MASTER set, the workers join that master (running on a login
# or service node the compute nodes can reach). Without it, this script
# starts a master on the first node of the allocation (port RAYFARM_PORT,
# default 5555) and prints its endpoint at the top of the job's output:
#   grep endpoint slurm-JOBID.out
#   rayfarm submit --master tcp://NODE:5555 scene.json -o out.png
# Workers use every CPU Slurm gives them on their node. The job ends at
# its time limit or with scancel; the master re-queues the bands of workers
# that go away, so the allocation can also be shrunk or resubmitted.
# CURVE: put keys where every node reads them (`rayfarm keygen
# ~/.rayfarm/keys worker client` on a shared home) and pass
# RAYFARM_KEYS=~/.rayfarm/keys; the master started here then runs with
# --keys, workers use the pair "worker". Without keys it needs
# RAYFARM_INSECURE=1.
# RAYFARM_BIN: directory of the binaries (default: found on PATH);
# RAYFARM_BIND: the master's --bind (default tcp://*:RAYFARM_PORT);
# RAYFARM_MASTER_ARGS, RAYFARM_WORKER_ARGS: more options for either.
#
#SBATCH --job-name=rayfarm-workers
#SBATCH --nodes=2
#SBATCH --ntasks-per-node=1
#SBATCH --exclusive
#SBATCH --time=04:00:00
#SBATCH --output=slurm-%j.out

set -euo pipefail

bin=${RAYFARM_BIN:+$RAYFARM_BIN/}
port=${RAYFARM_PORT:-5555}
master_pid=""

cleanup() {
    if [ -n "$master_pid" ]; then
        kill -TERM "$master_pid" 2>/dev/null || true
        wait "$master_pid" 2>/dev/null || true
    fi
}
trap cleanup EXIT
trap 'exit 1' INT TERM

if [ -z "${RAYFARM_MASTER:-}" ]; then
    host=$(hostname -f 2>/dev/null || hostname)
    keys=()
    if [ -n "${RAYFARM_KEYS:-}" ] && [ -f "$RAYFARM_KEYS/master.pub" ]; then
        keys=(--keys "$RAYFARM_KEYS")
    fi
    "${bin}rayfarm-master" --bind "${RAYFARM_BIND:-tcp://*:$port}" "${keys[@]}" ${RAYFARM_MASTER_ARGS:-} &
    master_pid=$!
    RAYFARM_MASTER=tcp://$host:$port
    # the master is up when it answers a status request (bounded wait)
    for _ in $(seq 1 60); do
        "${bin}rayfarm" status --master "tcp://127.0.0.1:$port" --timeout 2 >/dev/null 2>&1 && break
        kill -0 "$master_pid" 2>/dev/null || { echo "rayfarm-master exited" >&2; exit 1; }
        sleep 1
    done
fi
export RAYFARM_MASTER
echo "rayfarm: master endpoint $RAYFARM_MASTER; ${SLURM_JOB_NUM_NODES:-?} nodes, one worker each"

# One task per node; each worker renders with all CPUs of its node
# (RAYFARM_THREADS, unless set by the caller).
srun --ntasks-per-node=1 --nodes="${SLURM_JOB_NUM_NODES:-1}" --kill-on-bad-exit=0 \
    --export=ALL bash -c \
    'export RAYFARM_THREADS=${RAYFARM_THREADS:-${SLURM_CPUS_ON_NODE:-}}; exec "$0" $RAYFARM_WORKER_ARGS' \
    "${bin}rayfarm-worker"
