#!/usr/bin/env bash
# Sizes the container's memory request and limit (docker/k8s/deployment.yaml): peak resident
# memory (VmHWM) of `duodance serve` with one worker as it generates songs of growing length,
# one after another, each a job from upload to `succeeded`. Results: benchmarks/shipping.md.
#   docker/bench/peak-rss.sh [MODELS_DIR] [BINARY]
#   (defaults: tests/fixtures/models, target/release/duodance; songs from ../shared/music/tracks)
set -euo pipefail
cd "$(dirname "$0")/../.." || exit 1
MODELS_DIR=${1:-tests/fixtures/models}
BIN=${2:-target/release/duodance}
SONGS=(short_6s_22k_mono_chromium-bsu_music-game.wav swing_openmsx_moo-moo-boogie_48k_30s.wav
  slow_lmms_alf42red-mauiwowi_48k_60s.ogg waltz34_openmsx_boogi-marabi_48k.flac)
# shellcheck source=docker/tests/lib.sh
. docker/tests/lib.sh
scratch_with_server
port=$(free_port)
base="http://127.0.0.1:$port"
"$BIN" serve --listen "127.0.0.1:$port" --models-dir "$MODELS_DIR" --data-dir "$work/data" --workers 1 \
  >"$work/server.log" 2>&1 &
server=$!
wait_for_http "$base/readyz" 60 "$work/server.log"
peak_mib() { awk '/^VmHWM/ { printf "%.0f", $2 / 1024 }' "/proc/$server/status"; }

echo "| song | seconds of audio | job wall time, s | peak RSS so far, MiB |"
echo "|---|---|---|---|"
echo "| (idle, model loaded) | 0 | – | $(peak_mib) |"
for song in "${SONGS[@]}"; do
  file=../shared/music/tracks/$song
  start=$(date +%s.%N)
  id=$(curl -fsS -X POST -H 'Content-Type: application/octet-stream' --data-binary "@$file" "$base/v1/jobs" | jq -er .id)
  deadline=$((SECONDS + 600))
  until [ "$(curl -fsS "$base/v1/jobs/$id" | jq -r .state)" = succeeded ]; do
    [ "$SECONDS" -lt "$deadline" ] || { echo "job for $song not done in 600 s" >&2; exit 1; }
    sleep 0.2
  done
  elapsed=$(python3 -c "import sys; print(f'{float(sys.argv[2]) - float(sys.argv[1]):.1f}')" "$start" "$(date +%s.%N)")
  seconds=$(curl -fsS "$base/v1/jobs/$id/result?format=json" | jq -r '.duration_s * 10 | round / 10')
  echo "| $song | $seconds | $elapsed | $(peak_mib) |"
done
