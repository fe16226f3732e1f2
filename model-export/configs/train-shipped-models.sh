#!/usr/bin/env bash
# Trains and exports the shipped models (issue 7 item 2): the default preset on `mel+rhythm`,
# `baseline` (the thesis' comparison, shipped beside it) and `mel` (the other one), each for MINUTES
# of wall time, resuming where a checkpoint exists; then guidance-distils `mel+rhythm` into the
# default model, salsa-mel-rhythm-distilled (a new student of the trained model, DISTILL_MINUTES of
# wall time, default 58; one network row per step instead of two). Needs the dataset built *with*
# audio features:
#   (cd model-export && .venv/bin/python -m duodance_train.dataset build)
# Usage (from the repository root): model-export/configs/train-shipped-models.sh [MINUTES] [SETS...]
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
if (($#)); then sets=("$@"); else sets=(mel+rhythm baseline mel); fi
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
  marks=()
  [[ "$set" == mel+rhythm ]] && marks=(--guidance 8 --early-guidance 700:12)
  "$py" -m duodance_train.cli export "$checkpoint" --out "../../server/models/${name}" --name "$name" "${marks[@]}"
  rm -f "../checkpoints/${name}.loss.png"  # the exported model carries loss.png
  if [[ "$set" == mel+rhythm ]]; then
    # The student learns the schedule just written into the teacher's manifest (a student refuses a
    # teacher that changed since, so each retrained teacher gets a new one).
    student=../checkpoints/salsa-mel-rhythm-distilled.pt
    OMP_NUM_THREADS=2 "$py" -m duodance_train.cli distill --teacher "$checkpoint" --guidance 8 --early-guidance 700:12 \
      --steps 50 --lr 1e-4 --checkpoint "$student" --minutes "${DISTILL_MINUTES:-58}" --threads 2
    "$py" -m duodance_train.cli export "$student" --out ../../server/models/salsa-mel-rhythm-distilled \
      --name salsa-mel-rhythm-distilled --default
    rm -f ../checkpoints/salsa-mel-rhythm-distilled.loss.png
  fi
done
