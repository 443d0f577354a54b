#!/bin/sh
# soak.sh [BIN] - jobs submitted while workers (and the master) are killed
# and restarted at random: no job may be lost, every PNG must be identical
# to `rayfarm render --threads 1` of the same settings.
#
#   SOAK_JOBS=N        jobs to submit (10; tests/test_soak.c runs the short
#                      form, SOAK_JOBS=50 the long one)
#   SOAK_WORKERS=N     workers of 1 thread (3)
#   SOAK_MASTER_KILLS=N  times the master is SIGKILLed mid-run and restarted
#                      on the same endpoint with the same --state (1)
#   SOAK_TIMEOUT=S     the whole run is bounded by this (300 s); every wait
#                      has its own timeout too
#   SOAK_SEED=N        random seed (the process id)
#
# Prints one summary line "soak: N jobs, L lost, D different, K worker kills,
# M master kills, T s" and exits 0 only when L = D = 0.
set -u
BIN=${1:-bin}
JOBS=${SOAK_JOBS:-10}
NW=${SOAK_WORKERS:-3}
MKILLS=${SOAK_MASTER_KILLS:-1}
LIMIT=${SOAK_TIMEOUT:-300}
SEED=${SOAK_SEED:-$$}
SCENE=scenes/seed.json
HB=200
tmp=$(mktemp -d "${TMPDIR:-/tmp}/rf-soak-XXXXXX")
mpid=""
wpids=""
chaos=""

log() { echo "soak: $*" >&2; }

cleanup() {
    [ -n "$chaos" ] && kill "$chaos" 2>/dev/null
    for p in $mpid $wpids $(cat "$tmp"/wpid.* 2>/dev/null); do kill -9 "$p" 2>/dev/null; done
    wait 2>/dev/null
    rm -rf "$tmp"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

t_start=$(date +%s)
deadline=$((t_start + LIMIT))
left() { l=$((deadline - $(date +%s))); [ $l -gt 0 ] || l=1; echo $l; }

# Each job uses one of these settings (cycled), referenced once each.
settings() {
    case $(($1 % 4)) in
    0) echo "--size 160x120 --aa grid:2" ;;
    1) echo "--size 200x150 --aa grid:3" ;;
    2) echo "--size 160x120 --aa whitted --band-rows 3" ;;
    3) echo "--size 128x192 --depth 3 --aa grid:2" ;;
    esac
}
k=0
while [ $k -lt 4 ]; do
    # shellcheck disable=SC2046
    timeout "$(left)" "$BIN/rayfarm" render "$SCENE" -o "$tmp/ref-$k.png" --threads 1 -q \
        $(settings $k) || { log "reference $k failed"; exit 1; }
    k=$((k + 1))
done

start_master() { # $1: bind endpoint
    "$BIN/rayfarm-master" --bind "$1" --endpoint-file "$tmp/ep" --heartbeat $HB \
        --state "$tmp/state" >>"$tmp/master.log" 2>&1 &
    mpid=$!
    i=0
    while [ ! -s "$tmp/ep" ] && [ $i -lt 1000 ]; do
        kill -0 "$mpid" 2>/dev/null || { log "master exited"; return 1; }
        sleep 0.02
        i=$((i + 1))
    done
    [ -s "$tmp/ep" ]
}
start_worker() { # $1: slot
    "$BIN/rayfarm-worker" --master "$ep" --threads 1 --heartbeat $HB -q \
        >>"$tmp/worker-$1.log" 2>&1 &
    echo $! >"$tmp/wpid.$1"
}

start_master "tcp://127.0.0.1:*" || exit 1
ep=$(cat "$tmp/ep")
n=0
while [ $n -lt "$NW" ]; do start_worker $n; n=$((n + 1)); done

# Chaos: every 0.1 .. 0.5 s a random worker is SIGKILLed and started again.
(
    seed=$SEED
    kills=0
    while :; do
        seed=$(( (seed * 1103515245 + 12345) % 2147483648 ))
        sleep "0.$(( 1 + seed % 5 ))"
        slot=$(( (seed / 16) % NW ))
        p=$(cat "$tmp/wpid.$slot" 2>/dev/null)
        [ -n "$p" ] && kill -9 "$p" 2>/dev/null
        start_worker "$slot"
        kills=$((kills + 1))
        echo $kills >"$tmp/kills"
    done
) &
chaos=$!

# Submit every job (detached) while the chaos runs; kill the master in
# the middle of the submissions and once more while jobs render.
mk=0
j=0
while [ $j -lt "$JOBS" ]; do
    if [ $mk -lt "$MKILLS" ] && [ $j -eq $(( (mk + 1) * JOBS / (MKILLS + 1) )) ]; then
        kill -9 "$mpid"
        wait "$mpid" 2>/dev/null
        : >"$tmp/ep"
        start_master "$ep" || { log "master restart failed"; exit 1; }
        mk=$((mk + 1))
    fi
    # shellcheck disable=SC2046
    id=$(timeout "$(left)" "$BIN/rayfarm" submit --master "$ep" "$SCENE" --detach \
        $(settings $j) 2>>"$tmp/client.log")
    if [ -z "$id" ]; then
        log "job $j: submit failed"
        echo "x" >"$tmp/id.$j"
    else
        echo "$id" >"$tmp/id.$j"
    fi
    j=$((j + 1))
done

lost=0
diff=0
j=0
while [ $j -lt "$JOBS" ]; do
    id=$(cat "$tmp/id.$j")
    k=$((j % 4))
    if [ "$id" = "x" ]; then
        lost=$((lost + 1))
    elif ! timeout "$(left)" "$BIN/rayfarm" wait --master "$ep" "$id" -o "$tmp/job-$j.png" -q \
        2>>"$tmp/client.log"; then
        log "job $j (id $id): lost"
        lost=$((lost + 1))
    elif ! cmp -s "$tmp/job-$j.png" "$tmp/ref-$k.png"; then
        log "job $j (id $id): PNG differs from its reference"
        diff=$((diff + 1))
    fi
    j=$((j + 1))
done
kill "$chaos" 2>/dev/null
wait "$chaos" 2>/dev/null
chaos=""
kills=$(cat "$tmp/kills" 2>/dev/null || echo 0)
t=$(( $(date +%s) - t_start ))
echo "soak: $JOBS jobs, $lost lost, $diff different, $kills worker kills, $mk master kills, $t s"
if [ $lost -ne 0 ] || [ $diff -ne 0 ]; then
    log "master log:"
    tail -n 40 "$tmp/master.log" >&2
    log "client log:"
    tail -n 20 "$tmp/client.log" >&2
    exit 1
fi
exit 0
