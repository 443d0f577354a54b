# docker/compose.yaml - a master and N workers on one Docker host (or a swarm).
#
#   docker compose -f docker/compose.yaml up -d --build --scale worker=4
#   rayfarm submit --master tcp://127.0.0.1:5555 scenes/seed.json -o out/seed.png
#   docker compose -f docker/compose.yaml exec master rayfarm workers --master tcp://127.0.0.1:5555
#
# Workers are scalable: no container_name and no published port; they reach
# the master by its service name. Only the master publishes a port
# (RAYFARM_PORT on the host, default 5555). RAYFARM_THREADS, passed on
# from the environment of `compose up` when set (unset or empty: all cores
# of the container), sets each worker's render threads.
#
# The same file works with Docker Compose and with podman-compose (Debian
# 12's 1.0.3, tests/containers.sh), which ignores depends_on conditions
# and starts every container at once: so the master and the workers each
# wait (up to 60 s) for the keys keygen writes before they start; and
# healthcheck tests are strings (a shell command, as CMD-SHELL), since
# podman-compose 1.0.3 takes the list form apart in place and then fails
# on the second replica of a service.
#
# CURVE is on from the first `up`: the one-shot service "keygen" fills the
# "keys" volume (`rayfarm keygen /keys worker client`) unless it already
# holds those keys; the master starts with --keys /keys once
# /keys/master.pub exists; workers use the pair "worker" (a worker key
# cannot submit), the health checks, being clients, the pair "client". The volume is mounted read-only at /keys with
# RAYFARM_KEYS=/keys. Take client.pub/client.key and master.pub out of it
# to submit from another machine (docs/deploy.md).
name: rayfarm

services:
  keygen:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: rayfarm:latest
    command:
      - sh
      - -c
      - |
        for n in worker client; do
          [ -f /keys/$$n.pub ] || rayfarm keygen /keys $$n || exit 1
        done
    volumes:
      - keys:/keys
    restart: "no"

  master:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: rayfarm:latest
    # CURVE is on (--keys /keys) as soon as the keys volume holds master.pub:
    # waits for keygen (up to 60 s), then starts without keys if there are
    # none (it then refuses to listen beyond loopback: keygen failed).
    command:
      - sh
      - -c
      - |
        i=0; while [ ! -f /keys/client.pub ] && [ $$i -lt 60 ]; do sleep 1; i=$$((i + 1)); done
        set -- --bind 'tcp://*:5555' --state /var/lib/rayfarm
        if [ -f /keys/master.pub ]; then set -- "$$@" --keys /keys; fi
        exec rayfarm-master "$$@"
    environment:
      RAYFARM_KEYS: /keys
    ports:
      - "${RAYFARM_PORT:-5555}:5555"
    volumes:
      - keys:/keys:ro
      - state:/var/lib/rayfarm
    depends_on:
      keygen:
        condition: service_completed_successfully
    healthcheck:
      test: rayfarm status --master tcp://127.0.0.1:5555 --timeout 5 >/dev/null
      interval: 10s
      timeout: 10s
      retries: 3
      start_period: 5s
    restart: unless-stopped
    stop_grace_period: 10s

  worker:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: rayfarm:latest
    # Waits (up to 60 s) for the worker pair keygen writes, then renders.
    command:
      - sh
      - -c
      - |
        i=0; while [ ! -f /keys/worker.key ] && [ $$i -lt 60 ]; do sleep 1; i=$$((i + 1)); done
        exec rayfarm-worker
    environment:
      RAYFARM_MASTER: tcp://master:5555
      RAYFARM_KEYS: /keys
      RAYFARM_THREADS:
    volumes:
      - keys:/keys:ro
    depends_on:
      master:
        condition: service_healthy
    # Healthy = the master lists this container's worker (its name is
    # HOSTNAME:PID-SUFFIX, HOSTNAME the container's).
    healthcheck:
      test: rayfarm workers --master "$$RAYFARM_MASTER" --timeout 5 | grep -q " $$(hostname):[0-9]"
      interval: 15s
      timeout: 10s
      retries: 3
      start_period: 10s
    deploy:
      replicas: 2
    restart: unless-stopped
    stop_grace_period: 10s

volumes:
  keys:
  state:
