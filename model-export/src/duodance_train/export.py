"""Export a trained denoiser as a model directory (docs/contracts.md §4): `audio_context.onnx` (the
music's part of the network, once per window of a request), `denoiser.onnx` (one DDIM step on
what the first returned), both with a dynamic batch, `manifest.json`, `skeleton.json` and
`MODEL_CARD.md`. The export checks onnxruntime (both graphs in sequence) against torch before it
writes the manifest, so a directory with a manifest passed."""

from __future__ import annotations

import json
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from .constants import (
    CMU_ACKNOWLEDGMENT, DIMS_PER_DANCER, FPS, HOP_LENGTH, N_FFT, OVERLAP_FRAMES, PAIR_DIMS, SAMPLE_RATE,
    WINDOW_FRAMES, feature_dims,
)
from .model import DuetDenoiser, parameter_count
from .presets import Preset
from .sampler import Normalizer, ort_denoiser

ONNX_OPSET = 17
# The operator layout of the exported graphs (model.py decides it). The same weights exported in
# another layout compute the same network with other roundings (|Δx0| ~ 1e-6, which 50 DDIM steps
# carry into the dance), so the default version names it: a result cache keyed on the version never
# serves one layout's bytes for the other's. 1: the rotary as strided slices, the softmax scale
# computed in the graph; 2: the rotary as table products and a ±1 matrix, the softmax scale folded
# into the queries (model.Rotary).
GRAPH_REVISION = 2
PARITY_TOLERANCE = 1e-4  # max |ORT − torch| on the check batch


def default_version(name: str, step: int) -> str:
    """A model's version when the export names none: name, training step, graph revision."""
    return f"{name}-{step}-g{GRAPH_REVISION}"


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
    weights: str = "last step"  # which weights: "last step", or "EMA <decay> over <n> steps" (train.TrainState)
    # A guidance-distilled student's teacher and schedule (train.TrainState.distillation), else None.
    distillation: dict | None = None


# File names of the two graphs in a model directory (docs/contracts.md §4).
AUDIO_CONTEXT_FILE = "audio_context.onnx"
DENOISER_FILE = "denoiser.onnx"


