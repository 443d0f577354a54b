#!/bin/sh
# Renders every scene of scenes/ and the SPD samples of ../shared/spd with
# the given bin/ directory and prints the md5 of each image's decoded
# pixels (width, height, bit depth, colour type and the unfiltered rows,
# not the PNG file's bytes, so that a change of the encoder's zlib level
# or filters does not show): run it before and after a change that must
# not move a pixel, and diff the two lists.
#   sh scripts/imagesums.sh bin [SIZE]      (SIZE default 320x240)
set -eu
bin=${1:-bin}
size=${2:-320x240}
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT

# md5 of a PNG's pixels (non-interlaced, as rayfarm writes them), with
# Python's zlib: IDAT inflated, each row's filter undone.
pixels_md5() {
    python3 - "$1" <<'EOF'
import hashlib, struct, sys, zlib
data = open(sys.argv[1], 'rb').read()
assert data[:8] == b'\x89PNG\r\n\x1a\n', 'not a PNG'
pos, idat, ihdr = 8, [], None
while pos < len(data):
    n, kind = struct.unpack('>I4s', data[pos:pos + 8])
    body = data[pos + 8:pos + 8 + n]
    if kind == b'IHDR':
        ihdr = body
    elif kind == b'IDAT':
        idat.append(body)
    pos += 12 + n
w, h, depth, ctype, _, _, interlace = struct.unpack('>IIBBBBB', ihdr)
assert interlace == 0, 'interlaced PNG'
chans = {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}[ctype]
bpp = max(1, chans * depth // 8)
stride = (w * chans * depth + 7) // 8
raw = zlib.decompress(b''.join(idat))
prev, rows = bytearray(stride), []
for y in range(h):
    f = raw[y * (stride + 1)]
    cur = bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
    if f == 1:
        for i in range(bpp, stride):
            cur[i] = (cur[i] + cur[i - bpp]) & 255
    elif f == 2:
        for i in range(stride):
            cur[i] = (cur[i] + prev[i]) & 255
    elif f == 3:
        for i in range(stride):
            left = cur[i - bpp] if i >= bpp else 0
            cur[i] = (cur[i] + ((left + prev[i]) >> 1)) & 255
    elif f == 4:
        for i in range(stride):
            a = cur[i - bpp] if i >= bpp else 0
            b = prev[i]
            c = prev[i - bpp] if i >= bpp else 0
            p = a + b - c
            pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
            cur[i] = (cur[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
    rows.append(bytes(cur))
    prev = cur
md5 = hashlib.md5(struct.pack('>IIBB', w, h, depth, ctype))
md5.update(b''.join(rows))
print(md5.hexdigest())
EOF
}

for f in scenes/*.json scenes/*.nff ../shared/spd/*.nff; do
    [ -f "$f" ] || continue
    name=$(basename "$f")
    case "$name" in teapot-1m.json) continue ;; esac
    extra=""
    case "$f" in ../shared/spd/*) extra="--spd" ;; esac
    "$bin/rayfarm" render "$f" -o "$out/$name.png" --size "$size" -q $extra
    echo "$(pixels_md5 "$out/$name.png")  $name"
done

# The SPD databases the repository generates (rayfarm spd NAME), in normal
# mode, as the bench renders them, and under --spd.
for name in gears mount rings shells tree; do
    "$bin/rayfarm" spd "$name" > "$out/$name.nff"
    for mode in normal spd; do
        extra=""
        [ "$mode" = spd ] && extra="--spd"
        "$bin/rayfarm" render "$out/$name.nff" -o "$out/$name-$mode.png" --size "$size" -q $extra
        echo "$(pixels_md5 "$out/$name-$mode.png")  spd $name ($mode)"
    done
done
