"""Evaluate with a sampler variant the product does not ship (an experiment, not a product
setting): other DDIM timestep spacings, or DPM-Solver++(2M) in place of the DDIM update.
benchmarks/inference.md, "30 against 50 DDIM steps … where the steps go".

    cd model-export/src && PYTHONPATH=. OMP_NUM_THREADS=1 ../.venv/bin/python ../tools/eval_sampler_variant.py \
        VARIANT ../../server/models/salsa-mel-rhythm --threads 1 --steps 30 [evaluate's other flags]

VARIANT:
- `power:P`: t_j = round(T·(j/n)^P) − 1 (P < 1 is denser at high noise);
- `cosine`: t_j = round(T·(1 − cos(π j/n))/2) − 1;
- `smoothstep`: t_j = −1 + ⌊T·(3j²n − 2j³)/n³⌋;
  each made strictly increasing from t_0 = −1; they replace `sampler.ddim_timesteps`;
- `dpm++2m`: the uniform timesteps with DPM-Solver++(2M) (Lu et al. 2022, the multistep
  second-order solver in x0 form) in place of the eta = 0 DDIM update: with λ = log(√ᾱ/√(1−ᾱ)),
  h = λ_next − λ_t and r = h_previous / h,
  x_next = (σ_next/σ_t)·x_t − √ᾱ_next·(e^(−h) − 1)·((1 + 1/(2r))·x0 − x0_previous/(2r)),
  first order (DDIM) at the first step and x0 itself at the last. x0 is the guided, constrained
  prediction, as the DDIM update gets it. It replaces `sampler.ddim_step`;
- `guidance-above:T:G` / `guidance-below:T:G`: the uniform DDIM steps, with guidance weight G
  instead of the row's at the steps whose t ≥ T (or < T); rows without music (guidance 0) keep 0.
  A manifest's own `sampler.early_guidance` is switched off for it (`guidance-above` is that
  schedule, measured before it was a product setting).
  It rescales the conditional rows of `sampler._denoise_chunked`'s output so that the sampler's
  `w·x0_c + (1 − w)·x0_u` becomes `x0_u + G·(x0_c − x0_u)` there (at w = 1 the sampler runs no
  unconditional rows, so nothing changes).
The remaining arguments go to `duodance_train.evaluate`.
"""

import math
import sys

import duodance_train.evaluate as evaluate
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
        sys.exit(f"unknown variant {spacing!r} (power:P, cosine, smoothstep, dpm++2m)")

    def timesteps(steps: int, train_steps: int = 1000) -> list[int]:
        times = [-1] + [position(j, steps, train_steps) for j in range(1, steps + 1)]
        for k in range(1, len(times)):
            times[k] = max(times[k], times[k - 1] + 1)
        return times

    return timesteps


def dpm_solver_2m_step():
    """A stand-in for `ddim_step` (same signature) that keeps the previous step's x0 and h; one
    song's chain ends at ᾱ_next = 1, which clears them for the next song."""
    previous: dict = {}

    def step(x_t, x0, a_t, a_next, eta, z):
        if eta != 0:
            sys.exit("dpm++2m is deterministic: eta must be 0")
        if a_next >= 1.0:
            previous.clear()
            return x0.copy()
        h = 0.5 * math.log(a_next / (1 - a_next)) - 0.5 * math.log(a_t / (1 - a_t))
        if previous:
            r = previous["h"] / h
            direction = (1 + 1 / (2 * r)) * x0 - previous["x0"] / (2 * r)
        else:
            direction = x0
        previous.update(x0=x0, h=h)
        return math.sqrt((1 - a_next) / (1 - a_t)) * x_t - math.sqrt(a_next) * math.expm1(-h) * direction

    return step


def install_guidance_interval(variant: str) -> None:
    """Patches the sampler for `guidance-above:T:G` or `guidance-below:T:G` (module docstring)."""
    side, threshold, weight = variant.split(":")
    threshold, weight = int(threshold), float(weight)
    row_guidance = {}
    sample_song, denoise_chunked = evaluate.sample_song, sampler._denoise_chunked

    def sample_song_recording_guidance(*args, guidance, **kwargs):
        row_guidance["w"] = guidance
        kwargs["early_guidance"] = None  # this variant replaces a manifest's own schedule
        return sample_song(*args, guidance=guidance, **kwargs)

    def denoise_with_interval(denoiser, x, timestep, halves, max_batch):
        pred = denoise_chunked(denoiser, x, timestep, halves, max_batch)
        t, w = int(timestep[0]), row_guidance["w"]
        inside = t >= threshold if side == "guidance-above" else t < threshold
        if inside and len(halves) == 2:
            k = len(x) // 2
            pred = pred.copy()
            pred[:k] = pred[k:] + (weight / w) * (pred[:k] - pred[k:])
        return pred

    evaluate.sample_song = sample_song_recording_guidance
    sampler._denoise_chunked = denoise_with_interval


if __name__ == "__main__":
    variant = sys.argv[1]
    if variant == "dpm++2m":
        sampler.ddim_step = dpm_solver_2m_step()
    elif variant.startswith(("guidance-above:", "guidance-below:")):
        install_guidance_interval(variant)
    else:
        sampler.ddim_timesteps = spaced_timesteps(variant)
        print("timesteps", sampler.ddim_timesteps(30))
    sys.exit(main(sys.argv[2:]))
