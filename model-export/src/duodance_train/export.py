"""Export a trained denoiser as a model directory (docs/contracts.md §4): `denoiser.onnx` (one DDIM
step, dynamic batch), `manifest.json`, `skeleton.json` and `MODEL_CARD.md`. The export checks
onnxruntime against torch before it writes the manifest, so a directory with a manifest passed."""

from __future__ import annotations

import json
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from .constants import (
    CMU_ACKNOWLEDGMENT, DIMS_PER_DANCER, FPS, HOP_LENGTH, N_FFT, OVERLAP_FRAMES, PAIR_DIMS, SAMPLE_RATE,
    WINDOW_FRAMES, feature_dims,
)
from .model import DuetDenoiser, parameter_count
from .presets import Preset
from .sampler import Normalizer, ort_denoiser

ONNX_OPSET = 17
PARITY_TOLERANCE = 1e-4  # max |ORT − torch| on the check batch


class ExportError(RuntimeError):
    """The exported graph disagrees with torch, or the inputs to the export are inconsistent."""


@dataclass
class TrainingCard:
    """What the manifest and model card say about how the weights came to be."""

    steps: int
    train_minutes: float
    dataset: str
    dataset_sha256: str
    notes: str = ""


def export_onnx(model: DuetDenoiser, path: Path) -> None:
    """Writes the per-step graph with inputs x_t, timestep, audio, audio_mask and output x0; the
    batch axis is dynamic, 150 frames and the audio dims are fixed."""
    model.eval()
    batch = 2
    example = (
        torch.zeros(batch, WINDOW_FRAMES, PAIR_DIMS),
        torch.zeros(batch, dtype=torch.int64),
        torch.zeros(batch, WINDOW_FRAMES, model.audio_dims),
        torch.ones(batch),
    )
    dynamic = {"x_t": {0: "batch"}, "timestep": {0: "batch"}, "audio": {0: "batch"}, "audio_mask": {0: "batch"}, "x0": {0: "batch"}}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the TorchScript exporter's deprecation notice
        torch.onnx.export(
            model, example, str(path), input_names=["x_t", "timestep", "audio", "audio_mask"], output_names=["x0"],
            dynamic_axes=dynamic, opset_version=ONNX_OPSET, dynamo=False,
        )


def check_onnx_against_torch(model: DuetDenoiser, onnx_path: Path, batch: int = 3, seed: int = 0) -> float:
    """Max |ORT − torch| over a random batch with mixed timesteps and audio masks; raises
    ExportError above PARITY_TOLERANCE. Uses a batch size other than the export example's."""
    rng = np.random.default_rng(seed)
    x_t = rng.standard_normal((batch, WINDOW_FRAMES, PAIR_DIMS), dtype=np.float32)
    timestep = rng.integers(0, 1000, batch).astype(np.int64)
    audio = rng.standard_normal((batch, WINDOW_FRAMES, model.audio_dims), dtype=np.float32)
    audio_mask = (np.arange(batch) % 2 == 0).astype(np.float32)
    model.eval()
    with torch.no_grad():
        expected = model(*(torch.from_numpy(a) for a in (x_t, timestep, audio, audio_mask))).numpy()
    got = ort_denoiser(onnx_path, threads=1)(x_t, timestep, audio, audio_mask)
    error = float(np.abs(got - expected).max())
    if not error < PARITY_TOLERANCE:
        raise ExportError(f"ONNX Runtime differs from torch by {error:.3g} (tolerance {PARITY_TOLERANCE})")
    return error


