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
# Short sync clips and few workers keep generated requests cheap on a 2-core machine.
source scripts/lib/serve.sh
start_server --models-dir tests/fixtures/models --workers 1 --queue-capacity 4 --max-sync-audio-s 5 \
  --request-timeout-s 60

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
