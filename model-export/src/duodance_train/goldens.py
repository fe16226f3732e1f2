"""Golden fixtures for the Rust sampler's parity tests, in one command:

    python -m duodance_train.cli goldens            # → tests/fixtures/models/tiny-test, tests/fixtures/golden

The model is the `tiny` preset, either randomly initialised (the default: a sampler-parity fixture,
not a dance model) or briefly trained (`--train-minutes`). Each case fixes the audio features and
every noise tensor, runs the reference sampler (sampler.py, onnxruntime) and stores its output.
tests/fixtures/golden/README.md documents the layout.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch

from .constants import DIMS_PER_DANCER, HOP_LENGTH, PAIR_DIMS, SAMPLE_RATE, WINDOW_FRAMES, feature_dims, frame_count
from .diffusion import cosine_alphas_cumprod
from .export import TrainingCard, export_model_dir
from .presets import get_preset
from .sampler import (Constraints, Denoiser, EarlyGuidance, ModelDir, audio_windows, canonical_transform, sample_song,
                      window_count)
from .train import SKELETON_JSON, array_checksum, new_state, synthetic_pairs, train

FEATURE_SET = "mel"  # the tiny test model's features: the first set the Rust audio crate serves
SEED = 20261212


@dataclass(frozen=True)
class Case:
    seconds: float  # song length; frames F = 1 + floor(round(seconds · 15360) / 512)
    steps: int  # DDIM steps
    guidance: float
    eta: float
    constraint: str | None = None  # None, "prefix" (first PREFIX_FRAMES frames) or "reactive" (the lead)
    early_guidance: EarlyGuidance | None = None  # the weight of the steps with t ≥ its min_t


PREFIX_FRAMES = 40
# Noise is stored as int8 q with noise = q / NOISE_SCALE exactly (a grid of 1/32 over ±3.97, so
# f32 holds it without rounding): Gaussian noise does not compress, and int8 is 4× smaller than f32.
NOISE_SCALE = 32
SONG_WINDOWS_STORED = 3  # window_x0 of the song's first 3 windows: the first two stitching seams
CASES = {
    "single_window": Case(4.9, 10, 2.0, 0.0),  # F = 148 < 150: one window, tail padding exercised
    "single_window_eta": Case(4.9, 2, 1.5, 0.5),  # eta > 0: per-step noise from the fixture
    "song_20s": Case(20.0, 10, 2.0, 0.0),  # F = 601, K = 8 windows: stitching and cross-fade
    "prefix": Case(4.9, 5, 2.0, 0.0, "prefix"),  # continue a given motion
    "reactive": Case(5.0, 5, 2.0, 0.0, "reactive"),  # F = 151, K = 2: a follow for a given lead
    # the first 4 of 10 steps (t = 999…699) at guidance 4, the rest at 2; last, so that the cases
    # above draw the same noise as before it existed
    "early_guidance": Case(4.9, 10, 2.0, 0.0, early_guidance=EarlyGuidance(699, 4.0)),
}


def build_tiny_model(model_dir: Path, train_minutes: float) -> None:
    """Exports the tiny preset (random init, or trained on the synthetic stand-in) to model_dir."""
    preset = get_preset("tiny")
    pairs = synthetic_pairs(takes=4, frames=900, audio_dims=feature_dims(FEATURE_SET), seed=SEED)
    state = new_state(preset, FEATURE_SET, pairs, "synthetic stand-in (train.synthetic_pairs)", array_checksum(pairs), seed=SEED)
    if train_minutes > 0:
        state = train(state, pairs, minutes=train_minutes, threads=1)
    kind = f"trained {state.step} steps on synthetic data" if state.step else "random init"
    weights, weights_name = state.exported_weights()
    export_model_dir(
        weights, model_dir, name="tiny-test", version=f"tiny-test-{'trained' if state.step else 'random-init'}-2",  # -2: two graphs (audio context + step)
        description=f"Test fixture: the tiny preset, {kind}. Not a dance model: it exists so the Rust "
        "sampler, server and HTTP tests have a real ONNX graph and manifest to run.",
        preset=preset, feature_set=FEATURE_SET, normalizer=state.normalizer,
        alphas_cumprod=cosine_alphas_cumprod(preset.train_steps),
        card=TrainingCard(state.step, state.minutes, state.dataset, state.dataset_sha256,
                          notes="The normaliser comes from synthetic stand-in motion; skeleton.json is the data pipeline's.",
                          weights=weights_name),
        skeleton=json.loads(SKELETON_JSON.read_text()),
    )


def _quantised_noise(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    """N(0, 1) rounded to the 1/NOISE_SCALE grid, as int8 (clipped at ±127, beyond 3.97σ)."""
    return np.clip(np.rint(rng.standard_normal(shape) * NOISE_SCALE), -127, 127).astype(np.int8)


def _save(directory: Path, name: str, array: np.ndarray) -> dict:
    array = np.ascontiguousarray(array, dtype=np.float32 if array.dtype.kind == "f" else array.dtype)
    np.save(directory / f"{name}.npy", array)
    return {"file": f"{name}.npy", "dtype": str(array.dtype), "shape": list(array.shape)}


def _constraint_motion(frames: int) -> np.ndarray:
    """A plausible world pair motion (F, 524) for the constraint cases: synthetic, canonical at 0."""
    take = synthetic_pairs(takes=1, frames=frames, audio_dims=2, seed=SEED + 1)[0].motion
    return canonical_transform(take[0]).apply(take)


def write_case(model: ModelDir, out_dir: Path, name: str, case: Case, rng) -> dict:
    samples = round(case.seconds * SAMPLE_RATE)
    frames = frame_count(samples)
    k_windows = window_count(frames)
    norm = model.normalizer
    features = (norm.audio_mean + norm.audio_std * rng.standard_normal((frames, len(norm.audio_mean)))).astype(np.float32)
    noise_q = _quantised_noise(rng, (k_windows, WINDOW_FRAMES, PAIR_DIMS))
    step_noise_q = _quantised_noise(rng, (case.steps, k_windows, WINDOW_FRAMES, PAIR_DIMS)) if case.eta > 0 else None
    noise = noise_q.astype(np.float32) / NOISE_SCALE
    step_noise = step_noise_q.astype(np.float32) / NOISE_SCALE if step_noise_q is not None else None
    constraints = Constraints()
    if case.constraint == "prefix":
        constraints.prefix = _constraint_motion(PREFIX_FRAMES)
    elif case.constraint == "reactive":
        constraints.lead = _constraint_motion(frames)[:, :DIMS_PER_DANCER]

    def run(denoiser):
        return sample_song(denoiser, features, norm, model.alphas_cumprod, steps=case.steps, guidance=case.guidance,
                           eta=case.eta, noise=noise, step_noise=step_noise, constraints=constraints,
                           early_guidance=case.early_guidance)

    result = run(model.denoiser)
    case_dir = out_dir / name
    case_dir.mkdir(parents=True, exist_ok=True)
    files = {"audio_features": _save(case_dir, "audio_features", features), "noise": _save(case_dir, "noise_i8", noise_q)}
    if k_windows == 1:  # small: lets the Rust side check normalisation and padding on its own
        audio_norm = audio_windows(((features - norm.audio_mean) / norm.audio_std).astype(np.float32))
        files["audio_windows"] = _save(case_dir, "audio_windows", audio_norm)
    if k_windows > SONG_WINDOWS_STORED:  # per-window results to localise a stitching mismatch
        files["window_x0_first"] = _save(case_dir, "window_x0_first", result.window_x0[:SONG_WINDOWS_STORED])
    if step_noise is not None:
        files["step_noise"] = _save(case_dir, "step_noise_i8", step_noise_q)
    if constraints.prefix is not None:
        files["prefix"] = _save(case_dir, "prefix", constraints.prefix)
    if constraints.lead is not None:
        files["lead"] = _save(case_dir, "lead", constraints.lead)
    files["motion"] = _save(case_dir, "motion", result.motion)
    entry = {
        "dir": name, "song_seconds": case.seconds, "samples": samples, "frames": frames, "windows": k_windows,
        "steps": case.steps, "guidance": case.guidance, "eta": case.eta, "constraint": case.constraint, "files": files,
        "sensitivity": _sensitivity(model, run, result.motion),
    }
    if case.early_guidance is not None:
        entry["early_guidance"] = asdict(case.early_guidance)  # the manifest's shape (docs/contracts.md §4)
    return entry


def _sensitivity(model: ModelDir, run, motion) -> float:
    """Relative change of the output when every denoiser output is perturbed by 1e-6 relative
    noise: how much float32 rounding differences in another implementation can grow through this
    case (it should stay far below the 1e-3 parity tolerance)."""
    rng = np.random.default_rng(1)

    def perturbed(x_t, timestep, context):
        out = model.denoiser.denoise(x_t, timestep, context)
        return out * (1 + 1e-6 * rng.standard_normal(out.shape)).astype(np.float32)

    other = run(Denoiser(model.denoiser.encode_audio, perturbed)).motion
    return float(np.abs(other - motion).max() / np.abs(motion).max())


def write_goldens(model_dir: Path, golden_dir: Path, train_minutes: float = 0.0) -> dict:
    torch.set_num_threads(1)
    build_tiny_model(model_dir, train_minutes)
    model = ModelDir.open(model_dir, threads=1)
    golden_dir.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(SEED)
    index = {
        "model": str(Path("..") / "models" / model_dir.name),
        "model_version": model.manifest["version"],
        "feature_set": FEATURE_SET,
        "sample_rate": SAMPLE_RATE, "hop_length": HOP_LENGTH,
        "relative_error": "max |rust − python| / max |python| over the array",
        "noise_scale": NOISE_SCALE,
        "cases": {name: write_case(model, golden_dir, name, case, rng) for name, case in CASES.items()},
    }
    (golden_dir / "index.json").write_text(json.dumps(index, indent=1) + "\n")
    return index
