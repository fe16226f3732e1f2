"""GFLOP per 150-frame row of a checkpoint's two graphs, as torch's FlopCounterMode counts them
(matmuls and attention; element-wise ops are not counted), and per generated song second at a given
number of DDIM steps with guidance (two rows per window-step). The figures of the floor in
benchmarks/inference.md.

    cd model-export && PYTHONPATH=src .venv/bin/python tools/count_flops.py checkpoints/salsa-mel-rhythm.pt --steps 30 50
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch
from torch.utils.flop_counter import FlopCounterMode

from duodance_train.constants import FPS, OVERLAP_FRAMES, PAIR_DIMS, WINDOW_FRAMES
from duodance_train.train import TrainState


def gflop(fn) -> float:
    with torch.no_grad(), FlopCounterMode(display=False) as counter:
        fn()
    return counter.get_total_flops() / 1e9


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("checkpoint", type=Path)
    parser.add_argument("--steps", type=int, nargs="+", default=[30])
    args = parser.parse_args()
    model = TrainState.load(args.checkpoint).model.eval()
    audio, mask = torch.zeros(1, WINDOW_FRAMES, model.audio_dims), torch.ones(1)
    x_t, timestep = torch.zeros(1, WINDOW_FRAMES, PAIR_DIMS), torch.full((1,), 500)
    context = model.encode_audio(audio, mask)
    per_row = {"audio context": gflop(lambda: model.encode_audio(audio, mask)),
               "step": gflop(lambda: model.denoise(x_t, timestep, *context)),
               "single graph": gflop(lambda: model(x_t, timestep, audio, mask))}
    print("| graph | GFLOP per row |\n|---|---|")
    for name, value in per_row.items():
        print(f"| {name} | {value:.3f} |")
    windows_per_second = FPS / OVERLAP_FRAMES  # a long song: one new window per 2.5 s
    print("\n| DDIM steps | GFLOP per song second (2 rows per window-step + the context once) |\n|---|---|")
    for steps in args.steps:
        total = windows_per_second * (2 * steps * per_row["step"] + per_row["audio context"])
        print(f"| {steps} | {total:.1f} |")


if __name__ == "__main__":
    main()
