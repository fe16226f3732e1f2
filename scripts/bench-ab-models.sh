#!/usr/bin/env bash
# A/B timing of two shipped models on one song, end to end through the CLI (model load included),
# alternated so that a change in the VM's speed hits both; prints each run and the host's steal
# share of the CPU over the whole loop. Run on a quiet machine.
#   scripts/bench-ab-models.sh MODEL_A MODEL_B [SONG] [ROUNDS]
# (defaults: the README demo track, 3 rounds; target/release/duodance, built with
#  `cargo build --release -p duodance`)
set -euo pipefail
cd "$(dirname "$0")/.."
a=$1 b=$2
song=${3:-../shared/music/tracks/swing_openmsx_moo-moo-boogie_48k_30s.wav}
rounds=${4:-3}
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
# steal and total jiffies of /proc/stat's cpu line
cpu_jiffies() { awk '/^cpu /{ print $9, $2 + $3 + $4 + $5 + $6 + $7 + $8 + $9 }' /proc/stat; }
read -r steal0 total0 < <(cpu_jiffies)
for round in $(seq "$rounds"); do
  for model in "$a" "$b"; do
    start=$(date +%s.%N)
    target/release/duodance generate "$song" --seed 3 --model "$model" --out "$out/$model.json" 2>/dev/null
    echo "$model round $round: $(echo "$(date +%s.%N) - $start" | bc) s"
  done
done
read -r steal1 total1 < <(cpu_jiffies)
echo "steal share: $(echo "scale=3; ($steal1 - $steal0) / ($total1 - $total0)" | bc)"
