#!/usr/bin/env bash
# CI step: the S3 result store against a real S3-protocol server, and scale-out.
#   1. s3s-fs (crates.io, the s3s project's file-system S3 server) on a loopback port;
#   2. the S3 store's own test against it (`store::s3` ignored test);
#   3. two `duodance serve` processes sharing one bucket: a job submitted to either is answered
#      (status and result, byte for byte) by the other, and its record is in the bucket;
#   4. a long job on one replica: another reports its progress, and a third replica started
#      while it runs leaves it alone (its owner's heartbeat is fresh), so it still succeeds.
# Idempotent; installs s3s-fs with cargo when missing; every wait is bounded.
set -euo pipefail
cd "$(dirname "$0")/../.."
S3S_VERSION=0.14.1
BIN=${DUODANCE_BIN:-target/release/duodance}
MODELS_DIR=tests/fixtures/models
SONG=../shared/music/tracks/short_6s_22k_mono_chromium-bsu_music-game.wav
BUCKET=duodance-ci
# Few diffusion steps: this is about where results live, not about the model.
STEPS=4
# A job of check 4 that runs for a while (about 40 ms a step for each 5-s window here) after the
# third replica is ready: the most steps a request may ask for on a 30-s song. The check fails,
# rather than passing vacuously, if it ends sooner.
LONG_SONG=../shared/music/tracks/swing_openmsx_moo-moo-boogie_48k_30s.wav
LONG_STEPS=200

if ! s3s-fs --version 2>/dev/null | grep -q " $S3S_VERSION$"; then
  timeout 1800 cargo install --locked s3s-fs --version "$S3S_VERSION" --features binary
fi
[ -x "$BIN" ] || timeout 1800 cargo build --release --locked -p duodance

work=$(mktemp -d)
pids=()
cleanup() {
  for pid in "${pids[@]}"; do kill "$pid" 2>/dev/null || true; done
  wait 2>/dev/null || true
  rm -rf "$work"
}
trap cleanup EXIT

# shellcheck source=docker/tests/lib.sh
. docker/tests/lib.sh

# 1. The S3 server. A bucket of s3s-fs is a directory of its root.
mkdir -p "$work/s3/$BUCKET"
s3_port=$(free_port)
export AWS_ACCESS_KEY_ID=duodance-ci AWS_SECRET_ACCESS_KEY=duodance-ci-secret AWS_REGION=us-east-1
export AWS_ENDPOINT_URL="http://127.0.0.1:$s3_port" AWS_ALLOW_HTTP=true
s3s-fs --host 127.0.0.1 --port "$s3_port" --access-key "$AWS_ACCESS_KEY_ID" --secret-key "$AWS_SECRET_ACCESS_KEY" \
  "$work/s3" >"$work/s3s.log" 2>&1 &
pids+=($!)
deadline=$((SECONDS + 30))
until curl -s -o /dev/null "$AWS_ENDPOINT_URL"; do
  [ "$SECONDS" -lt "$deadline" ] || { echo "s3s-fs did not start" >&2; cat "$work/s3s.log" >&2; exit 1; }
  sleep 0.2
done
echo "s3s-fs $S3S_VERSION on $AWS_ENDPOINT_URL"

# 2. The store against it. `--workspace` selects what `cargo test --workspace --release` built,
# so the same feature set is reused and nothing is compiled again.
DUODANCE_TEST_S3_URL="s3://$BUCKET/store-test" timeout 900 \
  cargo test --workspace --release --locked --lib -- --ignored store::s3

# 3. Two replicas, one bucket.
start_replica() { # start_replica NAME: exports URL_<NAME>
  local port
  port=$(free_port)
  DUODANCE_STORE_URL="s3://$BUCKET/replicas" DUODANCE_LISTEN="127.0.0.1:$port" DUODANCE_WORKERS=1 \
    DUODANCE_MODELS_DIR="$MODELS_DIR" DUODANCE_DATA_DIR="$work/data-$1" \
    "$BIN" serve >"$work/replica-$1.log" 2>&1 &
  pids+=($!)
  printf -v "URL_$1" '%s' "http://127.0.0.1:$port"
  wait_for_http "http://127.0.0.1:$port/readyz" 60 "$work/replica-$1.log"
}
start_replica A
start_replica B
echo "replicas on $URL_A and $URL_B"

