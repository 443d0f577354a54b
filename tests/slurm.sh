#!/bin/bash
# tests/slurm.sh - scripts/slurm/rayfarm-workers.sbatch on a real Slurm
# cluster of one node, started here on loopback.
#
# munged, slurmctld and slurmd (Debian's munge and slurm-wlm) run as root
# with a configuration this script writes into a temporary directory: no
# cgroup plugins (proctrack/linuxproc, task/none), no accounting, the munge
# socket and key in that directory; nothing under /etc is read or changed.
# Then, each with its own job of the unchanged sbatch script:
#
#  1. the default: a master on tcp://*:PORT with CURVE keys (RAYFARM_KEYS,
#     RAYFARM_PORT); the job prints the endpoint tcp://$(hostname -f):PORT,
#     a job submitted there gives a PNG byte-identical to `rayfarm render
#     --threads 1`; scancel ends the job with exit code 0 and leaves no
#     process of it running;
#  2. RAYFARM_BIND=tcp://127.0.0.1:PORT2 without RAYFARM_PORT: the workers
#     are sent to (and the readiness check asks) PORT2, not 5555;
#  3. a master that exits at once (a wildcard bind without keys): the job
#     fails, exit code 1, saying so;
#  4. a master that never answers (a stand-in that only writes its
#     endpoint file): the job fails after RAYFARM_MASTER_WAIT seconds and
#     says it did not answer.
#
# Exit 77 (skipped, tests/run.sh) when the Slurm or munge programs are
# missing (`make deps` installs them) or not root. RAYFARM_BIN: the
# binaries (default bin). Every wait is bounded.
set -euo pipefail

test_name=slurm
. "$(dirname "$0")/support/lib.sh"

for t in munged munge slurmctld slurmd sbatch scontrol scancel sinfo; do
    command -v "$t" >/dev/null 2>&1 ||
        skip "no $t here (Debian's slurm-wlm and munge; make deps installs them)"
done
[ "$(id -u)" = 0 ] || skip "not root: slurmd must run as root to start jobs"

enter_repo
sbatch_script=$root/scripts/slurm/rayfarm-workers.sbatch

# munged checks that its socket directory is mode 755 and every parent
# traversable (not group/world writable without the sticky bit).
tmp=$(mktemp -d /tmp/rayfarm-slurm-test.XXXXXX)
chmod 755 "$tmp"
cluster=rf$$
pids=()

