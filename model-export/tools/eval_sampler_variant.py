"""Evaluate with other DDIM timestep spacings than the sampler's uniform one (an experiment, not a
product setting): benchmarks/inference.md, "30 against 50 DDIM steps … where the steps go".

    cd model-export/src && PYTHONPATH=. OMP_NUM_THREADS=1 ../.venv/bin/python ../tools/eval_timesteps.py \
        SPACING ../../server/models/salsa-mel-rhythm --threads 1 --steps 30 [evaluate's other flags]

SPACING: `power:P` (t_j = round(T·(j/n)^P) − 1; P < 1 is denser at high noise), `cosine`
(t_j = round(T·(1 − cos(π j/n))/2) − 1) or `smoothstep` (t_j = −1 + ⌊T·(3j²n − 2j³)/n³⌋); each
made strictly increasing from t_0 = −1. It replaces `sampler.ddim_timesteps` for this process and
hands the remaining arguments to `duodance_train.evaluate`.
"""

import math
import sys

import duodance_train.sampler as sampler
from duodance_train.evaluate import main


def spaced_timesteps(spacing: str):
    def position(j: int, n: int, train_steps: int) -> int:
        if spacing.startswith("power:"):
            return int(round(train_steps * (j / n) ** float(spacing.split(":", 1)[1]))) - 1
        if spacing == "cosine":
            return int(round(train_steps * (1 - math.cos(math.pi * j / n)) / 2)) - 1
        if spacing == "smoothstep":
            return -1 + (train_steps * (3 * j * j * n - 2 * j ** 3)) // n ** 3
        sys.exit(f"unknown spacing {spacing!r} (power:P, cosine, smoothstep)")

    def timesteps(steps: int, train_steps: int = 1000) -> list[int]:
        times = [-1] + [position(j, steps, train_steps) for j in range(1, steps + 1)]
        for k in range(1, len(times)):
            times[k] = max(times[k], times[k - 1] + 1)
        return times

    return timesteps


if __name__ == "__main__":
    sampler.ddim_timesteps = spaced_timesteps(sys.argv[1])
    print("timesteps", sampler.ddim_timesteps(30))
    sys.exit(main(sys.argv[2:]))