failed=0
passed=0
check() { # check NAME CONDITION-COMMAND…
  local name=$1; shift
  if "$@"; then passed=$((passed + 1)); echo "ok   $name"; else failed=$((failed + 1)); echo "FAIL $name"; fi
}

# Submits the song to one replica (seed picks a distinct result) and follows it on the other.
cross_replica() { # cross_replica SUBMIT_URL READ_URL SEED
  local job id state deadline
  job=$(curl -fsS -X POST -H 'Content-Type: audio/wav' --data-binary "@$SONG" "$1/v1/jobs?steps=$STEPS&seed=$3") || return 1
  id=$(jq -er .id <<<"$job") || return 1
  deadline=$((SECONDS + 180))
  while :; do
    # A 404 here means the reader cannot see the submitter's job at all.
    state=$(curl -fsS "$2/v1/jobs/$id" | jq -er .state) || { echo "job $id: not visible on $2" >&2; return 1; }
    case "$state" in succeeded) break ;; failed | canceled) echo "job $id $state" >&2; return 1 ;; esac
    [ "$SECONDS" -lt "$deadline" ] || { echo "job $id still $state after 180 s" >&2; return 1; }
    sleep 0.5
  done
  curl -fsS -o "$work/$id.from-reader.glb" "$2/v1/jobs/$id/result?format=glb" || return 1
  curl -fsS -o "$work/$id.from-submitter.glb" "$1/v1/jobs/$id/result?format=glb" || return 1
  [ "$(head -c 4 "$work/$id.from-reader.glb")" = glTF ] || { echo "job $id: not a GLB" >&2; return 1; }
  cmp -s "$work/$id.from-reader.glb" "$work/$id.from-submitter.glb" || { echo "job $id: replicas differ" >&2; return 1; }
  # The record is in the bucket, not in either replica's data directory.
  [ -f "$work/s3/$BUCKET/replicas/jobs/$id.json" ] || { echo "job $id: no record in the bucket" >&2; return 1; }
}
check "a job submitted to A is answered by B" cross_replica "$URL_A" "$URL_B" 1
check "a job submitted to B is answered by A" cross_replica "$URL_B" "$URL_A" 2
# Submits a long job to A, sees its progress on B, starts replica C while it runs, and follows
# the job to its end on C.
job_survives_a_new_replica() {
  local job id state deadline
  job=$(curl -fsS -X POST -H 'Content-Type: audio/wav' --data-binary "@$LONG_SONG" "$URL_A/v1/jobs?steps=$LONG_STEPS&seed=3") || return 1
  id=$(jq -er .id <<<"$job") || return 1
  deadline=$((SECONDS + 60))
  until [ "$(curl -fsS "$URL_B/v1/jobs/$id" | jq -r '.state == "running" and .progress > 0.05')" = true ]; do
    [ "$SECONDS" -lt "$deadline" ] || { echo "job $id: B never saw it running with progress" >&2; return 1; }
    sleep 0.5
  done
  start_replica C
  state=$(curl -fsS "$URL_A/v1/jobs/$id" | jq -er .state) || return 1
  [ "$state" = running ] || { echo "job $id was $state once C was ready: raise LONG_STEPS" >&2; return 1; }
  deadline=$((SECONDS + 300))
  while :; do
    state=$(curl -fsS "$URL_C/v1/jobs/$id" | jq -er .state) || return 1
    case "$state" in
      succeeded) return 0 ;;
      failed | canceled) echo "job $id $state: $(curl -fsS "$URL_C/v1/jobs/$id")" >&2; return 1 ;;
    esac
    [ "$SECONDS" -lt "$deadline" ] || { echo "job $id still $state after 300 s" >&2; return 1; }
    sleep 0.5
  done
}
check "a replica started while A runs a job leaves it alone" job_survives_a_new_replica
check "the replicas wrote nothing locally" bash -c "[ -z \"\$(find '$work/data-A' '$work/data-B' '$work/data-C' -type f 2>/dev/null)\" ]"

echo "s3: $passed passed, $failed failed"
if [ "$failed" != 0 ]; then
  for name in A B C; do
    [ -f "$work/replica-$name.log" ] || continue
    echo "--- replica $name log (tail)"; tail -n 20 "$work/replica-$name.log"
  done
  exit 1
fi
