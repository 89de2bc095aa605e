#!/bin/sh
# pg-entrypoint.sh - the PostgreSQL container's start (Containerfile.postgres): initialises
# $PGDATA on the first start (database $POSTGRES_DB owned by $POSTGRES_USER, password from the
# file $POSTGRES_PASSWORD_FILE, scram-sha-256 for TCP clients), then runs the server in the
# foreground (exec: it receives the container's stop signal, SIGINT = fast shutdown).
set -eu
: "${POSTGRES_DB:=hsusim}" "${POSTGRES_USER:=hsusim}"
if [ ! -s "$PGDATA/PG_VERSION" ]; then
  pw=$(cat "${POSTGRES_PASSWORD_FILE:?set POSTGRES_PASSWORD_FILE to a file holding the password}")
  initdb -D "$PGDATA" -U postgres -A peer -E UTF8 --locale C >/dev/null
  printf "local all all peer\nhost all all 0.0.0.0/0 scram-sha-256\nhost all all ::/0 scram-sha-256\n" \
    > "$PGDATA/pg_hba.conf"
  printf "listen_addresses = '*'\npassword_encryption = scram-sha-256\nmax_connections = 200\n" \
    >> "$PGDATA/postgresql.conf"
  pg_ctl -D "$PGDATA" -o "-c listen_addresses=''" -w start >/dev/null
  psql -v ON_ERROR_STOP=1 -q -d postgres -v u="$POSTGRES_USER" -v p="$pw" -v d="$POSTGRES_DB" <<'SQL'
CREATE ROLE :"u" LOGIN PASSWORD :'p';
CREATE DATABASE :"d" OWNER :"u";
SQL
  pg_ctl -D "$PGDATA" -m fast -w stop >/dev/null
fi
exec postgres -D "$PGDATA"
