#!/bin/sh
# The layer rule of common/ (docs/layers.md): a file of common/L/ includes
# only headers of L itself and of the layers below L, always spelt with the
# layer's folder ("base/vec3.h"), never by a bare or relative name. load/
# and accel/ stand side by side: neither includes the other.
#
#   base < scene < load, accel < render < farm
#
# Prints every offending #include with its file and line and exits 1 when
# there is one; the programs (cli/, master/, worker/) and tests sit above
# every layer and are not checked.
set -eu
cd "$(dirname "$0")/.."

rank() {
    case "$1" in
    base) echo 0 ;;
    scene) echo 1 ;;
    load | accel) echo 2 ;;
    render) echo 3 ;;
    farm) echo 4 ;;
    *) echo -1 ;;
    esac
}

bad=0
for dir in common/*/; do
    layer=$(basename "$dir")
    r=$(rank "$layer")
    if [ "$r" -lt 0 ]; then
        echo "$dir: not a layer (base scene load accel render farm): add it to scripts/check-layers.sh and docs/layers.md"
        bad=1
        continue
    fi
    for f in "$dir"*.c "$dir"*.h; do
        [ -f "$f" ] || continue
        # line number and quoted name of every #include "..."
        grep -n '^[[:space:]]*#[[:space:]]*include[[:space:]]*"' "$f" |
            sed 's/^\([0-9]*\):.*"\([^"]*\)".*/\1 \2/' >"${TMPDIR:-/tmp}/layers.$$" || true
        while read -r line inc; do
            case "$inc" in
            */*) target=${inc%%/*} ;;
            *)
                echo "$f:$line: #include \"$inc\": name the layer (\"$layer/$inc\" or the layer below it comes from)"
                bad=1
                continue
                ;;
            esac
            tr=$(rank "$target")
            if [ "$tr" -lt 0 ]; then
                echo "$f:$line: #include \"$inc\": \"$target\" is not a layer of common/"
                bad=1
            elif [ "$target" != "$layer" ] && [ "$tr" -ge "$r" ]; then
                echo "$f:$line: #include \"$inc\": $layer/ may not use $target/ (layers: base < scene < load, accel < render < farm)"
                bad=1
            fi
        done <"${TMPDIR:-/tmp}/layers.$$"
        rm -f "${TMPDIR:-/tmp}/layers.$$"
    done
done
if [ "$bad" -ne 0 ]; then
    echo "layers: upward or unnamed includes above; see docs/layers.md"
    exit 1
fi
echo "layers: common/ includes only downwards"
