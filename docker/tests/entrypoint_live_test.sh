#!/usr/bin/env bash
# Runs the real server through docker/entrypoint.sh as the image would (the image's settings,
# with paths of this checkout), then checks that the health check sees it, and that SIGTERM
# reaches the server itself (the entrypoint execs it) and stops it cleanly.
# Run: docker/tests/entrypoint_live_test.sh [BINARY]   (default target/release/duodance)
set -euo pipefail
cd "$(dirname "$0")/../.." || exit 1
BIN=$(realpath "${1:-target/release/duodance}")
# shellcheck source=docker/tests/lib.sh
. docker/tests/lib.sh
scratch_with_server
port=$(free_port)
export DUODANCE_LISTEN="127.0.0.1:$port" DUODANCE_LOG_FORMAT=json
DUODANCE_BIN="$BIN" DUODANCE_MODELS_DIR=tests/fixtures/models DUODANCE_DATA_DIR="$work/data" \
  docker/entrypoint.sh serve >"$work/server.log" 2>&1 &
server=$!

deadline=$((SECONDS + 60))
until docker/entrypoint.sh healthcheck 2>/dev/null; do
  if [ "$SECONDS" -ge "$deadline" ] || ! kill -0 "$server" 2>/dev/null; then
    echo "FAIL the server did not become healthy; log:"; tail -n 20 "$work/server.log"; exit 1
  fi
  sleep 0.2
done
echo "ok   healthcheck passes against the real server"

kill -TERM "$server"
status=0
timeout 30 tail --pid="$server" -f /dev/null || { echo "FAIL still running 30 s after SIGTERM"; exit 1; }
wait "$server" || status=$?
server=
if [ "$status" != 0 ]; then echo "FAIL exit status $status after SIGTERM; log:"; tail -n 20 "$work/server.log"; exit 1; fi
grep -q '"stopped"' "$work/server.log" || { echo "FAIL no graceful stop in the log"; exit 1; }
echo "ok   SIGTERM stops the server cleanly (exit 0)"
