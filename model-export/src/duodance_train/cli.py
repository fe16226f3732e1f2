"""`duodance-train` (or `python -m duodance_train.cli`): train, export, sample and write goldens.

    duodance-train train --preset default --features mel+rhythm --minutes 120 --checkpoint runs/mel-rhythm.pt
    duodance-train train --resume runs/mel-rhythm.pt --minutes 60
    duodance-train export runs/mel-rhythm.pt --out ../server/models/salsa-mel --name salsa-mel
    duodance-train sample ../server/models/salsa-mel FEATURES.npy --out motion.npy --seed 1
    duodance-train goldens
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[3]  # the repository root (model-export/src/duodance_train/…)
SKELETON = REPO / "model-export" / "data" / "skeleton.json"


def _train(args) -> None:
    import torch

    from .constants import feature_dims
    from .presets import get_preset
    from .train import TrainState, load_pairs, new_state, plot_loss, synthetic_pairs, train

    torch.set_num_threads(args.threads)
    if args.resume:
        state = TrainState.load(Path(args.resume))
        feature_set = state.feature_set
    else:
        feature_set = args.features
    if args.synthetic:
        pairs = synthetic_pairs(takes=6, frames=1800, audio_dims=feature_dims(feature_set), seed=args.seed)
        dataset = "synthetic stand-in (train.synthetic_pairs)"
    else:
        pairs = load_pairs(feature_set, split="train")
        dataset = "cmu-salsa (dataset.load_dataset, split=train)"
    if not args.resume:
        state = new_state(get_preset(args.preset), feature_set, pairs, dataset, args.seed)
    checkpoint = Path(args.resume or args.checkpoint)
    state = train(state, pairs, minutes=args.minutes, max_steps=args.max_steps, checkpoint=checkpoint, threads=args.threads)
    plot_loss(state.history, checkpoint.with_suffix(".loss.png"))
    print(json.dumps({"checkpoint": str(checkpoint), "step": state.step, "minutes": round(state.minutes, 2),
                      "last": state.history[-1] if state.history else None}))


def _export(args) -> None:
    from .diffusion import cosine_alphas_cumprod
    from .export import TrainingCard, export_model_dir
    from .train import TrainState, plot_loss

    state = TrainState.load(Path(args.checkpoint))
    if not SKELETON.exists():
        sys.exit(f"{SKELETON} is missing (written by the data pipeline); shipped models must carry the real skeleton")
    out = Path(args.out)
    manifest = export_model_dir(
        state.model, out, name=args.name, version=args.version or f"{args.name}-{state.step}",
        description=args.description or f"DuoDance duet model, {state.feature_set} features, preset {state.preset.name}.",
        preset=state.preset, feature_set=state.feature_set, normalizer=state.normalizer,
        alphas_cumprod=cosine_alphas_cumprod(state.preset.train_steps),
        card=TrainingCard(state.step, state.minutes, state.dataset, state.dataset_sha256), skeleton=json.loads(SKELETON.read_text()),
    )
    if state.history:
        plot_loss(state.history, out / "loss.png")
    print(json.dumps({"out": str(out), "version": manifest["version"], "onnx_bytes": os.path.getsize(out / "denoiser.onnx")}))


def _sample(args) -> None:
    from .sampler import ModelDir, sample_song, seeded_noise, window_count

    model = ModelDir.open(Path(args.model), threads=args.threads)
    features = np.load(args.features)
    defaults = model.manifest["sampler"]
    steps = args.steps or defaults["steps"]
    guidance = defaults["guidance"] if args.guidance is None else args.guidance
    eta = defaults["eta"] if args.eta is None else args.eta
    noise, step_noise = seeded_noise(args.seed, window_count(len(features)), steps, eta)
    result = sample_song(model.denoise, features, model.normalizer, model.alphas_cumprod, steps=steps, guidance=guidance,
                         eta=eta, noise=noise, step_noise=step_noise)
    np.save(args.out, result.motion.astype(np.float32))


def _goldens(args) -> None:
    from .goldens import write_goldens

    model_dir, golden_dir = Path(args.model_dir), Path(args.golden_dir)
    if model_dir.exists():
        shutil.rmtree(model_dir)
    if golden_dir.exists():
        for case in golden_dir.iterdir():
            if case.is_dir():
                shutil.rmtree(case)
    index = write_goldens(model_dir, golden_dir, args.train_minutes)
    print(json.dumps({name: {"frames": c["frames"], "windows": c["windows"], "sensitivity": c["sensitivity"]}
                      for name, c in index["cases"].items()}))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="duodance-train", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("train", help="train (or resume) a denoiser")
    p.add_argument("--preset", default="default", help="presets.py name (ignored with --resume)")
    p.add_argument("--features", default="mel+rhythm", help="feature set, e.g. baseline, mel, mel+rhythm")
    p.add_argument("--minutes", type=float, required=True, help="wall-clock budget of this session")
    p.add_argument("--max-steps", type=int, default=None, help="stop at this total step (default: the preset's)")
    p.add_argument("--checkpoint", default="runs/model.pt", help="checkpoint path (written periodically)")
    p.add_argument("--resume", default=None, help="continue from this checkpoint (writes back to it)")
    p.add_argument("--synthetic", action="store_true", help="train on the synthetic stand-in data")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=2)
    p.set_defaults(run=_train)

    p = sub.add_parser("export", help="checkpoint → model directory (ONNX + manifest)")
    p.add_argument("checkpoint")
    p.add_argument("--out", required=True)
    p.add_argument("--name", required=True)
    p.add_argument("--version", default=None)
    p.add_argument("--description", default=None)
    p.set_defaults(run=_export)

    p = sub.add_parser("sample", help="reference sampler: features .npy → world motion .npy [F, 524]")
    p.add_argument("model")
    p.add_argument("features", help="[frames, dims] raw features from `duodance features`")
    p.add_argument("--out", required=True)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--steps", type=int, default=None)
    p.add_argument("--guidance", type=float, default=None)
    p.add_argument("--eta", type=float, default=None)
    p.add_argument("--threads", type=int, default=2)
    p.set_defaults(run=_sample)

    p = sub.add_parser("goldens", help="tiny test model + golden sampler fixtures for the Rust parity tests")
    p.add_argument("--model-dir", default=str(REPO / "tests" / "fixtures" / "models" / "tiny-test"))
    p.add_argument("--golden-dir", default=str(REPO / "tests" / "fixtures" / "golden"))
    p.add_argument("--train-minutes", type=float, default=0.0, help="0 = random init (a parity fixture)")
    p.set_defaults(run=_goldens)

    args = parser.parse_args(argv)
    args.run(args)


if __name__ == "__main__":
    main()
