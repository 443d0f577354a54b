#!/bin/sh
# Whole-process wall time of two builds of rayfarm on the same scenes,
# runs alternating (old, new, old, new, ...) so that load on a shared
# machine falls on both alike; prints the median of each, their ratio, and
# the new build's load / build / render split from its summary line.
#
#   sh scripts/compare-bins.sh OLD_BIN NEW_BIN [REPS]     (REPS default 5)
#   COMPARE_SIZE=WxH (default 1024x1024), COMPARE_THREADS=N (default 2)
set -eu
old=$1
new=$2
reps=${3:-5}
size=${COMPARE_SIZE:-1024x1024}
threads=${COMPARE_THREADS:-2}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

median() { sort -n | awk '{a[NR]=$1} END{print (NR%2) ? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2}'; }

run() { # run BIN SCENE OPTS...: prints wall seconds; the summary line goes to $tmp/line
    bin=$1; scene=$2; shift 2
    t0=$(date +%s.%N)
    "$bin/rayfarm" render "$scene" -o "$tmp/x.png" --size "$size" --threads "$threads" "$@" 2>"$tmp/line"
    t1=$(date +%s.%N)
    awk "BEGIN{printf \"%.4f\n\", $t1 - $t0}"
}

printf '| scene | old wall s | new wall s | new / old | new: load / build / render s |\n|---|---:|---:|---:|---|\n'
for spec in "seed scenes/seed.json" "balls ../shared/spd/balls.nff --spd" "teapot ../shared/spd/teapot-s12.nff --spd"; do
    set -- $spec
    name=$1; scene=$2; shift 2
    : >"$tmp/old"; : >"$tmp/new"
    i=0
    while [ $i -lt "$reps" ]; do
        run "$old" "$scene" "$@" >>"$tmp/old"
        run "$new" "$scene" "$@" >>"$tmp/new"
        i=$((i + 1))
    done
    mo=$(median <"$tmp/old"); mn=$(median <"$tmp/new")
    split=$(sed -n 's/.*load \([0-9.]*\) s, build \([0-9.]*\) s, render \([0-9.]*\) s.*/\1 \/ \2 \/ \3/p' "$tmp/line")
    printf '| %s | %.3f | %.3f | %.3f | %s |\n' "$name" "$mo" "$mn" "$(awk "BEGIN{print $mn / $mo}")" "$split"
done
