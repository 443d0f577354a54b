#!/bin/sh
# Renders every scene of scenes/ and the SPD samples of ../shared/spd with
# the given bin/ directory and prints the md5 of each PNG: run it before and
# after a change that must not move a pixel, and diff the two lists.
#   sh scripts/imagesums.sh bin [SIZE]      (SIZE default 320x240)
set -eu
bin=${1:-bin}
size=${2:-320x240}
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
for f in scenes/*.json scenes/*.nff ../shared/spd/*.nff; do
    [ -f "$f" ] || continue
    name=$(basename "$f")
    case "$name" in teapot-1m.json) continue ;; esac
    extra=""
    case "$f" in ../shared/spd/*) extra="--spd" ;; esac
    "$bin/rayfarm" render "$f" -o "$out/$name.png" --size "$size" -q $extra
    echo "$(md5sum < "$out/$name.png" | cut -c1-32)  $name"
done
