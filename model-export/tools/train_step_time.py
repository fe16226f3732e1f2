"""Seconds per training step (forward, losses, backward, AdamW) of the default preset at other
widths, fp32 against bf16 autocast, on random inputs of the real shapes (batch 16, 150 frames,
524 motion values, 88-d mel+rhythm audio): what a wider model would cost to train on this CPU.

    cd model-export/src && PYTHONPATH=. OMP_NUM_THREADS=1 ../.venv/bin/python ../tools/train_step_time.py THREADS 128,192,256

Heads grow with the width (head width 32). Median of steps 3–6 of each configuration.
"""

import dataclasses
import statistics
import sys
import time

import torch

from duodance_train.constants import PAIR_DIMS, WINDOW_FRAMES, feature_dims
from duodance_train.diffusion import cosine_alphas_cumprod, q_sample
from duodance_train.losses import diffusion_losses
from duodance_train.model import DuetDenoiser, parameter_count
from duodance_train.presets import get_preset


def step_seconds(latent: int, bf16: bool, audio_dims: int) -> tuple[float, int]:
    preset = dataclasses.replace(get_preset("default"), latent=latent, heads=latent // 32, bf16=bf16)
    model = DuetDenoiser(preset, audio_dims)
    optimizer = torch.optim.AdamW(model.parameters(), lr=preset.lr)
    alphas = torch.tensor(cosine_alphas_cumprod(preset.train_steps), dtype=torch.float32)
    x0 = torch.randn(preset.batch, WINDOW_FRAMES, PAIR_DIMS)
    audio, mask = torch.randn(preset.batch, WINDOW_FRAMES, audio_dims), torch.ones(preset.batch)
    mean, std = torch.zeros(PAIR_DIMS), torch.ones(PAIR_DIMS)
    times = []
    for _ in range(6):
        started = time.perf_counter()
        timestep = torch.randint(0, preset.train_steps, (preset.batch,))
        x_t = q_sample(x0, timestep, torch.randn_like(x0), alphas)
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            pred = model(x_t, timestep, audio, mask)
        terms = diffusion_losses(pred, x0, timestep, mean, std, preset.losses, preset.geometric_max_t,
                                 preset.joint_affinity_max_t)
        optimizer.zero_grad(set_to_none=True)
        terms["total"].backward()
        optimizer.step()
        times.append(time.perf_counter() - started)
    return statistics.median(times[2:]), parameter_count(model)


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    torch.set_num_threads(int(sys.argv[1]))
    print("| latent | heads | parameters | fp32 s/step | bf16 autocast s/step |")
    print("|---|---|---|---|---|")
    for latent in map(int, sys.argv[2].split(",")):
        fp32, params = step_seconds(latent, False, feature_dims("mel+rhythm"))
        bf16, _ = step_seconds(latent, True, feature_dims("mel+rhythm"))
        print(f"| {latent} | {latent // 32} | {params / 1e6:.2f} M | {fp32:.2f} | {bf16:.2f} |", flush=True)
