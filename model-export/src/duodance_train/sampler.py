"""Reference sampler: exactly docs/contracts.md §5, the definition the Rust sampler is tested against.

DDIM with classifier-free guidance by batching (a half of weight 0 is not run), all K windows of a song denoised together, the
music's context (the model's audio-context graph) computed once per request, not per step; the first
half of every window k ≥ 1 is replaced at every step by the previous window's second half expressed
in window k's canonical frame (EDGE-style stitching); the final windows are assembled into one world
motion with a linear cross-fade of each overlap. Noise is injected by the caller, so the golden
fixtures can fix it.

Coordinates: every window lives in its own canonical frame (§3: the lead's pelvis at the origin of
the window's frame 0, facing +Z); window 0's frame is the world. The DDIM state and the network work
on normalised values; constraints and geometry work on denormalised metres, in float64.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from .constants import DIMS_PER_DANCER, N_JOINTS, OVERLAP_FRAMES, PAIR_DIMS, POS, VEL, WINDOW_FRAMES
from .diffusion import alpha_at, ddim_step, ddim_timesteps
from .representation import Rigid, canonical_transform

# One array per context tensor of the model (docs/contracts.md §4: audio_in, audio_kv), batch first.
Context = tuple[np.ndarray, ...]


@dataclass(frozen=True)
class Denoiser:
    """A model's two halves (docs/contracts.md §4). encode_audio: audio (N, 150, A) f32, audio_mask
    (N,) f32 → context, run once per window (and once for the null audio); denoise: x_t (N, 150,
    524) f32, timestep (N,) i64, context of the same N rows → x0 (N, 150, 524), run per step."""

    encode_audio: Callable[[np.ndarray, np.ndarray], Context]
    denoise: Callable[[np.ndarray, np.ndarray, Context], np.ndarray]


class SamplerError(ValueError):
    """Bad sampler input (shapes, parameters, constraints); the message names the offending value."""


# ----------------------------------------------------------------------------------------------
# Windows (their rigid transforms about Y, §3: representation.Rigid and canonical_transform)


def window_count(frames: int) -> int:
    """K = 1 if F ≤ 150 else 1 + ceil((F − 150) / 75)."""
    if frames < 1:
        raise SamplerError(f"a song needs at least one frame, got {frames}")
    return 1 if frames <= WINDOW_FRAMES else 1 + -(-(frames - WINDOW_FRAMES) // OVERLAP_FRAMES)


def audio_windows(audio_norm: np.ndarray) -> np.ndarray:
    """audio_norm: (F, A) normalised features → (K, 150, A), window k = frames [75k, 75k + 150),
    zero-padded beyond F (after normalisation)."""
    frames, dims = audio_norm.shape
    k_windows = window_count(frames)
    padded = np.zeros((OVERLAP_FRAMES * (k_windows - 1) + WINDOW_FRAMES, dims), dtype=np.float32)
    padded[:frames] = audio_norm
    return np.stack([padded[OVERLAP_FRAMES * k : OVERLAP_FRAMES * k + WINDOW_FRAMES] for k in range(k_windows)])


@dataclass
class Constraints:
    """User constraints (§5.1), in world coordinates (window 0's frame).

    prefix: (P, 524), P ≤ 150: the song's first P frames are fixed (continue a motion).
    lead: (F', 262): the lead on song frames 0…F'−1 is fixed (reactive mode: generate a follow).
    """

    prefix: np.ndarray | None = None
    lead: np.ndarray | None = None


def lead_window_transforms(lead: np.ndarray, k_windows: int) -> list[Rigid]:
    """World → window-k transforms implied by a fixed lead: since C_k depends only on the lead,
    W_k = W_{k−1} · C_k⁻¹ with C_k taken from the (known) lead at window k−1's frame 75."""
    to_window = [Rigid.identity()]
    for k in range(1, k_windows):
        frame = OVERLAP_FRAMES * k
        if frame >= len(lead):
            break
        lead_in_prev = to_window[-1].apply(lead[frame])
        to_window.append(to_window[-1].then(canonical_transform(lead_in_prev)))
    return to_window


def _apply_user_constraints(x0: np.ndarray, k: int, constraints: Constraints, lead_to_window: list[Rigid]) -> None:
    """x0: (K, 150, 524) denormalised, modified in place for window k."""
    if constraints.prefix is not None and k == 0:
        x0[0, : len(constraints.prefix)] = constraints.prefix
    if constraints.lead is not None and k < len(lead_to_window):
        lead = constraints.lead[OVERLAP_FRAMES * k : OVERLAP_FRAMES * k + WINDOW_FRAMES]
        x0[k, : len(lead), :DIMS_PER_DANCER] = lead_to_window[k].apply(lead)


def apply_constraints(world: np.ndarray, constraints: Constraints, lead_to_window: list[Rigid], stitch: bool) -> None:
    """§5 constraints on the guided x0, in place. world: (K, 150, 524) denormalised, each window in
    its own frame. In window order: the user constraints of window k, then (if stitch, k ≥ 1) its
    first half := the already-constrained window k−1's second half, moved into window k's frame."""
    for k in range(len(world)):
        _apply_user_constraints(world, k, constraints, lead_to_window)
        if stitch and k >= 1:
            to_k = canonical_transform(world[k - 1, OVERLAP_FRAMES])
            world[k, :OVERLAP_FRAMES] = to_k.apply(world[k - 1, OVERLAP_FRAMES:])


def _check_constraints(constraints: Constraints) -> None:
    if constraints.prefix is not None:
        prefix = constraints.prefix
        if prefix.ndim != 2 or prefix.shape[1] != PAIR_DIMS or not 1 <= len(prefix) <= WINDOW_FRAMES:
            raise SamplerError(f"prefix must be (1…{WINDOW_FRAMES}, {PAIR_DIMS}), got {prefix.shape}")
    if constraints.lead is not None:
        if constraints.lead.ndim != 2 or constraints.lead.shape[1] != DIMS_PER_DANCER:
            raise SamplerError(f"lead must be (frames, {DIMS_PER_DANCER}), got {constraints.lead.shape}")


# ----------------------------------------------------------------------------------------------
# The sampler


@dataclass
class Normalizer:
    """x_norm = (x − mean) / std. motion_*: (524,), audio_*: (A,)."""

    motion_mean: np.ndarray
    motion_std: np.ndarray
    audio_mean: np.ndarray
    audio_std: np.ndarray

    @staticmethod
    def from_manifest(manifest: dict) -> "Normalizer":
        n = manifest["normalizer"]
        return Normalizer(*(np.asarray(n[key], dtype=np.float64) for key in ("motion_mean", "motion_std", "audio_mean", "audio_std")))


@dataclass(frozen=True)
class EarlyGuidance:
    """A stronger guidance weight for the first, noisiest DDIM steps (manifest
    `sampler.early_guidance`, docs/contracts.md §5): the steps with t ≥ min_t use `weight`, the
    others the request's guidance. Those steps settle how much the couple moves
    (benchmarks/inference.md, "Guidance in the first steps"); later ones refine it."""

    min_t: int
    weight: float

    @staticmethod
    def from_manifest(sampler: dict) -> "EarlyGuidance | None":
        early = sampler.get("early_guidance")
        return None if early is None else EarlyGuidance(int(early["min_t"]), float(early["weight"]))


@dataclass
class SampleResult:
    motion: np.ndarray  # (F, 524) world motion, metres, float64
    window_x0: np.ndarray  # (K, 150, 524) final x0 of each window in its own frame, denormalised
    window_to_world: list[Rigid]  # W_k, k = 0…K−1


def sample_song(
    denoiser: Denoiser,
    audio_features: np.ndarray,
    normalizer: Normalizer,
    alphas_cumprod: np.ndarray,
    *,
    steps: int,
    guidance: float,
    eta: float,
    noise: np.ndarray,
    step_noise: np.ndarray | None = None,
    constraints: Constraints | None = None,
    max_batch: int = 64,
    early_guidance: EarlyGuidance | None = None,
) -> SampleResult:
    """Generates the pair motion for a whole song.

    audio_features: (F, A) raw features as `duodance features` writes them.
    noise: (K, 150, 524) initial x_T (normalised space). step_noise: (steps, K, 150, 524), row i used
    by the i-th executed step (j = steps − i), required when eta > 0. early_guidance: the weight of
    the steps with t ≥ its min_t instead of `guidance` (None: `guidance` at every step).
    """
    constraints = constraints or Constraints()
    _check_constraints(constraints)
    if audio_features.ndim != 2 or audio_features.shape[1] != len(normalizer.audio_mean):
        raise SamplerError(f"audio features must be (frames, {len(normalizer.audio_mean)}), got {audio_features.shape}")
    if not np.isfinite(guidance):
        raise SamplerError(f"guidance must be finite, got {guidance}")
    if early_guidance is not None and not np.isfinite(early_guidance.weight):
        raise SamplerError(f"early guidance must be finite, got {early_guidance.weight}")
    frames = audio_features.shape[0]
    k_windows = window_count(frames)
    if noise.shape != (k_windows, WINDOW_FRAMES, PAIR_DIMS):
        raise SamplerError(f"noise must be {(k_windows, WINDOW_FRAMES, PAIR_DIMS)}, got {noise.shape}")
    if eta > 0 and (step_noise is None or step_noise.shape != (steps,) + noise.shape):
        raise SamplerError(f"eta > 0 needs step_noise of shape {(steps,) + noise.shape}")
    if max_batch < 1:
        raise SamplerError(f"max_batch must be ≥ 1, got {max_batch}")

    audio = audio_windows(((audio_features - normalizer.audio_mean) / normalizer.audio_std).astype(np.float32))
    # The music's context, once per request: every window's, and the null audio's (the same for
    # every window, so one row, encoded from zeros with mask 0).
    conditional = _encode_chunked(denoiser, audio, np.ones(k_windows, np.float32), max_batch)
    null = denoiser.encode_audio(np.zeros_like(audio[:1]), np.zeros(1, np.float32))
    lead_to_window = lead_window_transforms(constraints.lead, k_windows) if constraints.lead is not None else []

    times = ddim_timesteps(steps, len(alphas_cumprod))
    x_t = noise.astype(np.float64)
    for i, j in enumerate(range(steps, 0, -1)):
        t, t_next = times[j], times[j - 1]
        weight = early_guidance.weight if early_guidance is not None and t >= early_guidance.min_t else guidance
        # x0 = g·x0_c + (1 − g)·x0_u; a half whose weight is 0 is not run (g = 1: a guidance-
        # distilled model's conditional rows alone; docs/contracts.md §5).
        halves = [(context, w) for context, w in ((conditional, weight), (null, 1.0 - weight)) if w != 0.0]
        x_rows = np.concatenate([x_t] * len(halves)).astype(np.float32)
        timestep = np.full(len(x_rows), t, dtype=np.int64)
        pred = _denoise_chunked(denoiser, x_rows, timestep, [context for context, _ in halves], max_batch)
        x0 = sum(w * pred[h * k_windows : (h + 1) * k_windows].astype(np.float64) for h, (_, w) in enumerate(halves))

        world = x0 * normalizer.motion_std + normalizer.motion_mean  # denormalised, window frames
        apply_constraints(world, constraints, lead_to_window, stitch=t_next >= 0)
        x0 = (world - normalizer.motion_mean) / normalizer.motion_std

        z = step_noise[i].astype(np.float64) if eta > 0 else None
        x_t = ddim_step(x_t, x0, alpha_at(alphas_cumprod, t), alpha_at(alphas_cumprod, t_next), eta, z)

    window_x0 = x_t * normalizer.motion_std + normalizer.motion_mean
    motion, window_to_world = assemble(window_x0, frames)
    return SampleResult(motion, window_x0, window_to_world)


def _encode_chunked(denoiser: Denoiser, audio: np.ndarray, mask: np.ndarray, max_batch: int) -> Context:
    """Runs the audio-context graph over windows in chunks of at most max_batch rows."""
    chunks = [denoiser.encode_audio(audio[s : s + max_batch], mask[s : s + max_batch]) for s in range(0, len(audio), max_batch)]
    return tuple(np.concatenate(parts) for parts in zip(*chunks))


def _denoise_chunked(denoiser: Denoiser, x, timestep, halves: list[Context], max_batch: int) -> np.ndarray:
    """Runs the denoiser over len(halves) · K rows (half h's K windows are rows hK…hK + K − 1) in
    chunks of at most max_batch rows (memory bound). A half's context has either one row per
    window (the music's) or a single row that every window shares (the null audio's)."""
    k_windows = len(x) // len(halves)

    def context(start: int, stop: int) -> Context:
        parts = []
        for h, half in enumerate(halves):
            lo, hi = max(start, h * k_windows) - h * k_windows, min(stop, (h + 1) * k_windows) - h * k_windows
            if lo < hi:
                parts.append(tuple(c[lo:hi] if len(c) == k_windows else np.repeat(c[:1], hi - lo, axis=0) for c in half))
        return tuple(np.concatenate(tensors) for tensors in zip(*parts))

    return np.concatenate(
        [denoiser.denoise(x[s : s + max_batch], timestep[s : s + max_batch], context(s, min(s + max_batch, len(x))))
         for s in range(0, len(x), max_batch)]
    )


def assemble(window_x0: np.ndarray, frames: int) -> tuple[np.ndarray, list[Rigid]]:
    """Final windows (K, 150, 524), each in its own frame → world motion (F, 524) with each overlap
    cross-faded linearly: song frame 75k + j = (1 − w)·prev + w·cur, w = (j + 1) / 76."""
    k_windows = len(window_x0)
    to_world = [Rigid.identity()]
    for k in range(1, k_windows):
        c_k = canonical_transform(window_x0[k - 1, OVERLAP_FRAMES])
        to_world.append(c_k.inverse().then(to_world[-1]))  # W_k = W_{k−1} · C_k⁻¹
    world = [to_world[k].apply(window_x0[k]) for k in range(k_windows)]

    out = np.zeros((OVERLAP_FRAMES * (k_windows + 1), PAIR_DIMS))
    out[:OVERLAP_FRAMES] = world[0][:OVERLAP_FRAMES]
    w = ((np.arange(OVERLAP_FRAMES) + 1) / (OVERLAP_FRAMES + 1))[:, None]
    for k in range(1, k_windows):
        prev, cur = world[k - 1][OVERLAP_FRAMES:], world[k][:OVERLAP_FRAMES]
        out[OVERLAP_FRAMES * k : OVERLAP_FRAMES * (k + 1)] = (1 - w) * prev + w * cur
    out[OVERLAP_FRAMES * k_windows :] = world[-1][OVERLAP_FRAMES:]
    return out[:frames], to_world


# ----------------------------------------------------------------------------------------------
# Denoisers and model directories


def ort_denoiser(audio_context_graph: Path, denoiser_graph: Path, threads: int = 2) -> Denoiser:
    """The two exported graphs through onnxruntime (CPU), as the server runs them: the context
    graph's outputs are fed to the denoiser graph by name."""
    import onnxruntime as ort

    options = ort.SessionOptions()
    options.intra_op_num_threads = threads
    options.inter_op_num_threads = 1
    context_session, step_session = (ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
                                     for path in (audio_context_graph, denoiser_graph))
    context_names = [o.name for o in context_session.get_outputs()]

    def encode_audio(audio, audio_mask):
        return tuple(context_session.run(context_names, {"audio": audio, "audio_mask": audio_mask}))

    def denoise(x_t, timestep, context):
        return step_session.run(["x0"], {"x_t": x_t, "timestep": timestep, **dict(zip(context_names, context))})[0]

    return Denoiser(encode_audio, denoise)


def torch_denoiser(model) -> Denoiser:
    """A torch DuetDenoiser in eval mode, fp32 (the eager reference), split like the export."""
    import torch

    model.eval()

    def encode_audio(audio, audio_mask):
        with torch.no_grad():
            return tuple(c.numpy() for c in model.encode_audio(torch.from_numpy(audio), torch.from_numpy(audio_mask)))

    def denoise(x_t, timestep, context):
        with torch.no_grad():
            return model.denoise(torch.from_numpy(x_t), torch.from_numpy(timestep), *(torch.from_numpy(c) for c in context)).numpy()

    return Denoiser(encode_audio, denoise)


@dataclass
class ModelDir:
    """A model directory of docs/contracts.md §4 opened for sampling."""

    manifest: dict
    denoiser: Denoiser
    normalizer: Normalizer
    alphas_cumprod: np.ndarray

    @staticmethod
    def open(path: Path, threads: int = 2) -> "ModelDir":
        manifest = json.loads((Path(path) / "manifest.json").read_text())
        graphs = manifest["graphs"]
        return ModelDir(
            manifest,
            ort_denoiser(Path(path) / graphs["audio_context"]["file"], Path(path) / graphs["denoiser"]["file"], threads),
            Normalizer.from_manifest(manifest),
            np.asarray(manifest["diffusion"]["alphas_cumprod"], dtype=np.float64),
        )


def seeded_noise(seed: int, k_windows: int, steps: int, eta: float) -> tuple[np.ndarray, np.ndarray | None]:
    """Initial noise (K, 150, 524) and, for eta > 0, per-step noise (steps, K, 150, 524) from a
    seeded numpy generator (the Python side's production noise; Rust has its own RNG)."""
    rng = np.random.default_rng(seed)
    noise = rng.standard_normal((k_windows, WINDOW_FRAMES, PAIR_DIMS), dtype=np.float32)
    step_noise = rng.standard_normal((steps, k_windows, WINDOW_FRAMES, PAIR_DIMS), dtype=np.float32) if eta > 0 else None
    return noise, step_noise
