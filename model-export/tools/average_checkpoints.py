"""Averages two training runs that branched from one checkpoint: a checkpoint whose weights and
EMA are `a·A + (1 − a)·B` (tensor by tensor), for runs that differ in a loss weight
(benchmarks/inference.md, "The joint-affinity weight sets the hold"). Runs a few thousand steps
apart from a shared start lie in one basin, so the average is a model between the two, not a
broken one; the evaluation says whether it is.

    cd model-export/src && PYTHONPATH=. ../.venv/bin/python ../tools/average_checkpoints.py A.pt B.pt WEIGHT_OF_A OUT.pt

OUT keeps A's preset (loss weights included), optimizer moments, step and loss history, so a
resume from it continues as A would; its `minutes` is the compute of both runs (A's, plus what B
trained after their last shared log point), and its `weights_note` names the average in the
exported manifest until the next training step.
"""

import sys
from pathlib import Path

from duodance_train.train import TrainState, average_states


def main(path_a: Path, path_b: Path, weight_of_a: float, out: Path) -> None:
    a, b = TrainState.load(path_a), TrainState.load(path_b)
    note = (f"{weight_of_a:g}·EMA of {path_a.stem} (step {a.step}) + {1 - weight_of_a:g}·EMA of "
            f"{path_b.stem} (step {b.step}), tools/average_checkpoints.py")
    average_states(a, b, weight_of_a, note).save(out)
    print(f"{out}: {note}; {a.minutes:.1f} min of training in all")


if __name__ == "__main__":
    if len(sys.argv) != 5:
        sys.exit(__doc__)
    main(Path(sys.argv[1]), Path(sys.argv[2]), float(sys.argv[3]), Path(sys.argv[4]))
