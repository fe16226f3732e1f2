#!/usr/bin/env bash
# Trains and exports the shipped models: the default preset on `mel+rhythm` (salsa-mel-rhythm),
# and on `baseline` and `mel` for comparison (not shipped: docs/eval/feature-sets.md), each for
# MINUTES of wall time, resuming where a checkpoint exists; then guidance-distils `mel+rhythm` into
# salsa-mel-rhythm-distilled (DISTILL_MINUTES of wall time, default 58; one network row per step
# instead of two), and fine-tunes it on every music tempo into the default model,
# salsa-mel-rhythm-tempo (TEMPO_MINUTES, default 85, resuming its checkpoint where one exists).
# Needs the dataset built *with* audio features:
#   (cd model-export && .venv/bin/python -m duodance_train.dataset build)
# Usage (from the repository root): model-export/configs/train-shipped-models.sh [MINUTES] [SETS...]
# (SETS default to mel+rhythm; `baseline` and `mel` train the comparison models)
# Checkpoints are model-export/checkpoints/<name>.pt (committed: sessions here end after 3 hours,
# and a run must be resumable in the next one); models go to server/models/<name>/.
# The guidance written into the default's manifest (8, and 12 at the steps with t ≥ 700) was
# measured after training: benchmarks/inference.md, "The joint-affinity weight sets the hold".
# Export ships the EMA of the weights. The shipped salsa-mel-rhythm-20218-avg is an average of two
# branches of one run (tools/average_checkpoints.py; its commands are in checkpoints/README.md),
# which this script resumes like any other checkpoint.
set -euo pipefail
minutes="${1:-120}"
shift || true
if (($#)); then sets=("$@"); else sets=(mel+rhythm); fi
cd "$(dirname "$0")/../src"
py=../.venv/bin/python
for set in "${sets[@]}"; do
  name="salsa-${set/+/-}"
  checkpoint="../checkpoints/${name}.pt"
  if [[ -f "$checkpoint" ]]; then
    OMP_NUM_THREADS=2 "$py" -m duodance_train.cli train --resume "$checkpoint" --minutes "$minutes"
  else
    OMP_NUM_THREADS=2 "$py" -m duodance_train.cli train --preset default --features "$set" --minutes "$minutes" \
      --checkpoint "$checkpoint"
  fi
  # Only mel+rhythm ships; the comparison sets are exported under target/ (ignored by git).
  marks=()
  out="../../target/models/${name}"
  [[ "$set" == mel+rhythm ]] && marks=(--guidance 8 --early-guidance 700:12) && out="../../server/models/${name}"
  "$py" -m duodance_train.cli export "$checkpoint" --out "$out" --name "$name" "${marks[@]}"
  rm -f "../checkpoints/${name}.loss.png"  # the exported model carries loss.png
  if [[ "$set" == mel+rhythm ]]; then
    # The student learns the schedule just written into the teacher's manifest (a student refuses a
    # teacher that changed since, so each retrained teacher gets a new one).
    student=../checkpoints/salsa-mel-rhythm-distilled.pt
    OMP_NUM_THREADS=2 "$py" -m duodance_train.cli distill --teacher "$checkpoint" --guidance 8 --early-guidance 700:12 \
      --steps 50 --lr 1e-4 --checkpoint "$student" --minutes "${DISTILL_MINUTES:-58}" --threads 2
    "$py" -m duodance_train.cli export "$student" --out ../../server/models/salsa-mel-rhythm-distilled \
      --name salsa-mel-rhythm-distilled
    rm -f ../checkpoints/salsa-mel-rhythm-distilled.loss.png
    # The default: the teacher fine-tuned on the dataset that pairs every music tempo (60–200 bpm),
    # sampled at guidance 6 at every step (chosen on the held-out protocol:
    # docs/eval/salsa-mel-rhythm-tempo-guidance/EVALUATION.md). The repository keeps its slim
    # checkpoint (cli slim), which resumes as a warm restart from the EMA.
    tempo=../checkpoints/salsa-mel-rhythm-tempo.pt
    if [[ -f "$tempo" ]]; then
      OMP_NUM_THREADS=2 "$py" -m duodance_train.cli train --resume "$tempo" --minutes "${TEMPO_MINUTES:-85}"
    else
      OMP_NUM_THREADS=2 "$py" -m duodance_train.cli train --fine-tune "$checkpoint" --checkpoint "$tempo" \
        --minutes "${TEMPO_MINUTES:-85}"
    fi
    "$py" -m duodance_train.cli export "$tempo" --out ../../server/models/salsa-mel-rhythm-tempo \
      --name salsa-mel-rhythm-tempo --guidance 6 --steps 50 --default
    rm -f ../checkpoints/salsa-mel-rhythm-tempo.loss.png
  fi
done
