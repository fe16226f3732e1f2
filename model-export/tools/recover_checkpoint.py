"""Rebuild a resumable training checkpoint from a shipped model directory (two ONNX graphs + manifest).

Why: a model's training state (`checkpoints/<name>.pt`) can be lost while its export survives (a
session was cut off after `export` and before the checkpoint was committed). The ONNX graph holds
every weight, so the weights can be recovered exactly; the AdamW moments and the loss history
cannot, and the recovered checkpoint says so (`history` starts empty; the optimizer restarts).

How: the weights are split over the model's two graphs (`audio_context.onnx`: the audio encoder,
the null audio, `audio_in` and every block's cross-attention key/value projection;
`denoiser.onnx`: the rest). The TorchScript exporter keeps most parameters under their state_dict
names (prefixed `model.`, export.py's graph wrappers) but stores folded copies of others (a
Linear's weight, transposed, as `onnx::MatMul_N`; a parameter reshaped for a Tile). Exporting a
freshly initialised model of the same preset with the same code gives the same graphs with the
same initializer names; comparing their initializers with that model's own parameters tells which
parameter (and whether transposed) each (graph, initializer) is. The shipped graphs' values then
fill a model, and `export.check_onnx_against_torch` proves the recovered torch model equals the
shipped graphs before anything is written. (Model directories exported before the split, with a
single `denoiser.onnx`, need the version of this tool at commit ed66877.)

    python tools/recover_checkpoint.py ../server/models/salsa-mel-rhythm checkpoints/salsa-mel-rhythm.pt
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np
import onnx
import torch
from onnx import numpy_helper

from duodance_train.constants import feature_dims
from duodance_train.export import AUDIO_CONTEXT_FILE, DENOISER_FILE, check_onnx_against_torch, export_onnx
from duodance_train.model import DuetDenoiser
from duodance_train.presets import get_preset
from duodance_train.sampler import Normalizer
from duodance_train.train import TrainState, make_optimizer


GRAPHS = (AUDIO_CONTEXT_FILE, DENOISER_FILE)
PREFIX = "model."  # export.py's graph wrappers hold the DuetDenoiser as `model`


def initializers(model_dir: Path) -> dict[tuple[str, str], np.ndarray]:
    """(graph file, initializer name) → value, over both graphs of a model directory."""
    return {(graph, t.name): numpy_helper.to_array(t)
            for graph in GRAPHS for t in onnx.load(str(Path(model_dir) / graph)).graph.initializer}


def parameter_map(preset, audio_dims: int) -> dict[tuple[str, str], tuple[str, bool]]:
    """(graph file, initializer name) → (state_dict key, stored transposed), from an export of a
    model of this preset and audio width. Initializers that are no parameter (constants of the
    graphs) are left out; every parameter must be found, or the graphs' layout is not what this
    tool understands. A parameter may be found in both graphs; the values are the same."""
    model = DuetDenoiser(preset, audio_dims)
    with torch.no_grad():  # distinct values everywhere: a fresh model has many equal (zero, one) tensors
        for p in model.parameters():
            p.normal_()
    params = {k: v.detach().numpy() for k, v in model.state_dict().items()}
    with tempfile.TemporaryDirectory() as tmp:
        export_onnx(model, Path(tmp))
        fresh = initializers(Path(tmp))
    mapping: dict[tuple[str, str], tuple[str, bool]] = {}
    for (graph, name), value in fresh.items():
        key = name.removeprefix(PREFIX)
        if key in params and params[key].shape == value.shape and np.array_equal(params[key], value):
            mapping[graph, name] = (key, False)
            continue
        # Same values in another shape (a (2, C) parameter stored as (2, 1, C)) or transposed.
        matches = [(key, False) for key, p in params.items() if p.size == value.size and np.array_equal(p.ravel(), value.ravel())]
        matches += [(key, True) for key, p in params.items() if p.ndim == 2 and p.T.shape == value.shape and np.array_equal(p.T, value)]
        if len(matches) == 1:
            mapping[graph, name] = matches[0]
        elif len(matches) > 1:
            raise SystemExit(f"initializer {name} of {graph} matches several parameters: {[m[0] for m in matches]}")
    missing = set(params) - {key for key, _ in mapping.values()}
    if missing:
        raise SystemExit(f"parameters not found in the exported graphs: {sorted(missing)}")
    return mapping


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("model_dir", type=Path)
    parser.add_argument("out", type=Path)
    parser.add_argument("--seed", type=int, default=0, help="the training run's seed (resumed draws depend on it)")
    args = parser.parse_args()

    manifest = json.loads((args.model_dir / "manifest.json").read_text())
    training = manifest["training"]
    preset = get_preset(training["preset"])
    feature_set = manifest["features"]["set"]
    torch.manual_seed(args.seed)
    model = DuetDenoiser(preset, feature_dims(feature_set))
    mapping = parameter_map(preset, feature_dims(feature_set))

    shipped = initializers(args.model_dir)
    state_dict = model.state_dict()
    for graph_name, (key, transposed) in mapping.items():
        value = shipped[graph_name].T if transposed else shipped[graph_name]
        state_dict[key] = torch.from_numpy(np.array(value)).reshape(state_dict[key].shape).to(state_dict[key].dtype)
    model.load_state_dict(state_dict)
    error = check_onnx_against_torch(model, args.model_dir)

    n = manifest["normalizer"]
    normalizer = Normalizer(*(np.asarray(n[k]) for k in ("motion_mean", "motion_std", "audio_mean", "audio_std")))
    state = TrainState(
        model, make_optimizer(model, preset), preset, feature_set, normalizer, training["dataset"],
        training["dataset_sha256"], step=training["steps"], minutes=training["train_minutes"], history=[], seed=args.seed,
    )
    state.save(args.out)
    print(json.dumps({"out": str(args.out), "step": state.step, "parameters_recovered": len(set(k for k, _ in mapping.values())),
                      "max_abs_error_vs_onnx": error}))


if __name__ == "__main__":
    sys.exit(main())