def graph_specs(preset: Preset, audio_dims: int) -> dict:
    """The manifest's `graphs` section: tensor names and shapes of both graphs (-1 = the dynamic
    batch). The audio-context graph's outputs are exactly the denoiser's inputs besides x_t and
    timestep, by name and shape: the server runs the first once per window of a request and feeds
    what it returned to every DDIM step."""
    C, heads = preset.latent, preset.heads
    context = {
        "audio_in": [-1, WINDOW_FRAMES, C],
        "audio_kv": [-1, preset.blocks, 2, heads, WINDOW_FRAMES, C // heads],
    }
    return {
        "audio_context": {
            "file": AUDIO_CONTEXT_FILE,
            "inputs": {"audio": [-1, WINDOW_FRAMES, audio_dims], "audio_mask": [-1]},
            "outputs": context,
        },
        "denoiser": {
            "file": DENOISER_FILE,
            "inputs": {"x_t": [-1, WINDOW_FRAMES, PAIR_DIMS], "timestep": [-1], **context},
            "outputs": {"x0": [-1, WINDOW_FRAMES, PAIR_DIMS]},
        },
    }


class _AudioContextGraph(nn.Module):
    """`DuetDenoiser.encode_audio` as a module, so the exporter traces that method."""

    def __init__(self, model: DuetDenoiser):
        super().__init__()
        self.model = model

    def forward(self, audio, audio_mask):
        return self.model.encode_audio(audio, audio_mask)


class _DenoiserGraph(nn.Module):
    """`DuetDenoiser.denoise` as a module, so the exporter traces that method."""

    def __init__(self, model: DuetDenoiser):
        super().__init__()
        self.model = model

    def forward(self, x_t, timestep, audio_in, audio_kv):
        return self.model.denoise(x_t, timestep, audio_in, audio_kv)


def export_onnx(model: DuetDenoiser, out_dir: Path) -> tuple[Path, Path]:
    """Writes the audio-context graph (audio, audio_mask → audio_in, audio_kv) and the per-step
    denoiser graph (x_t, timestep, audio_in, audio_kv → x0) into out_dir and returns their paths;
    the batch axis is dynamic, every other axis fixed. Initializers keep the state_dict names
    under a `model.` prefix (tools/recover_checkpoint.py reads them back)."""
    model.eval()
    out_dir = Path(out_dir)
    batch = 2
    audio = (torch.zeros(batch, WINDOW_FRAMES, model.audio_dims), torch.ones(batch))
    with torch.no_grad():
        context = model.encode_audio(*audio)
    step = (torch.zeros(batch, WINDOW_FRAMES, PAIR_DIMS), torch.zeros(batch, dtype=torch.int64), *context)
    graphs = [
        (_AudioContextGraph(model), audio, out_dir / AUDIO_CONTEXT_FILE, ["audio", "audio_mask"], ["audio_in", "audio_kv"]),
        (_DenoiserGraph(model), step, out_dir / DENOISER_FILE, ["x_t", "timestep", "audio_in", "audio_kv"], ["x0"]),
    ]
    for module, example, path, inputs, outputs in graphs:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the TorchScript exporter's deprecation notice
            torch.onnx.export(
                module, example, str(path), input_names=inputs, output_names=outputs,
                dynamic_axes={name: {0: "batch"} for name in inputs + outputs}, opset_version=ONNX_OPSET, dynamo=False,
            )
    return out_dir / AUDIO_CONTEXT_FILE, out_dir / DENOISER_FILE


def check_onnx_against_torch(model: DuetDenoiser, model_dir: Path, batch: int = 3, seed: int = 0) -> float:
    """Max |ORT − torch| of x0 through both graphs (audio-context graph, then the denoiser graph on
    its outputs) against the torch forward, over a random batch with mixed timesteps and audio
    masks; raises ExportError above PARITY_TOLERANCE. Uses a batch size other than the export
    example's."""
    rng = np.random.default_rng(seed)
    x_t = rng.standard_normal((batch, WINDOW_FRAMES, PAIR_DIMS), dtype=np.float32)
    timestep = rng.integers(0, 1000, batch).astype(np.int64)
    audio = rng.standard_normal((batch, WINDOW_FRAMES, model.audio_dims), dtype=np.float32)
    audio_mask = (np.arange(batch) % 2 == 0).astype(np.float32)
    model.eval()
    with torch.no_grad():
        expected = model(*(torch.from_numpy(a) for a in (x_t, timestep, audio, audio_mask))).numpy()
    ort = ort_denoiser(Path(model_dir) / AUDIO_CONTEXT_FILE, Path(model_dir) / DENOISER_FILE, threads=1)
    got = ort.denoise(x_t, timestep, ort.encode_audio(audio, audio_mask))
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
        "sampler": sampler_defaults(preset),
        "graphs": graph_specs(preset, dims),
        "training": {
            "preset": preset.name, "steps": card.steps, "dataset": card.dataset, "dataset_sha256": card.dataset_sha256,
            "train_minutes": round(card.train_minutes, 2), "weights": card.weights, "acknowledgment": CMU_ACKNOWLEDGMENT,
        },
    }
    if card.distillation is not None:
        # A constant schedule has no early guidance; a checkpoint may store it as null, the schema omits it.
        manifest["training"]["distillation"] = {k: v for k, v in card.distillation.items() if v is not None}
    if default:
        manifest["default"] = True
    check_manifest_schema(manifest)
    return manifest


# The manifest's JSON Schema, which the server's tests validate shipped manifests against too.
MANIFEST_SCHEMA = Path(__file__).resolve().parents[3] / "docs" / "manifest.schema.json"


