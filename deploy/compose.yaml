# hsusim with podman-compose or docker compose: one service, its database on a named volume,
# the dashboard and API on 127.0.0.1:8080, bearer tokens on (writes need the token).
#
#   umask 022; head -c 32 /dev/urandom | base64 > deploy/hsusim-token   # once; keep it private
#   podman-compose -f deploy/compose.yaml up -d        (or: docker compose -f ... up -d)
#   curl -H "Authorization: Bearer $(cat deploy/hsusim-token)" ...
#
# The image is built from the repository root (see docs/parts/deploy-web.md); on a machine
# without a registry build it first with deploy/podman-env.sh, then `up` finds it locally.
name: hsusim
services:
  hsusimd:
    image: localhost/hsusim:latest
    build:
      context: ..
      dockerfile: deploy/Containerfile
    # catatonit is the image's entrypoint, so SIGTERM reaches hsusimd; init: true is harmless.
    init: true
    command:
      - hsusimd
      - --listen
      - 0.0.0.0:8080
      - --db
      - /var/lib/hsusim/hsusim.db
      - --static-dir
      - /usr/share/hsusim/web
      - --token-file
      - /run/secrets/hsusim_token
    ports:
      # Loopback only; put a TLS reverse proxy in front to publish it.
      - "127.0.0.1:8080:8080"
    volumes:
      - hsusim-data:/var/lib/hsusim
    secrets:
      - hsusim_token
    read_only: true
    tmpfs:
      - /tmp
    cap_drop:
      - ALL
    security_opt:
      - no-new-privileges:true
    ulimits:
      nofile:
        soft: 20000
        hard: 20000
    # SIGTERM: stop accepting, let running jobs finish within the grace period, re-queue the rest.
    stop_signal: SIGTERM
    stop_grace_period: 60s
    restart: unless-stopped
    healthcheck:
      test: ["CMD", "/bin/bash", "-c", "exec 3<>/dev/tcp/127.0.0.1/8080 && printf 'GET /healthz HTTP/1.0\\r\\nHost: localhost\\r\\n\\r\\n' >&3 && read -r -t 3 v code rest <&3 && [ \"$$code\" = 200 ]"]
      interval: 10s
      timeout: 3s
      retries: 3
      start_period: 5s
volumes:
  hsusim-data: {}
secrets:
  hsusim_token:
    # Must be readable by the image's user (uid 10001): mode 0644 on a private host folder.
    file: ./hsusim-token
