#!/usr/bin/env bash
# Trains and exports the shipped models (issue 7 item 2): the default preset on `mel+rhythm`
# (candidate default), `mel` and `baseline` (the thesis' comparison), each for MINUTES of wall time,
# resuming if a checkpoint exists. Needs the dataset built *with* audio features:
#   (cd model-export && .venv/bin/python -m duodance_train.dataset build)
# Usage (from the repository root): model-export/configs/train-shipped-models.sh [MINUTES] [SETS...]
# Checkpoints go under model-export/data/build/checkpoints/ (git-ignored); models to server/models/.
set -euo pipefail
minutes="${1:-120}"
shift || true
if (($#)); then sets=("$@"); else sets=(mel+rhythm mel baseline); fi
cd "$(dirname "$0")/../src"
py=../.venv/bin/python
for set in "${sets[@]}"; do
  name="salsa-${set/+/-}"
  checkpoint="../data/build/checkpoints/${name}.pt"
  if [[ -f "$checkpoint" ]]; then
    OMP_NUM_THREADS=2 "$py" -m duodance_train.cli train --resume "$checkpoint" --minutes "$minutes"
  else
    OMP_NUM_THREADS=2 "$py" -m duodance_train.cli train --preset default --features "$set" --minutes "$minutes" \
      --checkpoint "$checkpoint"
  fi
  "$py" -m duodance_train.cli export "$checkpoint" --out "../../server/models/${name}" --name "$name"
done