def check_manifest_schema(manifest: dict) -> None:
    """Raises :class:`ExportError` naming the first field where ``manifest`` breaks
    ``docs/manifest.schema.json``."""
    import jsonschema

    validator = jsonschema.Draft202012Validator(json.loads(MANIFEST_SCHEMA.read_text()))
    error = jsonschema.exceptions.best_match(validator.iter_errors(manifest))
    if error is not None:
        where = "/".join(str(part) for part in error.absolute_path) or "(top level)"
        raise ExportError(f"manifest breaks {MANIFEST_SCHEMA.name} at {where}: {error.message}")


def model_card(manifest: dict, params: int, parity_error: float, notes: str) -> str:
    t, s = manifest["training"], manifest["sampler"]
    e = s.get("early_guidance")
    early = f" ({e['weight']} at the steps with t ≥ {e['min_t']})" if e else ""
    return f"""# {manifest['name']} ({manifest['version']})

{manifest['description']}

- Architecture: DuoDance duet denoiser (InterGen-style shared block: self-attention with rotary
  positions, cross-attention to a 2-layer audio encoder whose tokens are also added to the motion
  tokens frame by frame, mutual attention to the partner, FiLM by timestep), preset `{t['preset']}`, {params:,} parameters; predicts x0; cosine schedule
  over {manifest['diffusion']['train_steps']} diffusion steps.
- Audio features: `{manifest['features']['set']}` ({manifest['features']['dims']} dims, 30 fps).
- Default sampler: DDIM {s['steps']} steps, eta {s['eta']}, guidance {s['guidance']}{early}; 5 s windows
  stitched with 2.5 s overlap (docs/contracts.md §5).
- Training: {t['steps']} optimiser steps, {t['train_minutes']} minutes, weights: {t['weights']}; dataset `{t['dataset']}`
  (content sha256 `{t['dataset_sha256']}`, train.array_checksum).{_distillation_line(t.get('distillation'))}
- Export check: max |ONNX Runtime − torch| = {parity_error:.2e} on a random batch (x0 through
  both graphs: `audio_context.onnx` once per window, then `denoiser.onnx` per DDIM step).

{notes}

## Data acknowledgment
{t['acknowledgment']}
"""


def _distillation_line(distillation: dict | None) -> str:
    if distillation is None:
        return ""
    e = distillation.get("early_guidance")
    early = f" ({e['weight']} at t ≥ {e['min_t']})" if e else ""
    return f"""
- Guidance-distilled (model-export `distill`) from `{distillation['teacher']}` (step {distillation['teacher_step']},
  sha256 `{distillation['teacher_sha256'][:12]}…`): the conditional row alone gives the teacher's
  guidance {distillation['guidance']}{early} over {distillation['steps']} steps, so the sampler runs one row per window
  and step. A guidance weight g on this model is g × that schedule (its null-audio row is the
  teacher's unconditional one); 1 is the distilled default."""


def sampler_defaults(preset: Preset) -> dict:
    """The manifest's `sampler` block (docs/contracts.md §5)."""
    defaults = {"steps": preset.sampler_steps, "eta": preset.sampler_eta, "guidance": preset.sampler_guidance}
    if (preset.sampler_early_guidance_min_t is None) != (preset.sampler_early_guidance is None):
        raise ExportError("the early guidance needs both its min_t and its weight")
    if preset.sampler_early_guidance is not None:
        if not 0 <= preset.sampler_early_guidance_min_t < preset.train_steps:
            raise ExportError(f"early guidance min_t must be in 0…{preset.train_steps - 1}")
        defaults["early_guidance"] = {"min_t": preset.sampler_early_guidance_min_t, "weight": preset.sampler_early_guidance}
    return defaults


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
    export_onnx(model, out_dir)
    parity_error = check_onnx_against_torch(model, out_dir)
    (out_dir / "skeleton.json").write_text(json.dumps(skeleton, indent=1) + "\n")
    (out_dir / "MODEL_CARD.md").write_text(model_card(manifest, parameter_count(model), parity_error, card.notes))
    (out_dir / "manifest.json").write_text(json.dumps(manifest, indent=1) + "\n")
    return manifest
