# docker/compose.yaml - a master and N workers on one Docker host (or a swarm).
#
#   docker compose -f docker/compose.yaml up -d --build --scale worker=4
#   rayfarm submit --master tcp://127.0.0.1:5555 scenes/seed.json -o out/seed.png
#   docker compose -f docker/compose.yaml exec master rayfarm workers --master tcp://127.0.0.1:5555
#
# Workers are scalable: no container_name and no published port; they reach
# the master by its service name. Only the master publishes a port
# (RAYFARM_PORT on the host, default 5555). RAYFARM_THREADS (default: all
# cores of the container) sets each worker's render threads.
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
    # CURVE is on (--keys /keys) as soon as the keys volume holds master.pub.
    command:
      - sh
      - -c
      - |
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
      test: ["CMD", "rayfarm", "status", "--master", "tcp://127.0.0.1:5555", "--timeout", "5"]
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
    command: ["rayfarm-worker"]
    environment:
      RAYFARM_MASTER: tcp://master:5555
      RAYFARM_THREADS: ${RAYFARM_THREADS:-}
      RAYFARM_KEYS: /keys
    volumes:
      - keys:/keys:ro
    depends_on:
      master:
        condition: service_healthy
    # Healthy = the master lists this container's worker (its name is HOST:PID).
    healthcheck:
      test: ["CMD-SHELL", "rayfarm workers --master \"$$RAYFARM_MASTER\" --timeout 5 | grep -q \" $$(hostname):[0-9]\""]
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