def build_manifest(
    *, name: str, version: str, description: str, preset: Preset, feature_set: str, normalizer: Normalizer,
    alphas_cumprod: np.ndarray, card: TrainingCard, default: bool = False,
) -> dict:
    """default: mark the model a server serves when a request names none (docs/contracts.md §5);
    needed once a models directory holds more than one."""
    dims = feature_dims(feature_set)
    shapes = {
        "motion_mean": (normalizer.motion_mean, PAIR_DIMS), "motion_std": (normalizer.motion_std, PAIR_DIMS),
        "audio_mean": (normalizer.audio_mean, dims), "audio_std": (normalizer.audio_std, dims),
    }
    for key, (values, size) in shapes.items():
        if np.shape(values) != (size,) or not np.all(np.isfinite(values)):
            raise ExportError(f"normalizer {key} must be {size} finite values, got shape {np.shape(values)}")
    if np.any(normalizer.motion_std <= 0) or np.any(normalizer.audio_std <= 0):
        raise ExportError("normalizer std must be > 0 everywhere")
    manifest = {
        "format_version": 1,
        "name": name,
        "version": version,
        "description": description,
        "features": {"set": feature_set, "dims": dims, "sample_rate": SAMPLE_RATE, "hop_length": HOP_LENGTH, "n_fft": N_FFT, "fps": FPS},
        "motion": {
            "fps": FPS, "window_frames": WINDOW_FRAMES, "overlap_frames": OVERLAP_FRAMES, "dims_per_dancer": DIMS_PER_DANCER,
            "dancers": ["lead", "follow"], "skeleton": "skeleton.json",
        },
        "normalizer": {key: [float(v) for v in values] for key, (values, _) in shapes.items()},
        "diffusion": {
            "train_steps": preset.train_steps, "schedule": "cosine", "prediction": "x0",
            "alphas_cumprod": [float(a) for a in alphas_cumprod],
        },
        "sampler": {"steps": preset.sampler_steps, "eta": preset.sampler_eta, "guidance": preset.sampler_guidance},
        "graphs": {
            "denoiser": {
                "file": "denoiser.onnx",
                "inputs": {"x_t": [-1, WINDOW_FRAMES, PAIR_DIMS], "timestep": [-1], "audio": [-1, WINDOW_FRAMES, dims], "audio_mask": [-1]},
                "outputs": {"x0": [-1, WINDOW_FRAMES, PAIR_DIMS]},
            }
        },
        "training": {
            "preset": preset.name, "steps": card.steps, "dataset": card.dataset, "dataset_sha256": card.dataset_sha256,
            "train_minutes": round(card.train_minutes, 2), "acknowledgment": CMU_ACKNOWLEDGMENT,
        },
    }
    if default:
        manifest["default"] = True
    return manifest


def model_card(manifest: dict, params: int, parity_error: float, notes: str) -> str:
    t, s = manifest["training"], manifest["sampler"]
    return f"""# {manifest['name']} ({manifest['version']})

{manifest['description']}

- Architecture: DuoDance duet denoiser (InterGen-style shared block: self-attention with rotary
  positions, cross-attention to a 2-layer audio encoder whose tokens are also added to the motion
  tokens frame by frame, mutual attention to the partner, FiLM by timestep), preset `{t['preset']}`, {params:,} parameters; predicts x0; cosine schedule
  over {manifest['diffusion']['train_steps']} diffusion steps.
- Audio features: `{manifest['features']['set']}` ({manifest['features']['dims']} dims, 30 fps).
- Default sampler: DDIM {s['steps']} steps, eta {s['eta']}, guidance {s['guidance']}; 5 s windows
  stitched with 2.5 s overlap (docs/contracts.md §5).
- Training: {t['steps']} optimiser steps, {t['train_minutes']} minutes, dataset `{t['dataset']}`
  (content sha256 `{t['dataset_sha256']}`, train.array_checksum).
- Export check: max |ONNX Runtime − torch| = {parity_error:.2e} on a random batch.

{notes}

## Data acknowledgment
{t['acknowledgment']}
"""


def export_model_dir(
    model: DuetDenoiser, out_dir: Path, *, name: str, version: str, description: str, preset: Preset,
    feature_set: str, normalizer: Normalizer, alphas_cumprod: np.ndarray, card: TrainingCard, skeleton: dict,
    default: bool = False,
) -> dict:
    """Writes the whole model directory and returns the manifest. The manifest is written last,
    after the ORT-vs-torch check passed."""
    if model.audio_dims != feature_dims(feature_set):
        raise ExportError(f"model takes {model.audio_dims} audio dims but feature set {feature_set!r} has {feature_dims(feature_set)}")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    manifest = build_manifest(
        name=name, version=version, description=description, preset=preset, feature_set=feature_set,
        normalizer=normalizer, alphas_cumprod=alphas_cumprod, card=card, default=default,
    )
    export_onnx(model, out_dir / "denoiser.onnx")
    parity_error = check_onnx_against_torch(model, out_dir / "denoiser.onnx")
    (out_dir / "skeleton.json").write_text(json.dumps(skeleton, indent=1) + "\n")
    (out_dir / "MODEL_CARD.md").write_text(model_card(manifest, parameter_count(model), parity_error, card.notes))
    (out_dir / "manifest.json").write_text(json.dumps(manifest, indent=1) + "\n")
    return manifest
