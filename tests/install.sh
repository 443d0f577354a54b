#!/bin/sh
# tests/install.sh - `make install` puts exactly the files docs/deploy.md
# lists, and the installed programs work from there.
#
#  - `make install DESTDIR=TMP` (PREFIX /usr/local): the files under TMP
#    are exactly the list in docs/deploy.md's "make install" block; the
#    systemd units' ExecStart point at the installed binaries; the man pages
#    carry this version and pass `man --warnings` (when man is installed);
#  - PREFIX=/opt/rayfarm moves every file (nothing is written elsewhere);
#  - the installed programs' --version: "PROG VERSION" with
#    debian/changelog's version, the same git revision (this tree's HEAD),
#    protocol and Embree lines;
#  - the installed `rayfarm render` renders an installed example scene;
#    an installed master and worker render it byte-identical, and the
#    master logs the worker's build when it joins;
#  - the installed rayfarm links no FFmpeg, and its `encode` runs the
#    installed rayfarm-encode (or says video is not built in, without it).
#
# Needs only the build (RAYFARM_BIN: not used, the binaries come from
# `make install`, which builds them when needed); every wait is bounded.
set -eu

test_name=install
. "$(dirname "$0")/support/lib.sh"

root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
tmp=$(mktemp -d "${TMPDIR:-/tmp}/rayfarm-install-test.XXXXXX")
master_pid=""
worker_pid=""
cleanup() {
    [ -z "$worker_pid" ] || kill -TERM "$worker_pid" 2>/dev/null || true
    [ -z "$master_pid" ] || kill -TERM "$master_pid" 2>/dev/null || true
    wait 2>/dev/null || true
    rm -rf "$tmp"
}
trap cleanup EXIT

