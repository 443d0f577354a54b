# docker/Dockerfile - rayfarm image: rayfarm, rayfarm-master, rayfarm-worker.
#
#   docker build -f docker/Dockerfile -t rayfarm .          (from the repository root)
#   docker run --rm -e RAYFARM_MASTER=tcp://HOST:5555 rayfarm   (a worker, the default)
#   docker run --rm -p 5555:5555 rayfarm rayfarm-master --bind 'tcp://*:5555' --insecure
#   docker run --rm rayfarm rayfarm --version               (which build: compare across hosts)
#
# The build stage makes the Debian package (debian/, dpkg-buildpackage, as
# docs/deploy.md tells a person to); the runtime stage installs that
# package, so it holds the binaries, man pages and example scenes
# (/usr/share/rayfarm/scenes) and exactly the shared libraries the package
# depends on, plus tini as PID 1. It runs as the unprivileged user
# "rayfarm", uid and gid 10001 (docker/k8s/ runs pods as that uid).
# GIT_REV: the revision `--version` reports (the build context has no
# .git): docker build --build-arg GIT_REV=$(git rev-parse --short=12 HEAD).
# DEBIAN: the base image (podman tests: a debootstrapped one, docs/deploy.md).
# docker/compose.yaml and docker/k8s/ use this image.

ARG DEBIAN=debian:12-slim

FROM ${DEBIAN} AS build
WORKDIR /src/rayfarm
# The package's Build-Depends (debian/control), build-essential among them.
COPY debian/control debian/control
RUN apt-get update -qq \
 && DEBIAN_FRONTEND=noninteractive apt-get build-dep -y -qq --no-install-recommends ./ \
 && rm -rf /var/lib/apt/lists/*
COPY Makefile ./
COPY debian debian
COPY docs/man docs/man
COPY scripts/systemd scripts/systemd
COPY scripts/embed-page.sh scripts/embed-page.sh
COPY common common
COPY cli cli
COPY master master
COPY worker worker
COPY encode encode
COPY web web
COPY scenes scenes
ARG GIT_REV=unknown
RUN GIT_REV="$GIT_REV" DEB_BUILD_OPTIONS="parallel=$(nproc)" dpkg-buildpackage -us -uc -b \
 && mv ../rayfarm_*.deb /rayfarm.deb

# A distroless-style image, built only on request (docker build --target
# distroless): no Debian, only the three programs and the shared libraries
# they load, tini, the example scenes, and a static busybox for the shell
# and the few tools the compose commands and health checks use (sh, grep,
# hostname, sleep). docs/deploy.md compares the two.
FROM ${DEBIAN} AS distroless-files
COPY --from=build /rayfarm.deb /tmp/rayfarm.deb
RUN apt-get update -qq \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
        /tmp/rayfarm.deb tini busybox-static \
 && mkdir -p /out/usr/bin /out/usr/lib /out/usr/lib64 /out/usr/share /out/etc /out/keys /out/work \
        /out/var/lib/rayfarm /out/tmp \
 && ln -s usr/bin /out/bin && ln -s usr/lib /out/lib && ln -s usr/lib64 /out/lib64 \
 && cp /usr/bin/rayfarm /usr/bin/rayfarm-master /usr/bin/rayfarm-worker /usr/bin/tini /out/usr/bin/ \
 && for f in $(ldd /usr/bin/rayfarm /usr/bin/rayfarm-master /usr/bin/rayfarm-worker /usr/bin/tini \
               | awk '$2 == "=>" && $3 ~ /^\// { print $3 } $1 ~ /^\/.*ld-linux/ { print $1 }' | sort -u); do \
        d=/out$(readlink -f "$(dirname "$f")"); mkdir -p "$d" && cp -L "$f" "$d/"; done \
 && cp /bin/busybox /out/usr/bin/ \
 && for t in sh grep hostname sleep cat ls id test [; do ln -s busybox "/out/usr/bin/$t"; done \
 && cp -r /usr/share/rayfarm /out/usr/share/ \
 && echo 'rayfarm:x:10001:10001:rayfarm:/var/lib/rayfarm:/usr/sbin/nologin' >/out/etc/passwd \
 && echo 'rayfarm:x:10001:' >/out/etc/group \
 && chown 10001:10001 /out/var/lib/rayfarm /out/keys /out/work && chmod 1777 /out/tmp

FROM scratch AS distroless
COPY --from=distroless-files /out/ /
ENV PATH=/usr/bin RAYFARM_KEYS=/keys
EXPOSE 5555
WORKDIR /work
USER rayfarm:rayfarm
HEALTHCHECK --interval=15s --timeout=10s --start-period=10s --retries=3 CMD \
    if grep -qsx rayfarm-master /proc/[0-9]*/comm; then \
        rayfarm status --master tcp://127.0.0.1:5555 --timeout 5 >/dev/null; \
    else grep -qsx rayfarm-worker /proc/[0-9]*/comm; fi
ENTRYPOINT ["/usr/bin/tini", "--"]
CMD ["rayfarm-worker"]

FROM ${DEBIAN} AS runtime
COPY --from=build /rayfarm.deb /tmp/rayfarm.deb
# The user first, with a fixed uid: the package's postinst keeps an existing one.
RUN groupadd --system --gid 10001 rayfarm \
 && useradd --system --uid 10001 --gid rayfarm --home-dir /var/lib/rayfarm --shell /usr/sbin/nologin rayfarm \
 && apt-get update -qq \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends /tmp/rayfarm.deb tini \
 && rm -rf /var/lib/apt/lists/* /var/cache/apt/*.bin /tmp/rayfarm.deb \
 && mkdir -p /var/lib/rayfarm /keys /work \
 && chown rayfarm:rayfarm /var/lib/rayfarm /keys /work \
 && rayfarm-master --help >/dev/null && rayfarm-worker --version && rayfarm --version
# RAYFARM_KEYS: CURVE keys, mounted at /keys (compose volume "keys", k8s
# Secret "rayfarm-keys"); takes effect once the master is started with --keys.
ENV RAYFARM_KEYS=/keys
EXPOSE 5555
WORKDIR /work
USER rayfarm:rayfarm
# Healthy: a master that answers `rayfarm status` on port 5555 (with the
# client pair of /keys when the master runs with --keys), a worker whose
# process is alive (the master's `rayfarm workers` tells whether it joined:
# docker/compose.yaml checks that). Docker's format: podman keeps it when
# building with --format docker, and runs it with `podman healthcheck run`
# (or its systemd timers).
HEALTHCHECK --interval=15s --timeout=10s --start-period=10s --retries=3 CMD \
    if grep -qsx rayfarm-master /proc/[0-9]*/comm; then \
        rayfarm status --master tcp://127.0.0.1:5555 --timeout 5 >/dev/null; \
    else grep -qsx rayfarm-worker /proc/[0-9]*/comm; fi
ENTRYPOINT ["/usr/bin/tini", "--"]
CMD ["rayfarm-worker"]
