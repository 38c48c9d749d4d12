#!/usr/bin/env bash
# A private Tango database for tests and trials, no root needed and no system database
# touched (docs/tango.md):
#   scripts/tango-db.sh start DIR   MariaDB from DIR/mysql on 127.0.0.1, Debian's DataBaseds
#                                   (package tango-db) on a free port, the schema loaded;
#                                   prints TANGO_HOST=127.0.0.1:PORT (also in DIR/tango_host)
#   scripts/tango-db.sh stop DIR    ends both (and removes nothing: rm -rf DIR after)
# Then: export TANGO_HOST=...; tango_admin --add-server hexapodd/m3 Hexapod sim/hexapod/m3
set -euo pipefail

usage() { echo "usage: $0 start|stop DIR" >&2; exit 2; }
[ $# -eq 2 ] || usage
cmd=$1
dir=$(realpath -m "$2")
schema=/usr/share/dbconfig-common/data/tango-db/install/mysql
databaseds=/usr/lib/tango/DataBaseds

free_port() {
  /usr/bin/python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'
}

# Waits (bounded) until the command succeeds.
wait_for() {
  local what=$1; shift
  for _ in $(seq 1 200); do
    if "$@" >/dev/null 2>&1; then return 0; fi
    sleep 0.05
  done
  echo "tango-db: $what did not come up (logs in $dir)" >&2
  return 1
}

stop() {
  for pidfile in "$dir/databaseds.pid" "$dir/mariadb.pid"; do
    [ -f "$pidfile" ] || continue
    local pid
    pid=$(cat "$pidfile")
    if kill -0 "$pid" 2>/dev/null; then
      kill "$pid"
      for _ in $(seq 1 100); do kill -0 "$pid" 2>/dev/null || break; sleep 0.05; done
      kill -0 "$pid" 2>/dev/null && kill -9 "$pid"
    fi
    rm -f "$pidfile"
  done
}

case $cmd in
  start)
    for f in $schema $databaseds /usr/bin/tango_admin; do
      [ -e "$f" ] || { echo "tango-db: $f is missing: scripts/install-deps.sh installs tango-db and libtango-tools" >&2; exit 1; }
    done
    mkdir -p "$dir"
    password=$(od -An -N12 -tx1 /dev/urandom | tr -d ' \n')
    db_port=$(free_port)
    tango_port=$(free_port)
    sock="$dir/mysql.sock"
    if [ ! -d "$dir/mysql" ]; then
      mariadb-install-db --no-defaults --user="$(id -un)" --datadir="$dir/mysql" --skip-test-db \
        --auth-root-authentication-method=socket > "$dir/install.log" 2>&1
    fi
    mariadbd --no-defaults --user="$(id -un)" --datadir="$dir/mysql" --socket="$sock" --pid-file="$dir/mariadb.pid" \
      --port="$db_port" --bind-address=127.0.0.1 --skip-name-resolve --log-error="$dir/mariadb.log" &
    wait_for "MariaDB" mariadb --no-defaults --socket="$sock" -u root -e 'select 1'
    mariadb --no-defaults --socket="$sock" -u root <<SQL
CREATE DATABASE IF NOT EXISTS tango;
CREATE USER IF NOT EXISTS 'tango'@'127.0.0.1' IDENTIFIED BY '$password';
ALTER USER 'tango'@'127.0.0.1' IDENTIFIED BY '$password';
GRANT ALL PRIVILEGES ON tango.* TO 'tango'@'127.0.0.1';
SQL
    if [ "$(mariadb --no-defaults --socket="$sock" -u root -N -e 'select count(*) from information_schema.tables where table_schema="tango"')" = 0 ]; then
      mariadb --no-defaults --socket="$sock" -u root tango < $schema
    fi
    TANGO_HOST=127.0.0.1:$tango_port MYSQL_HOST=127.0.0.1:$db_port MYSQL_USER=tango MYSQL_PASSWORD=$password \
      MYSQL_DATABASE=tango ORBunixTransportDirectory="$dir" \
      $databaseds 2 -ORBendPoint "giop:tcp:127.0.0.1:$tango_port" > "$dir/databaseds.log" 2>&1 &
    echo $! > "$dir/databaseds.pid"
    if ! TANGO_HOST=127.0.0.1:$tango_port ORBunixTransportDirectory="$dir" tango_admin --ping-database 20; then
      echo "tango-db: DataBaseds did not answer (see $dir/databaseds.log)" >&2
      stop
      exit 1
    fi
    echo "127.0.0.1:$tango_port" > "$dir/tango_host"
    echo "TANGO_HOST=127.0.0.1:$tango_port"
    ;;
  stop) stop ;;
  *) usage ;;
esac