cleanup() {
    set +e
    if [ -f "$tmp/slurm.conf" ]; then
        SLURM_CONF=$tmp/slurm.conf scancel --user=root >/dev/null 2>&1
    fi
    for ((i = ${#pids[@]} - 1; i >= 0; i--)); do
        kill -TERM "${pids[$i]}" 2>/dev/null
    done
    for _ in $(seq 1 50); do
        alive=0
        for p in "${pids[@]}"; do kill -0 "$p" 2>/dev/null && alive=1; done
        [ "$alive" = 0 ] && break
        sleep 0.1
    done
    for p in "${pids[@]}"; do kill -KILL "$p" 2>/dev/null; done
    # anything a job of this cluster left behind
    for p in $(job_pids); do kill -KILL "$p" 2>/dev/null; done
    if [ -n "${KEEP_TMP:-}" ]; then
        echo "left $tmp"
    else
        rm -rf "$tmp"
    fi
}
trap cleanup EXIT

# The pids of processes started by a job of this cluster (their
# environment has SLURM_CLUSTER_NAME=$cluster), or of job $1 only.
job_pids() {
    local p e
    for p in /proc/[0-9]*; do
        e=$({ tr '\0' '\n' <"$p/environ"; } 2>/dev/null) || continue
        case $e in *"SLURM_CLUSTER_NAME=$cluster"*) ;; *) continue ;; esac
        if [ -z "${1:-}" ] || printf '%s\n' "$e" | grep -qx "SLURM_JOB_ID=$1"; then
            echo "${p#/proc/}"
        fi
    done
}

# A TCP port nobody listens on (ss from iproute2).
free_port() {
    local p
    while :; do
        p=$((20000 + RANDOM % 30000))
        ss -Htln "sport = :$p" 2>/dev/null | grep -q . || {
            echo "$p"
            return
        }
    done
}

# ---- munge ------------------------------------------------------------------
mkdir -m 755 "$tmp/munge"
dd if=/dev/urandom of="$tmp/munge/munge.key" bs=1024 count=1 status=none
chmod 600 "$tmp/munge/munge.key"
sock=$tmp/munge/munge.socket.2
munged --foreground --force --socket="$sock" --key-file="$tmp/munge/munge.key" \
    --pid-file="$tmp/munge/munged.pid" --log-file="$tmp/munge/munged.log" \
    --seed-file="$tmp/munge/munged.seed" 2>"$tmp/munge/stderr" &
pids+=($!)
wait_for 10 "munged answering on $sock" sh -c "munge -n -S '$sock' 2>/dev/null | unmunge -S '$sock' >/dev/null 2>&1"

# ---- slurmctld and slurmd on 127.0.0.1 --------------------------------------
mkdir -p "$tmp/state" "$tmp/spool" "$tmp/jobs"
ctld_port=$(free_port)
slurmd_port=$(free_port)
node=rfnode
cpus=$(nproc)
cat >"$tmp/slurm.conf" <<EOF
ClusterName=$cluster
SlurmctldHost=$(hostname)(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$sock
StateSaveLocation=$tmp/state
SlurmdSpoolDir=$tmp/spool
SlurmctldPidFile=$tmp/slurmctld.pid
SlurmdPidFile=$tmp/slurmd.pid
SlurmctldLogFile=$tmp/slurmctld.log
SlurmdLogFile=$tmp/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/builtin
MpiDefault=none
ReturnToService=2
KillWait=5
MinJobAge=600
NodeName=$node NodeAddr=127.0.0.1 NodeHostname=$(hostname) CPUs=$cpus State=UNKNOWN
PartitionName=rf Nodes=$node Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF=$tmp/slurm.conf
slurmctld -D -i -f "$SLURM_CONF" >"$tmp/slurmctld.out" 2>&1 &
pids+=($!)
slurmd -D -N "$node" -f "$SLURM_CONF" >"$tmp/slurmd.out" 2>&1 &
pids+=($!)
node_idle() { [ "$(sinfo -h -n "$node" -o %T 2>/dev/null)" = idle ]; }
wait_for 60 "node $node idle (slurmctld.log, slurmd.log in $tmp)" node_idle
echo "slurm: cluster $cluster, node $node idle ($cpus CPUs), slurmctld on 127.0.0.1:$ctld_port"

# ---- helpers over jobs ------------------------------------------------------
# Submits the sbatch script with the environment changed by env(1)'s
# arguments (-u VAR, VAR=VALUE), never a RAYFARM_MASTER; prints the job id.
submit() {
    env -u RAYFARM_MASTER -u RAYFARM_BIND "$@" sbatch --parsable --nodes=1 --chdir="$tmp/jobs" \
        --output="$tmp/jobs/slurm-%j.out" --export=ALL "$sbatch_script"
}
job_field() { # JOB FIELD: e.g. JobState, ExitCode
    scontrol show job "$1" 2>/dev/null | tr ' ' '\n' | sed -n "s/^$2=//p" | head -n 1
}
job_over() {
    case $(job_field "$1" JobState) in
    COMPLETED | CANCELLED | FAILED | TIMEOUT | NODE_FAIL | OUT_OF_MEMORY) return 0 ;;
    esac
    return 1
}
job_endpoint() { # JOB: the endpoint the job printed
    sed -n 's/^rayfarm: master endpoint \([^;]*\);.*/\1/p' "$tmp/jobs/slurm-$1.out" 2>/dev/null
}
has_endpoint() { [ -n "$(job_endpoint "$1")" ] || job_over "$1"; }
nothing_left() { [ -z "$(job_pids "$1")" ]; }

reference=$tmp/ref.png
"$bin/rayfarm" render scenes/seed.json -o "$reference" --size 160x120 --threads 1 -q

# Submits the seed scene to the farm at $1 (RAYFARM_KEYS from the
# environment) and compares with the reference.
render_on() {
    local ep=$1 out=$tmp/farm-$2.png
    wait_for 30 "a worker joined the master at $ep" \
        sh -c "'$bin/rayfarm' workers --master '$ep' --timeout 5 2>/dev/null | grep -q ':[0-9]*-'"
    "$bin/rayfarm" submit --master "$ep" scenes/seed.json -o "$out" --size 160x120 -q --timeout 60 ||
        fail "submit to $ep"
    cmp "$reference" "$out" || fail "the farm's PNG differs from rayfarm render --threads 1"
    echo "ok: $2: the PNG from the farm at $ep is byte-identical"
}

# Cancels job $1 and checks: state CANCELLED, exit code 0, no process left.
cancel_clean() {
    local id=$1
    scancel "$id"
    wait_for 60 "job $id over after scancel" job_over "$id"
    wait_for 30 "no process of job $id left after scancel" nothing_left "$id"
    local state code
    state=$(job_field "$id" JobState)
    code=$(job_field "$id" ExitCode)
    [ "$state" = CANCELLED ] || fail "job $id: state $state after scancel"
    [ "$code" = 0:0 ] || fail "job $id: exit code $code after scancel, expected 0:0 ($(cat "$tmp/jobs/slurm-$id.out"))"
    grep -q 'rayfarm: stopping' "$tmp/jobs/slurm-$id.out" || fail "job $id: no 'stopping' line"
    echo "ok: scancel $id: CANCELLED, exit code $code, nothing left running"
}

# ---- 1. the default: tcp://*:PORT, CURVE keys -------------------------------
"$bin/rayfarm" keygen "$tmp/keys" >/dev/null
port=$(free_port)
id=$(submit RAYFARM_BIN="$bin" RAYFARM_KEYS="$tmp/keys" RAYFARM_PORT="$port")
wait_for 60 "job $id printed its endpoint" has_endpoint "$id"
ep=$(job_endpoint "$id")
want=tcp://$(hostname -f 2>/dev/null || hostname):$port
[ "$ep" = "$want" ] || fail "job $id: endpoint '$ep', expected $want ($(cat "$tmp/jobs/slurm-$id.out"))"
RAYFARM_KEYS=$tmp/keys render_on "$ep" default
cancel_clean "$id"

# ---- 2. RAYFARM_BIND without RAYFARM_PORT -----------------------------------
port2=$(free_port)
id=$(submit -u RAYFARM_PORT -u RAYFARM_KEYS RAYFARM_BIN="$bin" RAYFARM_BIND="tcp://127.0.0.1:$port2")
wait_for 60 "job $id printed its endpoint" has_endpoint "$id"
ep=$(job_endpoint "$id")
[ "$ep" = "tcp://127.0.0.1:$port2" ] ||
    fail "job $id: RAYFARM_BIND=tcp://127.0.0.1:$port2 gave the workers '$ep' ($(cat "$tmp/jobs/slurm-$id.out"))"
render_on "$ep" bind
cancel_clean "$id"

# ---- 3. the master exits: the job fails and says so -------------------------
port3=$(free_port)
id=$(submit -u RAYFARM_KEYS RAYFARM_BIN="$bin" RAYFARM_PORT="$port3" RAYFARM_INSECURE=0)
wait_for 60 "job $id over" job_over "$id"
code=$(job_field "$id" ExitCode)
[ "$code" = 1:0 ] || fail "job $id (master refuses to start): exit code $code, expected 1:0"
grep -q 'rayfarm-master exited' "$tmp/jobs/slurm-$id.out" ||
    fail "job $id: no 'rayfarm-master exited' in its output"
grep -q 'master endpoint' "$tmp/jobs/slurm-$id.out" &&
    fail "job $id: started workers although its master exited"
echo "ok: a master that exits fails the job (exit code $code) with a message"

# ---- 4. the master never answers: the job fails after RAYFARM_MASTER_WAIT ---
mkdir "$tmp/fakebin"
ln -s "$bin/rayfarm" "$bin/rayfarm-worker" "$tmp/fakebin/"
cat >"$tmp/fakebin/rayfarm-master" <<'EOF'
#!/bin/sh
# stands in for a master that binds but never answers
while [ $# -gt 0 ]; do
    [ "$1" = --endpoint-file ] && echo "tcp://127.0.0.1:9" >"$2"
    shift
done
exec sleep 600
EOF
chmod 755 "$tmp/fakebin/rayfarm-master"
id=$(submit RAYFARM_BIN="$tmp/fakebin" RAYFARM_MASTER_WAIT=3)
wait_for 60 "job $id over" job_over "$id"
code=$(job_field "$id" ExitCode)
[ "$code" = 1:0 ] || fail "job $id (master never answers): exit code $code, expected 1:0"
grep -q 'did not answer tcp://127.0.0.1:9 within 3 s' "$tmp/jobs/slurm-$id.out" ||
    fail "job $id: no 'did not answer' message: $(cat "$tmp/jobs/slurm-$id.out")"
wait_for 30 "no process of job $id left" nothing_left "$id"
echo "ok: a master that does not answer fails the job (exit code $code) with a message"

echo "slurm: all cases passed"
