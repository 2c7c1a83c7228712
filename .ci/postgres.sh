#!/usr/bin/env bash
# A throwaway PostgreSQL for the tests: installs PostgreSQL with apt when its server binaries
# are missing (Debian, as root), initdb's a temporary data directory with trust auth, starts it
# on 127.0.0.1 on a free port with fsync off, creates the test database and exports
# DATABASE_URL. Nothing of the machine's own clusters is touched.
#
# Sourced (what .ci/run does):
#     source .ci/postgres.sh
#     pg_test_start        # exports DATABASE_URL and stops the server on EXIT (trap)
# Run as a command:
#     eval "$(bash .ci/postgres.sh start)"   # prints export lines; the server keeps running
#     bash .ci/postgres.sh stop "$TPMDDN_PG_DATA"
#
# Settings (environment): TPMDDN_PG_DB (default tpmddn_test).

# pg_test_bindir: prints the directory of initdb/pg_ctl/postgres, installing them if needed.
pg_test_bindir() {
  local dir
  if command -v pg_ctl >/dev/null 2>&1 && command -v initdb >/dev/null 2>&1; then
    dirname "$(readlink -f "$(command -v pg_ctl)")"
    return 0
  fi
  dir=$(ls -d /usr/lib/postgresql/*/bin 2>/dev/null | sort -V | tail -n 1)
  if [ -n "$dir" ] && [ -x "$dir/pg_ctl" ] && [ -x "$dir/initdb" ]; then
    echo "$dir"
    return 0
  fi
  if [ "$(id -u)" -ne 0 ]; then
    echo "postgres.sh: no PostgreSQL server binaries and not root: install postgresql" >&2
    return 1
  fi
  echo "postgres.sh: installing postgresql with apt" >&2
  export DEBIAN_FRONTEND=noninteractive
  apt-get -o DPkg::Lock::Timeout=120 update -qq >&2 || return 1
  apt-get -o DPkg::Lock::Timeout=120 install -y -qq --no-install-recommends postgresql >&2 \
    || return 1
  dir=$(ls -d /usr/lib/postgresql/*/bin 2>/dev/null | sort -V | tail -n 1)
  if [ -z "$dir" ] || [ ! -x "$dir/pg_ctl" ]; then
    echo "postgres.sh: postgresql installed but no pg_ctl under /usr/lib/postgresql" >&2
    return 1
  fi
  echo "$dir"
}

# pg_test_as_owner CMD...: runs CMD as the cluster's owner (postgres when we are root).
pg_test_as_owner() {
  if [ "$(id -u)" -eq 0 ]; then
    runuser -u postgres -- "$@"
  else
    "$@"
  fi
}

# pg_test_port_free PORT: true when nothing listens on 127.0.0.1:PORT.
pg_test_port_free() {
  ! (exec 3<>"/dev/tcp/127.0.0.1/$1") 2>/dev/null
}

# pg_test_launch: starts the server; sets TPMDDN_PG_DATA, TPMDDN_PG_BIN and DATABASE_URL.
pg_test_launch() {
  local bin data port tries db
  db=${TPMDDN_PG_DB:-tpmddn_test}
  bin=$(pg_test_bindir) || return 1
  if [ "$(id -u)" -eq 0 ] && ! id postgres >/dev/null 2>&1; then
    useradd --system --home-dir /var/lib/postgresql --shell /bin/bash postgres || return 1
  fi
  data=$(mktemp -d "${TMPDIR:-/tmp}/tpmddn-pg.XXXXXX") || return 1
  if [ "$(id -u)" -eq 0 ]; then
    chown postgres "$data"
  fi
  chmod 700 "$data"
  if ! pg_test_as_owner "$bin/initdb" -D "$data" -U postgres --auth=trust -E UTF8 \
      --no-locale --no-sync >"$data.initdb.log" 2>&1; then
    echo "postgres.sh: initdb failed:" >&2
    cat "$data.initdb.log" >&2
    return 1
  fi
  for tries in 1 2 3 4 5 6 7 8; do
    port=$(( 20000 + (RANDOM % 20000) ))
    pg_test_port_free "$port" || continue
    if pg_test_as_owner "$bin/pg_ctl" -D "$data" -w -t 30 -l "$data/server.log" \
        -o "-c listen_addresses=127.0.0.1 -p $port -c unix_socket_directories=$data \
            -c fsync=off -c synchronous_commit=off -c full_page_writes=off \
            -c max_connections=100" start >/dev/null 2>&1; then
      break
    fi
    port=""
  done
  if [ -z "$port" ]; then
    echo "postgres.sh: the server did not start; its log:" >&2
    cat "$data/server.log" >&2 2>/dev/null
    return 1
  fi
  if ! pg_test_as_owner "$bin/createdb" -h 127.0.0.1 -p "$port" -U postgres "$db" >&2; then
    echo "postgres.sh: createdb $db failed" >&2
    pg_test_as_owner "$bin/pg_ctl" -D "$data" -m immediate stop >/dev/null 2>&1
    return 1
  fi
  rm -f "$data.initdb.log"
  TPMDDN_PG_DATA=$data
  TPMDDN_PG_BIN=$bin
  DATABASE_URL="postgres://postgres@127.0.0.1:$port/$db"
  export TPMDDN_PG_DATA TPMDDN_PG_BIN DATABASE_URL
}

# pg_test_stop [DATA]: stops the server of DATA (default $TPMDDN_PG_DATA) and removes DATA.
pg_test_stop() {
  local data=${1:-${TPMDDN_PG_DATA:-}} bin=${TPMDDN_PG_BIN:-}
  [ -n "$data" ] && [ -d "$data" ] || return 0
  [ -n "$bin" ] || bin=$(pg_test_bindir 2>/dev/null) || bin=""
  if [ -n "$bin" ] && [ -f "$data/postmaster.pid" ]; then
    pg_test_as_owner "$bin/pg_ctl" -D "$data" -m immediate -w stop >/dev/null 2>&1 || true
  fi
  rm -rf "$data"
}

# pg_test_start: pg_test_launch, then stop the server when the calling shell exits.
pg_test_start() {
  pg_test_launch || return 1
  trap 'pg_test_stop' EXIT
  echo "postgres.sh: PostgreSQL ready at $DATABASE_URL (data $TPMDDN_PG_DATA)" >&2
}

if [ "${BASH_SOURCE[0]}" = "$0" ]; then
  set -uo pipefail
  case "${1:-start}" in
    start)
      pg_test_launch || exit 1
      printf 'export DATABASE_URL=%q\n' "$DATABASE_URL"
      printf 'export TPMDDN_PG_DATA=%q\n' "$TPMDDN_PG_DATA"
      printf 'export TPMDDN_PG_BIN=%q\n' "$TPMDDN_PG_BIN"
      ;;
    stop)
      pg_test_stop "${2:-}"
      ;;
    *)
      echo "usage: $0 [start | stop DATA_DIR]" >&2
      exit 2
      ;;
  esac
fi
