# docker/Dockerfile - rayfarm image: rayfarm, rayfarm-master, rayfarm-worker.
#
#   docker build -f docker/Dockerfile -t rayfarm .          (from the repository root)
#   docker run --rm -e RAYFARM_MASTER=tcp://HOST:5555 rayfarm   (a worker, the default)
#   docker run --rm -p 5555:5555 rayfarm rayfarm-master --bind 'tcp://*:5555'
#
# The build stage does exactly what the README tells a person on a fresh
# Debian machine: `make deps` (apt-get the libraries) and `make`. The
# runtime stage has only the shared libraries the binaries link against,
# and runs as the unprivileged user "rayfarm" (uid 10001).
# docker/compose.yaml and docker/k8s/ use this image; docs/deploy.md.

ARG DEBIAN=debian:12-slim

FROM ${DEBIAN} AS build
RUN apt-get update -qq \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends gcc make libc6-dev \
 && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY Makefile ./
COPY common common
COPY cli cli
COPY master master
COPY worker worker
COPY scenes scenes
RUN make deps
RUN make -j"$(nproc)"
# Fail the build early if a binary does not start.
RUN bin/rayfarm-master --help >/dev/null && bin/rayfarm-worker --help >/dev/null

FROM ${DEBIAN} AS runtime
RUN apt-get update -qq \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
        libzmq5 libsodium23 libpng16-16 libcjson1 tini \
 && rm -rf /var/lib/apt/lists/* \
 && groupadd --system --gid 10001 rayfarm \
 && useradd --system --uid 10001 --gid rayfarm --home-dir /var/lib/rayfarm --shell /usr/sbin/nologin rayfarm \
 && mkdir -p /var/lib/rayfarm /keys /work \
 && chown rayfarm:rayfarm /var/lib/rayfarm /keys /work
COPY --from=build /src/bin/rayfarm /src/bin/rayfarm-master /src/bin/rayfarm-worker /usr/local/bin/
COPY --from=build /src/scenes /usr/local/share/rayfarm/scenes
# RAYFARM_KEYS: CURVE keys, mounted at /keys (compose volume "keys", k8s
# Secret "rayfarm-keys"); takes effect once the master is started with --keys.
ENV RAYFARM_KEYS=/keys
EXPOSE 5555
WORKDIR /work
USER rayfarm:rayfarm
ENTRYPOINT ["/usr/bin/tini", "--"]
CMD ["rayfarm-worker"]
