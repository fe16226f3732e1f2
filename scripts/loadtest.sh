#!/usr/bin/env bash
# Load test of `POST /v1/dances` with wrk (Debian): a short clip, a new seed per request (no
# cache hits), concurrency 2× and 10× the worker pool, each for a bounded time. Prints one line
# per level (p50/p95/p99, throughput, statuses) and the server's peak RSS, then checks that the
# overloaded server answered only 2xx/429/503 and serves a request at once when load drops.
#
#   scripts/loadtest.sh [MODELS_DIR] [SECONDS_PER_LEVEL]
# Environment: WORKERS (default 2), QUEUE (default 8), STEPS (default 4), CLIP (audio file).
set -euo pipefail
cd "$(dirname "$0")/.."

models_dir=${1:-tests/fixtures/models}
seconds=${2:-20}
workers=${WORKERS:-2}
queue=${QUEUE:-8}
steps=${STEPS:-4}
clip=${CLIP:-../shared/music/tracks/short_6s_22k_mono_chromium-bsu_music-game.wav}

command -v wrk >/dev/null || apt-get install -y -qq wrk >/dev/null
cargo build --release --locked -p duodance --bin duodance

source scripts/lib/serve.sh
start_server --models-dir "$models_dir" --workers "$workers" --queue-capacity "$queue" --intra-op-threads 1

rss_kib() { awk '/^VmHWM/ {print $2}' "/proc/$server/status"; }
echo "machine: $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg); workers=$workers queue=$queue steps=$steps clip=$(basename "$clip")"
echo "idle RSS peak: $(( $(rss_kib) / 1024 )) MiB"
failed=0
for factor in 2 10; do
  connections=$(( factor * workers ))
  line=$(LOADTEST_CLIP="$clip" LOADTEST_STEPS="$steps" wrk -t 2 -c "$connections" -d "${seconds}s" --timeout 60s \
    -s scripts/loadtest/post-dance.lua "http://127.0.0.1:$port" | grep '^RESULT')
  echo "c=$connections (${factor}x workers) ${line#RESULT } peak_rss_mib=$(( $(rss_kib) / 1024 ))"
  case "$line" in *" sother=0 "*) ;; *) echo "FAIL: statuses other than 2xx/429/503"; failed=1 ;; esac
  kill -0 "$server" || { echo "FAIL: the server died"; exit 1; }
done

# Recovery: once the load stops, the queue drains and a new request is served without delay.
sleep 1
start=$(date +%s.%N)
status=$(curl -s -o /dev/null -w '%{http_code}' -H 'content-type: application/octet-stream' \
  --data-binary "@$clip" "http://127.0.0.1:$port/v1/dances?steps=$steps&seed=424242")
echo "after the load: status $status in $(python3 -c "print(round($(date +%s.%N) - $start, 2))") s"
[ "$status" = 200 ] || { echo "FAIL: no recovery"; failed=1; }
exit "$failed"
