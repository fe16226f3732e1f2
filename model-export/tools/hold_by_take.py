"""Hand-contact frequency of the real motion, per split and per take, on the evaluation's 5-s clips
(benchmarks/inference.md, "How often the real couples hold hands"): the band the evaluation judges
the hold by comes from the test takes; this says what the training takes teach.

    cd model-export/src
    PYTHONPATH=. ../.venv/bin/python ../tools/hold_by_take.py [DATASET.npz]
"""

import sys
from pathlib import Path

import numpy as np

from duodance_train import metrics
from duodance_train.dataset import DEFAULT_OUT, load_dataset
from duodance_train.evaluation_songs import real_test_clips, training_clips


def main() -> None:
    path = Path(sys.argv[1]) if len(sys.argv) > 1 else DEFAULT_OUT / "duodance-salsa-v1.npz"
    dataset = load_dataset(path)
    print("| split | take | clips | hand contact % |")
    print("|---|---|---|---|")
    splits = {"train": training_clips(dataset, max_clips=sys.maxsize), "test": real_test_clips(dataset)}
    for split, clips in splits.items():
        per_take: dict[str, list[float]] = {}
        for clip in clips:
            per_take.setdefault(clip.performance, []).append(metrics.hand_contact_percent(clip.couple))
        for take, values in sorted(per_take.items()):
            print(f"| {split} | {take} | {len(values)} | {np.mean(values):.1f} |")
        every_clip = [v for values in per_take.values() for v in values]
        print(f"| **{split}** | all | {len(every_clip)} | **{np.mean(every_clip):.1f}** |")

if __name__ == "__main__":
    main()
