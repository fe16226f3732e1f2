#!/usr/bin/env bash
# A/B of two duodance binaries' `beats` on one audio file: RUNS alternating pairs, wall seconds of
# each process and the host's steal share of the CPU over it (/proc/stat), then the medians and
# their ratio. Run it on an otherwise idle machine.
# Usage: scripts/bench-ab-beats.sh OLD_BINARY NEW_BINARY AUDIO [RUNS=5]
set -euo pipefail
old="$1" new="$2" audio="$3" runs="${4:-5}"
cpu() { awk '/^cpu /{print $9, $2+$3+$4+$5+$6+$7+$8+$9}' /proc/stat; }
declare -A times
echo "| run | binary | wall s | steal % |"
echo "|---|---|---|---|"
for run in $(seq "$runs"); do
  for side in old new; do
    binary="${!side}"
    read -r steal0 total0 < <(cpu)
    start=$(date +%s.%N)
    "$binary" beats "$audio" >/dev/null
    end=$(date +%s.%N)
    read -r steal1 total1 < <(cpu)
    wall=$(echo "$end - $start" | bc)
    times[$side]+="$wall "
    printf "| %s | %s | %.3f | %.1f |\n" "$run" "$side" "$wall" "$(echo "100 * ($steal1 - $steal0) / ($total1 - $total0 + 0.0001)" | bc -l)"
  done
done
median() { tr ' ' '\n' | grep . | sort -n | awk '{v[NR]=$1} END {print (NR % 2) ? v[(NR+1)/2] : (v[NR/2] + v[NR/2+1]) / 2}'; }
m_old=$(echo "${times[old]}" | median) m_new=$(echo "${times[new]}" | median)
printf "\nmedian: old %.3f s, new %.3f s, new / old %.3f\n" "$m_old" "$m_new" "$(echo "$m_new / $m_old" | bc -l)"
