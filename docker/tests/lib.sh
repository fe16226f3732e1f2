# shellcheck shell=bash
# Shell helpers shared by the scripts that start servers on loopback (docker/tests, docker/bench,
# scripts/ci/70-s3.sh). Source it; it defines functions only.

# Makes a scratch directory $work, removed at exit together with the server whose pid the
# caller puts in $server (killed if still running).
scratch_with_server() {
  work=$(mktemp -d)
  server=
  trap '[ -z "$server" ] || kill "$server" 2>/dev/null || true; rm -rf "$work"' EXIT
}

# A TCP port on 127.0.0.1 that was free a moment ago (for servers that cannot bind port 0).
free_port() {
  python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'
}

# Waits until URL answers 2xx, at most SECONDS; on time-out prints the tail of LOG and fails.
wait_for_http() { # wait_for_http URL SECONDS LOG
  local deadline=$((SECONDS + $2))
  until curl -fsS -o /dev/null "$1" 2>/dev/null; do
    if [ "$SECONDS" -ge "$deadline" ]; then
      echo "no answer from $1 in $2 s; log:" >&2
      tail -n 30 "$3" >&2
      return 1
    fi
    sleep 0.2
  done
}
