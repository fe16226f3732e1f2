#!/usr/bin/env bash
# Trains and exports the shipped models. The default preset on `mel+rhythm` (salsa-mel-rhythm), and
# on `baseline` and `mel` for comparison (docs/eval/feature-sets.md), each for MINUTES of wall time,
# resuming where a checkpoint exists; none of these ships any more (exported under target/models).
# Then `mel+rhythm` is fine-tuned on every music tempo into salsa-mel-rhythm-tempo (TEMPO_MINUTES,
# default 85, resuming its checkpoint where one exists; ships as the previous default, guided), and
# that is guidance-distilled into the default model, salsa-mel-rhythm-tempo-distilled
# (DISTILL_MINUTES, default 40; one network row per step instead of two).
# Needs the dataset built *with* audio features:
#   (cd model-export && .venv/bin/python -m duodance_train.dataset build)
# Usage (from the repository root): model-export/configs/train-shipped-models.sh [MINUTES] [SETS...]
# (SETS default to mel+rhythm; `baseline` and `mel` train the comparison models)
# Checkpoints are model-export/checkpoints/<name>.pt (committed: sessions here end after 3 hours,
# and a run must be resumable in the next one); models go to server/models/<name>/.
# The guidance schedules written into the manifests were measured after training
# (docs/eval/salsa-mel-rhythm-tempo-guidance/EVALUATION.md). Export ships the EMA of the weights. The shipped salsa-mel-rhythm-20218-avg is an average of two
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
  # The trained sets are exported under target/ (ignored by git) for comparison.
  "$py" -m duodance_train.cli export "$checkpoint" --out "../../target/models/${name}" --name "$name"
  rm -f "../checkpoints/${name}.loss.png"  # the exported model carries loss.png
  if [[ "$set" == mel+rhythm ]]; then
    # The previous default: the teacher fine-tuned on the dataset that pairs every music tempo
    # (60–200 bpm), sampled at guidance 6 at every step (chosen on the held-out protocol:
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
      --name salsa-mel-rhythm-tempo --guidance 6 --steps 50
    rm -f ../checkpoints/salsa-mel-rhythm-tempo.loss.png
    # The default: its student at that schedule, one row per window and step. A student refuses a
    # teacher that changed since, so each resumed fine-tune gets a new one; its full state stays
    # under target/ and the repository keeps the slim weights.
    full=../../target/checkpoints/salsa-mel-rhythm-tempo-distilled.full.pt
    student=../checkpoints/salsa-mel-rhythm-tempo-distilled.pt
    mkdir -p ../../target/checkpoints
    OMP_NUM_THREADS=2 "$py" -m duodance_train.cli distill --teacher "$tempo" --guidance 6 --steps 50 --lr 1e-4 \
      --checkpoint "$full" --minutes "${DISTILL_MINUTES:-40}" --threads 2
    "$py" -m duodance_train.cli slim "$full" --out "$student"
    "$py" -m duodance_train.cli export "$student" --out ../../server/models/salsa-mel-rhythm-tempo-distilled \
      --name salsa-mel-rhythm-tempo-distilled --guidance 1 --steps 50 --default
  fi
done
