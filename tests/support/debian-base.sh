# tests/support/debian-base.sh - a Debian 12 root filesystem for the tests
# (sourced by tests/containers.sh and tests/package.sh; bash).
#
#   debian_base_tarball CACHE_DIR WORK_DIR
#
# Prints the path of CACHE_DIR/bookworm-minbase.tar, making it first when
# it is not there: `debootstrap --variant=minbase bookworm` into WORK_DIR
# from the mirror of this machine's apt configuration (apt_mirror),
# trimmed as debian:12-slim is (no package lists or downloaded packages,
# no docs or man pages, and dpkg told to leave them out). Returns 1 with a
# message on stderr when there is no mirror or debootstrap fails.

# The Debian mirror of this machine's apt configuration (deb822 .sources
# files or one-line sources.list): each URI that serves the suite bookworm.
apt_mirror() {
    local f
    for f in /etc/apt/sources.list.d/*.sources; do
        [ -f "$f" ] || continue
        awk 'function flush() { if (deb && suite && uri != "") { print uri; done = 1; exit } deb = suite = 0; uri = "" }
             /^[ \t]*$/ { flush(); next }
             tolower($1) == "types:" { for (i = 2; i <= NF; i++) if ($i == "deb") deb = 1 }
             tolower($1) == "uris:" { uri = $2 }
             tolower($1) == "suites:" { for (i = 2; i <= NF; i++) if ($i == "bookworm") suite = 1 }
             tolower($1) == "enabled:" && tolower($2) == "no" { deb = 0 }
             END { if (!done) flush() }' "$f"
    done
    for f in /etc/apt/sources.list /etc/apt/sources.list.d/*.list; do
        [ -f "$f" ] || continue
        sed -e 's/\[[^]]*\]//' "$f" | awk '$1 == "deb" && $3 == "bookworm" { print $2 }'
    done
}

debian_base_tarball() {
    local cache=$1 work=$2 tarball=$1/bookworm-minbase.tar mirror rootfs
    if [ ! -s "$tarball" ]; then
        mirror=$(apt_mirror | head -n 1)
        if [ -z "$mirror" ]; then
            echo "no Debian bookworm mirror in /etc/apt/sources.list{,.d/}" >&2
            return 1
        fi
        echo "== debootstrap --variant=minbase bookworm from $mirror" >&2
        rootfs=$work/rootfs
        mkdir -p "$cache"
        if ! debootstrap --variant=minbase bookworm "$rootfs" "$mirror" >"$work/debootstrap.log" 2>&1; then
            echo "debootstrap failed: $(tail -n 5 "$work/debootstrap.log")" >&2
            return 1
        fi
        rm -rf "$rootfs"/var/cache/apt/archives/*.deb "$rootfs"/var/lib/apt/lists/* \
            "$rootfs"/usr/share/doc/* "$rootfs"/usr/share/man/* "$rootfs"/usr/share/info/*
        mkdir -p "$rootfs/etc/dpkg/dpkg.cfg.d"
        printf '%s\n' 'path-exclude /usr/share/doc/*' 'path-include /usr/share/doc/*/copyright' \
            'path-exclude /usr/share/man/*' 'path-exclude /usr/share/info/*' \
            >"$rootfs/etc/dpkg/dpkg.cfg.d/01-slim"
        tar -C "$rootfs" -cf "$tarball.tmp" . && mv "$tarball.tmp" "$tarball" || return 1
        rm -rf "$rootfs"
    fi
    echo "$tarball"
}