# The list docs/deploy.md gives: the lines between the marker comment and
# the end of the code block that follows it.
awk '/<!-- make install files -->/ { on = 1; next }
     on && /^```/ { if (++fences == 2) exit; next }
     on' docs/deploy.md | sort >"$tmp/want"
[ -s "$tmp/want" ] || fail "docs/deploy.md has no <!-- make install files --> list"
# rayfarm-web and its man page only where it is built (libmicrohttpd-dev)
web=rayfarm-web
if [ ! -f /usr/include/microhttpd.h ]; then
    grep -v '/rayfarm-web' "$tmp/want" >"$tmp/want.noweb" && mv "$tmp/want.noweb" "$tmp/want"
    web=""
fi
# rayfarm-encode and its man page only where FFmpeg is built (the Makefile's
# HAVE_FFMPEG: pkg-config finds its five libraries)
encode=rayfarm-encode
if ! pkg-config --exists libavformat libavcodec libavfilter libswscale libavutil 2>/dev/null; then
    grep -v '/rayfarm-encode' "$tmp/want" >"$tmp/want.noencode" && mv "$tmp/want.noencode" "$tmp/want"
    encode=""
fi

make -s --no-print-directory install DESTDIR="$tmp/stage" >"$tmp/make.log" 2>&1 ||
    fail "make install: $(cat "$tmp/make.log")"
(cd "$tmp/stage" && find . -type f -o -type l) | sed 's/^\.//' | sort >"$tmp/got"
if ! cmp -s "$tmp/want" "$tmp/got"; then
    diff -u "$tmp/want" "$tmp/got" >&2 || true
    fail "make install wrote other files than docs/deploy.md lists (- docs, + installed)"
fi
echo "ok: make install DESTDIR: the $(wc -l <"$tmp/want") files docs/deploy.md lists"

p=$tmp/stage/usr/local
for u in rayfarm-master rayfarm-worker; do
    grep -q "^ExecStart=/usr/local/bin/$u " "$p/lib/systemd/system/$u.service" ||
        fail "$u.service: ExecStart is not /usr/local/bin/$u"
done

version=$(sed -n '1s/^[^(]*(\([^)]*\)).*/\1/p' debian/changelog)
for m in rayfarm rayfarm-master rayfarm-worker $web $encode; do
    grep -q "^\.TH .* \"rayfarm $version\"" "$p/share/man/man1/$m.1" ||
        fail "$m.1: .TH does not name rayfarm $version"
    if command -v man >/dev/null 2>&1; then
        w=$(LC_ALL=C.UTF-8 MANWIDTH=80 man --warnings -E UTF-8 -l "$p/share/man/man1/$m.1" 2>&1 >/dev/null)
        [ -z "$w" ] || fail "$m.1: man --warnings: $w"
    fi
done
echo "ok: units point at the installed binaries; man pages of rayfarm $version"

make -s --no-print-directory install DESTDIR="$tmp/opt" PREFIX=/opt/rayfarm >/dev/null 2>&1 ||
    fail "make install PREFIX=/opt/rayfarm"
sed 's|^/usr/local/|/opt/rayfarm/|' "$tmp/want" >"$tmp/want-opt"
(cd "$tmp/opt" && find . -type f -o -type l) | sed 's/^\.//' | sort >"$tmp/got-opt"
cmp -s "$tmp/want-opt" "$tmp/got-opt" || fail "PREFIX=/opt/rayfarm: other files than the list"
grep -q '^ExecStart=/opt/rayfarm/bin/rayfarm-worker ' "$tmp/opt/opt/rayfarm/lib/systemd/system/rayfarm-worker.service" ||
    fail "PREFIX=/opt/rayfarm: ExecStart not moved"
echo "ok: PREFIX=/opt/rayfarm moves every file"

# --version: same build lines from all three programs.
rev=""
if git rev-parse --git-dir >/dev/null 2>&1; then
    rev=$(git rev-parse --short=12 HEAD)
fi
for m in rayfarm rayfarm-master rayfarm-worker $web $encode; do
    "$p/bin/$m" --version >"$tmp/version-$m" || fail "$m --version: exit status $?"
    [ "$(sed -n 1p "$tmp/version-$m")" = "$m $version" ] ||
        fail "$m --version: first line '$(sed -n 1p "$tmp/version-$m")', expected '$m $version'"
    sed 1d "$tmp/version-$m" >"$tmp/build-$m"
done
cmp -s "$tmp/build-rayfarm" "$tmp/build-rayfarm-master" &&
    cmp -s "$tmp/build-rayfarm" "$tmp/build-rayfarm-worker" &&
    { [ -z "$web" ] || cmp -s "$tmp/build-rayfarm" "$tmp/build-rayfarm-web"; } &&
    { [ -z "$encode" ] || cmp -s "$tmp/build-rayfarm" "$tmp/build-rayfarm-encode"; } ||
    fail "the programs report different builds"
grep -Eq '^protocol RAYFARM[0-9]{2} \(version [0-9]+\)$' "$tmp/build-rayfarm" || fail "no protocol line"
grep -Eq '^embree (yes|no)$' "$tmp/build-rayfarm" || fail "no embree line"
if [ -n "$rev" ]; then
    grep -Eq "^git revision $rev(-dirty)?\$" "$tmp/build-rayfarm" ||
        fail "--version: $(sed -n 2p "$tmp/version-rayfarm"), expected git revision $rev"
fi
echo "ok: --version: $(tr '\n' ';' <"$tmp/version-rayfarm")"

# The installed programs render an installed scene, alone and as a farm.
scene=$p/share/rayfarm/scenes/seed.json
"$p/bin/rayfarm" render "$scene" -o "$tmp/local.png" --size 160x120 --threads 1 -q ||
    fail "installed rayfarm render $scene"
"$p/bin/rayfarm-master" --bind "tcp://127.0.0.1:*" --endpoint-file "$tmp/endpoint" \
    >"$tmp/master.log" 2>&1 &
master_pid=$!
wait_for 10 "the installed master writing its endpoint" test -s "$tmp/endpoint"
ep=$(cat "$tmp/endpoint")
"$p/bin/rayfarm-worker" --master "$ep" --threads 1 >"$tmp/worker.log" 2>&1 &
worker_pid=$!
"$p/bin/rayfarm" submit --master "$ep" "$scene" -o "$tmp/farm.png" --size 160x120 -q --timeout 60 ||
    fail "submit to the installed master"
cmp "$tmp/local.png" "$tmp/farm.png" || fail "the installed farm's PNG differs from the installed render"
build=$(sed -n 's/^git revision //p' "$tmp/version-rayfarm")
grep -q "worker 1 (.*) joined: 1 threads, credit 2, rayfarm $version git $build\$" "$tmp/master.log" ||
    fail "the master did not log the worker's build: $(cat "$tmp/master.log")"
echo "ok: the installed render, master and worker: byte-identical PNG, worker build logged"

# The installed `rayfarm encode` runs the installed rayfarm-encode beside
# it; rayfarm itself does not load FFmpeg (docs/deploy.md, "Start-up").
if ldd "$p/bin/rayfarm" | grep -q 'libav'; then
    fail "the installed rayfarm links FFmpeg: $(ldd "$p/bin/rayfarm" | grep libav)"
fi
if [ -n "$encode" ]; then
    "$p/bin/rayfarm" render "$p/share/rayfarm/scenes/orbit.json" -o "$tmp/orbit_%02d.png" \
        --size 32x24 --frames 0-2 --threads 1 -q || fail "installed rayfarm render --frames"
    "$p/bin/rayfarm" encode "$tmp/orbit_%02d.png" -o "$tmp/orbit.gif" 2>"$tmp/encode.log" ||
        fail "the installed rayfarm encode: $(cat "$tmp/encode.log")"
    grep -q "orbit.gif: 3 frames (0..2), 32x24" "$tmp/encode.log" ||
        fail "the installed rayfarm encode said: $(cat "$tmp/encode.log")"
    echo "ok: the installed rayfarm encode runs the installed rayfarm-encode; rayfarm links no FFmpeg"
else
    "$p/bin/rayfarm" encode "$tmp/none_%02d.png" -o "$tmp/none.gif" 2>"$tmp/encode.log" &&
        fail "rayfarm encode succeeded in a build without FFmpeg"
    grep -q "video encoding is not built in" "$tmp/encode.log" ||
        fail "rayfarm encode without FFmpeg said: $(cat "$tmp/encode.log")"
    echo "ok: without FFmpeg, rayfarm encode says it is not built in; rayfarm links no FFmpeg"
fi
