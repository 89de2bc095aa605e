# hsusim scale-out with podman-compose or docker compose: PostgreSQL (Debian's postgresql-15,
# Containerfile.postgres), two api nodes (127.0.0.1:8080 and :8082) and three worker nodes, all
# on one database. Put a load balancer in front of the api nodes; any api node answers for any
# job (they keep no job state of their own).
#
#   umask 022; head -c 24 /dev/urandom | base64 | tr -d '/+=' > deploy/hsusim-db-password   # once
#   podman-compose -p hsusim-pg -f deploy/compose-pg.yaml up -d --no-build  (or: docker compose -f ... up -d)
#   podman-compose -p hsusim-pg -f deploy/compose-pg.yaml down -v          (-v: the database volume too)
#   docker compose -f deploy/compose-pg.yaml up -d --scale worker=6        # more workers
#
# Debian's podman-compose 1.0.3 (tested by tests/it_container_compose_slow.py) differs from
# docker compose in four ways: it ignores `name:` (pass -p, else the project is "deploy"); it
# starts the nodes as soon as the database container runs (no service_healthy wait: a node
# that cannot connect exits and its restart policy starts it again until PostgreSQL is up);
# it has no --scale (edit deploy.replicas); `down` leaves the network (podman network rm
# PROJECT_default). With podman's CNI backend the nodes find "postgres" by name only with
# Debian's golang-github-containernetworking-plugin-dnsname installed.
#
# Variables (defaults in brackets): HSUSIM_DB_PASSWORD_FILE [./hsusim-db-password, beside this
# file], HSUSIM_API1_PORT [8080], HSUSIM_API2_PORT [8082] (loopback ports of the api nodes),
# HSUSIM_LEASE [30] (seconds a worker holds a job without renewing it).
#
# The nodes read the database URI from HSUSIM_DB and the password from the secret, which
# the shell of each command puts in libpq's PGPASSWORD (never in the URI or the logs).
name: hsusim-pg
x-node: &node
  image: localhost/hsusim:latest
  build:
    context: ..
    dockerfile: deploy/Containerfile
  init: true
  environment:
    HSUSIM_DB: postgresql://hsusim@postgres:5432/hsusim
    HSUSIM_LEASE: "${HSUSIM_LEASE:-30}"
  secrets:
    - hsusim_db_password
  read_only: true
  tmpfs:
    - /tmp
  cap_drop:
    - ALL
  security_opt:
    - no-new-privileges:true
  stop_signal: SIGTERM
  stop_grace_period: 60s
  restart: unless-stopped
  depends_on:
    postgres:
      condition: service_healthy
services:
  postgres:
    image: localhost/hsusim-postgres:15
    build:
      context: .
      dockerfile: Containerfile.postgres
    environment:
      POSTGRES_DB: hsusim
      POSTGRES_USER: hsusim
      POSTGRES_PASSWORD_FILE: /run/secrets/hsusim_db_password
    secrets:
      - hsusim_db_password
    volumes:
      - hsusim-pgdata:/var/lib/postgresql/data
    stop_grace_period: 60s
    restart: unless-stopped
  api-1:
    <<: *node
    entrypoint: ["/usr/bin/catatonit", "--", "/bin/sh", "-c",
                 "PGPASSWORD=$$(cat /run/secrets/hsusim_db_password) exec hsusimd --role api --listen 0.0.0.0:8080 --static-dir /usr/share/hsusim/web"]
    ports:
      - "127.0.0.1:${HSUSIM_API1_PORT:-8080}:8080"
  api-2:
    <<: *node
    entrypoint: ["/usr/bin/catatonit", "--", "/bin/sh", "-c",
                 "PGPASSWORD=$$(cat /run/secrets/hsusim_db_password) exec hsusimd --role api --listen 0.0.0.0:8080 --static-dir /usr/share/hsusim/web"]
    ports:
      - "127.0.0.1:${HSUSIM_API2_PORT:-8082}:8080"
  worker:
    <<: *node
    entrypoint: ["/usr/bin/catatonit", "--", "/bin/sh", "-c",
                 "PGPASSWORD=$$(cat /run/secrets/hsusim_db_password) exec hsusimd --role worker --listen 0.0.0.0:8080"]
    deploy:
      replicas: 3
volumes:
  hsusim-pgdata: {}
secrets:
  hsusim_db_password:
    # readable by the images' users (uid 10001 and postgres): mode 0644 on a private folder
    file: ${HSUSIM_DB_PASSWORD_FILE:-./hsusim-db-password}
