#!/usr/bin/env bash
# CI step: schemathesis (PyPI) generates requests from openapi.yaml against a live
# `duodance serve` (tiny test model, 127.0.0.1) and fails on any 5xx or any answer whose status,
# content type or body breaks the schema. Bounded: few examples per operation, a hard timeout.
set -euo pipefail
cd "$(dirname "$0")/../.."

SCHEMATHESIS_VERSION=4.32.5
venv=target/ci/schemathesis-venv
if [ ! -x "$venv/bin/st" ]; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet "schemathesis==$SCHEMATHESIS_VERSION"
fi

cargo build --release --locked -p duodance --bin duodance
port=$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
data_dir=$(mktemp -d)
log=$(mktemp)
# Short sync clips and few workers keep generated requests cheap on a 2-core machine.
target/release/duodance serve --listen "127.0.0.1:$port" --models-dir tests/fixtures/models \
  --data-dir "$data_dir" --workers 1 --queue-capacity 4 --max-sync-audio-s 5 \
  --request-timeout-s 60 >"$log" 2>&1 &
server=$!
cleanup() {
  kill "$server" 2>/dev/null || true
  wait "$server" 2>/dev/null || true
  rm -rf "$data_dir" "$log"
}
trap cleanup EXIT

for _ in $(seq 1 120); do
  curl -fsS "http://127.0.0.1:$port/readyz" >/dev/null 2>&1 && break
  kill -0 "$server" 2>/dev/null || { echo "the server exited:"; cat "$log"; exit 1; }
  sleep 0.5
done
curl -fsS "http://127.0.0.1:$port/readyz" >/dev/null || { echo "the server never became ready:"; cat "$log"; exit 1; }

status=0
timeout 420 "$venv/bin/st" run openapi.yaml --url "http://127.0.0.1:$port" \
  --checks not_a_server_error,status_code_conformance,content_type_conformance,response_schema_conformance \
  --phases examples,coverage,fuzzing --max-examples 15 --seed 1 --workers 1 \
  --request-timeout 90 --no-color || status=$?
if [ "$status" -ne 0 ]; then
  echo "schemathesis failed (exit $status); server log tail:"
  tail -n 40 "$log"
fi
exit "$status"
