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
# its time limit or with scancel (exit status 0: that is how it stops); it
# fails (1) when the master it starts exits or does not answer in time.
# The master re-queues the bands of workers that go away, so the
# allocation can also be shrunk or resubmitted.
# CURVE: put keys where every node reads them (`rayfarm keygen
# ~/.rayfarm/keys worker client` on a shared home) and pass
# RAYFARM_KEYS=~/.rayfarm/keys; the master started here then runs with
# --keys, workers use the pair "worker". Without keys it needs
# RAYFARM_INSECURE=1.
# RAYFARM_BIN: directory of the binaries (default: found on PATH);
# RAYFARM_BIND: the master's --bind (default tcp://*:RAYFARM_PORT), which
# then also decides the endpoint given to the workers (this node's name
# for a wildcard address, the address itself otherwise; a port of * is the
# one the master got);
# RAYFARM_MASTER_ARGS, RAYFARM_WORKER_ARGS: more options for either;
# RAYFARM_MASTER_WAIT: seconds the master may take to answer (60).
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
wait_s=${RAYFARM_MASTER_WAIT:-60}
master_pid=""
srun_pid=""
tmp=""

# Stops the workers' step and the master this script started.
cleanup() {
    trap - TERM INT
    if [ -n "$srun_pid" ]; then
        kill -TERM "$srun_pid" 2>/dev/null || true
        wait "$srun_pid" 2>/dev/null || true
    fi
    if [ -n "$master_pid" ]; then
        kill -TERM "$master_pid" 2>/dev/null || true
        wait "$master_pid" 2>/dev/null || true
    fi
    [ -z "$tmp" ] || rm -rf "$tmp"
}
trap cleanup EXIT
# scancel and the time limit send SIGTERM: the normal end of this job, so
# it exits 0 once the workers and the master have stopped.
trap 'echo "rayfarm: stopping (signal)"; exit 0' TERM INT

if [ -z "${RAYFARM_MASTER:-}" ]; then
    keys=()
    if [ -n "${RAYFARM_KEYS:-}" ] && [ -f "$RAYFARM_KEYS/master.pub" ]; then
        keys=(--keys "$RAYFARM_KEYS")
    fi
    tmp=$(mktemp -d "${TMPDIR:-/tmp}/rayfarm-slurm.XXXXXX")
    bind=${RAYFARM_BIND:-tcp://*:$port}
    "${bin}rayfarm-master" --bind "$bind" --endpoint-file "$tmp/endpoint" "${keys[@]}" \
        ${RAYFARM_MASTER_ARGS:-} &
    master_pid=$!
    # The master writes the endpoint it bound (tcp://0.0.0.0:PORT for
    # tcp://*:PORT, the real port for tcp://HOST:*) once it listens. Workers
    # get this node's name for a wildcard address, the address otherwise;
    # the readiness check asks the same endpoint (loopback for a wildcard).
    bound=""
    check=""
    ready=0
    deadline=$((SECONDS + wait_s))
    while [ "$SECONDS" -lt "$deadline" ]; do
        kill -0 "$master_pid" 2>/dev/null || {
            echo "rayfarm: rayfarm-master exited (--bind $bind); see its messages above" >&2
            master_pid=""
            exit 1
        }
        if [ -z "$bound" ] && [ -s "$tmp/endpoint" ]; then
            bound=$(head -n 1 "$tmp/endpoint")
            case $bound in
            tcp://0.0.0.0:* | tcp://\[::\]:*)
                RAYFARM_MASTER=tcp://$(hostname -f 2>/dev/null || hostname):${bound##*:}
                check=tcp://127.0.0.1:${bound##*:}
                ;;
            *)
                RAYFARM_MASTER=$bound
                check=$bound
                ;;
            esac
        fi
        if [ -n "$check" ] &&
            "${bin}rayfarm" status --master "$check" --timeout 2 >/dev/null 2>&1; then
            ready=1
            break
        fi
        sleep 1
    done
    if [ "$ready" != 1 ]; then
        echo "rayfarm: rayfarm-master (--bind $bind) did not answer ${check:-on any endpoint} within $wait_s s" >&2
        exit 1
    fi
fi
export RAYFARM_MASTER
echo "rayfarm: master endpoint $RAYFARM_MASTER; ${SLURM_JOB_NUM_NODES:-?} nodes, one worker each"

# One task per node; each worker renders with all CPUs of its node
# (RAYFARM_THREADS, unless set by the caller). srun runs in the background
# so that the TERM trap above runs at once (bash defers traps until a
# foreground command ends).
srun --ntasks-per-node=1 --nodes="${SLURM_JOB_NUM_NODES:-1}" --kill-on-bad-exit=0 \
    --export=ALL bash -c \
    'export RAYFARM_THREADS=${RAYFARM_THREADS:-${SLURM_CPUS_ON_NODE:-}}; exec "$0" ${RAYFARM_WORKER_ARGS:-}' \
    "${bin}rayfarm-worker" &
srun_pid=$!
rc=0
wait "$srun_pid" || rc=$?
srun_pid=""
exit "$rc"
