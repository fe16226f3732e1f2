"""Diffusion schedule and the DDIM update, written once for training, export and the reference
sampler (docs/contracts.md §5). Arrays are float64 numpy unless noted; the manifest stores
`alphas_cumprod` so the server never recomputes the schedule."""

from __future__ import annotations

import math

import numpy as np
import torch


def cosine_alphas_cumprod(train_steps: int = 1000, offset: float = 0.008, max_beta: float = 0.999) -> np.ndarray:
    """ᾱ_t for t = 0…train_steps−1 of the cosine schedule (Nichol & Dhariwal 2021, as EDGE/InterGen):
    ᾱ(s) = cos²((s/T + offset)/(1 + offset) · π/2), β_t = min(1 − ᾱ((t+1)/T)/ᾱ(t/T), max_beta),
    ᾱ_t = Π_{i≤t} (1 − β_i). Returns (train_steps,) float64, strictly decreasing in (0, 1)."""

    def alpha_bar(s: float) -> float:
        return math.cos((s + offset) / (1 + offset) * math.pi / 2) ** 2

    betas = np.array(
        [min(1 - alpha_bar((t + 1) / train_steps) / alpha_bar(t / train_steps), max_beta) for t in range(train_steps)]
    )
    return np.cumprod(1.0 - betas)


def q_sample(x0: torch.Tensor, timestep: torch.Tensor, noise: torch.Tensor, alphas_cumprod: torch.Tensor) -> torch.Tensor:
    """Forward process: x_t = √ᾱ_t·x0 + √(1−ᾱ_t)·ε. x0, noise: (B, T, D); timestep: (B,) i64;
    alphas_cumprod: (train_steps,) f32 tensor."""
    a = alphas_cumprod[timestep][:, None, None]
    return a.sqrt() * x0 + (1 - a).sqrt() * noise


def ddim_timesteps(steps: int, train_steps: int = 1000) -> list[int]:
    """t_j = −1 + floor(j · train_steps / steps) for j = 0…steps (integer arithmetic); t_0 = −1.
    The sampler runs j = steps…1 from t_j to t_{j−1}."""
    if not 1 <= steps <= train_steps:
        raise ValueError(f"DDIM steps must be in 1…{train_steps}, got {steps}")
    return [-1 + (j * train_steps) // steps for j in range(steps + 1)]


def alpha_at(alphas_cumprod: np.ndarray, t: int) -> float:
    """ᾱ(t) with the convention ᾱ(−1) = 1 (the clean end of the chain)."""
    return 1.0 if t < 0 else float(alphas_cumprod[t])


def ddim_step(x_t: np.ndarray, x0: np.ndarray, a_t: float, a_next: float, eta: float, z: np.ndarray | None) -> np.ndarray:
    """One DDIM update from ᾱ_t to ᾱ_next given the (guided, constrained) x0 prediction, no
    clipping. x_t, x0, z: same shape; z is required when eta > 0 and ignored otherwise.
    At a_next = 1 (t_next = −1) the result is exactly x0. eta in [0, 1] keeps 1−ᾱ_next−σ² ≥ 0."""
    if not 0.0 <= eta <= 1.0:
        raise ValueError(f"eta must be in [0, 1], got {eta}")
    if a_next >= 1.0:
        return x0.copy()
    eps = (x_t - math.sqrt(a_t) * x0) / math.sqrt(1 - a_t)
    sigma = eta * math.sqrt((1 - a_t / a_next) * (1 - a_next) / (1 - a_t))
    x_next = math.sqrt(a_next) * x0 + math.sqrt(1 - a_next - sigma**2) * eps
    if sigma > 0:
        if z is None:
            raise ValueError("eta > 0 needs per-step noise z")
        x_next = x_next + sigma * z
    return x_next
