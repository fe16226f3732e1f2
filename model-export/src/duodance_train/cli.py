"""`duodance-train` (or `python -m duodance_train.cli`): train, export, sample and write goldens.

    duodance-train train --preset default --features mel+rhythm --minutes 120 --checkpoint runs/mel-rhythm.pt
    duodance-train train --resume runs/mel-rhythm.pt --minutes 60
    duodance-train distill --teacher runs/mel-rhythm.pt --guidance 8 --early-guidance 700:12 --steps 50 --checkpoint runs/distilled.pt --minutes 60
    duodance-train export runs/mel-rhythm.pt --out ../server/models/salsa-mel --name salsa-mel
    duodance-train sample ../server/models/salsa-mel FEATURES.npy --out motion.npy --seed 1
    duodance-train goldens
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import shutil
import sys
from pathlib import Path

import numpy as np

from .train import DEFAULT_DATASET, SKELETON_JSON

REPO = Path(__file__).resolve().parents[3]  # the repository root (model-export/src/duodance_train/…)


def _train(args) -> None:
    import torch

    from .constants import feature_dims
    from .presets import get_preset
    from .dataset import sha256_of
    from .train import TrainState, array_checksum, load_pairs, new_state, plot_loss, synthetic_pairs, train

    torch.set_num_threads(args.threads)
    if args.resume and args.fine_tune:
        sys.exit("--resume continues a run on its own data; --fine-tune starts a new run from one: pick one")
    if args.resume or args.fine_tune:
        state = TrainState.load(Path(args.resume or args.fine_tune))
        feature_set = state.feature_set
    else:
        feature_set = args.features
    if args.synthetic:
        pairs = synthetic_pairs(takes=6, frames=1800, audio_dims=feature_dims(feature_set), seed=args.seed)
        held_out = synthetic_pairs(takes=2, frames=600, audio_dims=feature_dims(feature_set), seed=args.seed + 1)
        dataset, sha256 = "synthetic stand-in (train.synthetic_pairs)", array_checksum(pairs)
    else:
        pairs, held_out, sha256 = load_pairs(Path(args.dataset), feature_set)
        dataset = f"{Path(args.dataset).name} (split train)"
    if args.resume and sha256 != state.dataset_sha256:
        sys.exit(f"--resume: the dataset changed since the checkpoint (content sha256 {sha256[:12]} ≠ {state.dataset_sha256[:12]})")
    if args.fine_tune:
        if state.distillation is not None:
            sys.exit(f"--fine-tune: {args.fine_tune} is a distillation student (distill it anew from a fine-tuned teacher)")
        state.fine_tuned_from = {"checkpoint": Path(args.fine_tune).name, "sha256": sha256_of(Path(args.fine_tune)),
                                 "step": state.step, "dataset_sha256": state.dataset_sha256}
        state.dataset, state.dataset_sha256 = dataset, sha256
        print(json.dumps({"fine_tune": state.fine_tuned_from}))
    elif not args.resume:
        preset = get_preset(args.preset)
        if args.batch is not None:  # recorded in the checkpoint's preset, so a resume keeps it
            preset = dataclasses.replace(preset, batch=args.batch)
        state = new_state(preset, feature_set, pairs, dataset, sha256, args.seed)
    if args.lr is not None:  # into the preset, from which train() sets the optimiser's rate at every step
        print(json.dumps({"step": state.step, "lr": [state.preset.lr, args.lr]}))
        state.preset = dataclasses.replace(state.preset, lr=args.lr)
    if args.anneal_to_step is not None:  # from this step's rate to 0 at that step, and stop there
        if args.anneal_to_step <= state.step:
            sys.exit(f"--anneal-to-step {args.anneal_to_step}: the checkpoint is already at step {state.step}")
        state.preset = dataclasses.replace(state.preset, lr_decay_from=state.step, lr_decay_to=args.anneal_to_step)
        args.max_steps = args.anneal_to_step if args.max_steps is None else args.max_steps
        print(json.dumps({"step": state.step, "anneal": {"lr": state.preset.lr, "to_zero_at_step": args.anneal_to_step}}))
    if args.loss_weight:
        changed = dict(args.loss_weight)
        before = {name: getattr(state.preset.losses, name) for name in changed if hasattr(state.preset.losses, name)}
        try:
            state.preset = state.preset.with_loss_weights(changed)
        except ValueError as error:
            sys.exit(f"--loss-weight: {error}")
        print(json.dumps({"step": state.step, "loss_weights": {k: [before[k], v] for k, v in changed.items()}}))
    checkpoint = Path(args.resume or args.checkpoint)
    state = train(state, pairs, minutes=args.minutes, max_steps=args.max_steps, checkpoint=checkpoint, threads=args.threads,
                  held_out=held_out)
    plot_loss(state.history, checkpoint.with_suffix(".loss.png"))
    print(json.dumps({"checkpoint": str(checkpoint), "step": state.step, "minutes": round(state.minutes, 2),
                      "last": state.history[-1] if state.history else None}))


def _distill(args) -> None:
    from .distill import GuidanceSchedule, adopt_dataset, distill, new_student
    from .sampler import EarlyGuidance
    from .train import TrainState, load_pairs, plot_loss

    if args.resume:
        state = TrainState.load(Path(args.resume))
        if state.distillation is None:
            sys.exit(f"--resume: {args.resume} is not a distillation student (train --resume continues a model)")
    elif args.teacher is None or args.guidance is None or args.steps is None:
        sys.exit("a new student needs --teacher, --guidance and --steps (the schedule it learns)")
    else:
        early = args.early_guidance and EarlyGuidance(*args.early_guidance)
        state = new_student(Path(args.teacher), GuidanceSchedule(args.guidance, early, args.steps), args.lr, args.seed)
    pairs, held_out, sha256 = load_pairs(Path(args.dataset), state.feature_set)
    if sha256 != state.dataset_sha256:
        if args.resume:
            sys.exit(f"the dataset differs from the student's (content sha256 {sha256[:12]} ≠ {state.dataset_sha256[:12]})")
        print(json.dumps({"dataset_sha256": sha256, "teacher_dataset_sha256": state.dataset_sha256}))
        adopt_dataset(state, sha256)
    checkpoint = Path(args.resume or args.checkpoint)
    state = distill(state, pairs, held_out, minutes=args.minutes, max_steps=args.max_steps, checkpoint=checkpoint,
                    threads=args.threads)
    plot_loss(state.history, checkpoint.with_suffix(".loss.png"))
    print(json.dumps({"checkpoint": str(checkpoint), "step": state.step, "minutes": round(state.minutes, 2),
                      "last": state.history[-1] if state.history else None}))


def _slim(args) -> None:
    from .train import TrainState

    state = TrainState.load(Path(args.checkpoint))
    out = Path(args.out)
    state.save_slim(out)
    print(json.dumps({"slim": str(out), "step": state.step, "bytes": out.stat().st_size,
                      "from_bytes": Path(args.checkpoint).stat().st_size}))


def _export(args) -> None:
    from .diffusion import cosine_alphas_cumprod
    from .export import TrainingCard, default_version, export_model_dir
    from .train import TrainState, plot_loss

    state = TrainState.load(Path(args.checkpoint))
    if args.guidance is not None:  # a default measured after training (EVALUATION.md), not a training choice
        state.preset = dataclasses.replace(state.preset, sampler_guidance=args.guidance)
    if args.steps is not None:  # likewise
        state.preset = dataclasses.replace(state.preset, sampler_steps=args.steps)
    if args.early_guidance is not None:
        min_t, weight = args.early_guidance
        state.preset = dataclasses.replace(state.preset, sampler_early_guidance_min_t=min_t, sampler_early_guidance=weight)
    if not SKELETON_JSON.exists():
        sys.exit(f"{SKELETON_JSON} is missing (written by the data pipeline); shipped models must carry the real skeleton")
    out = Path(args.out)
    weights, weights_name = state.exported_weights(raw=args.raw_weights)
    manifest = export_model_dir(
        weights, out, name=args.name, version=args.version or default_version(args.name, state.step),
        description=args.description or f"DuoDance duet model, {state.feature_set} features, preset {state.preset.name}.",
        preset=state.preset, feature_set=state.feature_set, normalizer=state.normalizer,
        alphas_cumprod=cosine_alphas_cumprod(state.preset.train_steps),
        card=TrainingCard(state.step, state.minutes, state.dataset, state.dataset_sha256, args.notes, weights_name,
                          state.distillation),
        skeleton=json.loads(SKELETON_JSON.read_text()),
        default=args.default,
    )
    if state.history:
        plot_loss(state.history, out / "loss.png")
    print(json.dumps({"out": str(out), "version": manifest["version"],
                      "onnx_bytes": {key: os.path.getsize(out / graph["file"]) for key, graph in manifest["graphs"].items()}}))


def _early_guidance(text: str) -> tuple[int, float]:
    try:
        min_t, weight = text.split(":")
        return int(min_t), float(weight)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected MIN_T:WEIGHT (e.g. 832:6.5), got {text!r}") from None


def _sample(args) -> None:
    from .sampler import EarlyGuidance, ModelDir, sample_song, seeded_noise, window_count

    model = ModelDir.open(Path(args.model), threads=args.threads)
    features = np.load(args.features)
    defaults = model.manifest["sampler"]
    steps = args.steps or defaults["steps"]
    # An explicit --guidance is one weight for every step; the default is the manifest's schedule.
    guidance = defaults["guidance"] if args.guidance is None else args.guidance
    early_guidance = EarlyGuidance.from_manifest(defaults) if args.guidance is None else None
    eta = defaults["eta"] if args.eta is None else args.eta
    noise, step_noise = seeded_noise(args.seed, window_count(len(features)), steps, eta)
    result = sample_song(model.denoiser, features, model.normalizer, model.alphas_cumprod, steps=steps, guidance=guidance,
                         eta=eta, noise=noise, step_noise=step_noise, early_guidance=early_guidance)
    np.save(args.out, result.motion.astype(np.float32))


def _bench(args) -> None:
    """Median wall time per denoiser step call (ORT and torch eager, fp32; the audio context is
    computed once beforehand, as the sampler does) and of whole-song sampling."""
    import dataclasses
    import statistics
    import tempfile
    import time

    import torch

    from .constants import feature_dims
    from .diffusion import cosine_alphas_cumprod
    from .export import export_onnx
    from .model import DuetDenoiser, parameter_count
    from .presets import get_preset
    from .sampler import Normalizer, ort_denoiser, sample_song, seeded_noise, torch_denoiser, window_count

    torch.set_num_threads(args.threads)
    dims = feature_dims(args.features)

    def median_ms(fn, repeats):
        fn()  # warm-up
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            fn()
            times.append(time.perf_counter() - start)
        return 1000 * statistics.median(times)

    print(f"load average before: {os.getloadavg()}")
    print("| model | params | ORT batch 2 | ORT batch 12 | torch batch 2 | torch batch 12 | ORT ms/row (b12) |")
    print("|---|---|---|---|---|---|---|")
    tmp = Path(tempfile.mkdtemp())
    for spec in args.sizes.split(","):
        preset = get_preset(spec) if "x" not in spec else dataclasses.replace(
            get_preset("default"), name=spec, latent=int(spec.split("x")[0]), blocks=int(spec.split("x")[1]))
        torch.manual_seed(0)
        model = DuetDenoiser(preset, dims).eval()
        (tmp / spec).mkdir()
        ort, eager = ort_denoiser(*export_onnx(model, tmp / spec), args.threads), torch_denoiser(model)
        row = [spec, f"{parameter_count(model) / 1e6:.2f} M"]
        for fn in (ort, eager):
            for batch in (2, 12):
                rng = np.random.default_rng(0)
                context = fn.encode_audio(rng.standard_normal((batch, 150, dims), dtype=np.float32), np.ones(batch, np.float32))
                inputs = (rng.standard_normal((batch, 150, 524), dtype=np.float32), np.full(batch, 500, np.int64), context)
                row.append(median_ms(lambda: fn.denoise(*inputs), args.repeats))
        row.append(row[3] / 12)
        print("| " + " | ".join(r if isinstance(r, str) else f"{r:.1f} ms" for r in row) + " |", flush=True)

    if args.song_preset:
        preset = get_preset(args.song_preset)
        torch.manual_seed(0)
        model = DuetDenoiser(preset, dims).eval()
        graphs = export_onnx(model, tmp)
        normalizer = Normalizer(np.zeros(524), np.ones(524), np.zeros(dims), np.ones(dims))
        alphas = cosine_alphas_cumprod(preset.train_steps)
        steps = args.steps or preset.sampler_steps
        print(f"\nreference sampler, preset {preset.name}, {steps} steps, guidance {preset.sampler_guidance}, "
              f"random weights, {args.threads} threads")
        print("| song | frames | windows | denoiser | wall | RTF (song s / wall s) |")
        print("|---|---|---|---|---|---|")
        for seconds in (30, 180):
            frames = 1 + round(seconds * 15360) // 512
            noise, _ = seeded_noise(0, window_count(frames), steps, 0.0)
            features = np.random.default_rng(1).standard_normal((frames, dims)).astype(np.float32)
            start = time.perf_counter()
            # Identity normaliser on random-weight outputs: a timing run, not a dance.
            sample_song(ort_denoiser(*graphs, args.threads), features, normalizer, alphas, steps=steps,
                        guidance=preset.sampler_guidance, eta=0.0, noise=noise, max_batch=args.max_batch)
            wall = time.perf_counter() - start
            print(f"| {seconds} s | {frames} | {window_count(frames)} | ORT | {wall:.1f} s | {seconds / wall:.2f} |", flush=True)
    print(f"load average after: {os.getloadavg()}")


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


def _loss_weight(text: str) -> tuple[str, float]:
    """`NAME=VALUE` of --loss-weight."""
    name, sep, value = text.partition("=")
    try:
        if not sep:
            raise ValueError
        return name.strip(), float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE (e.g. joint_affinity=2), got {text!r}") from None


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="duodance-train", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("train", help="train (or resume) a denoiser")
    p.add_argument("--preset", default="default", help="presets.py name (ignored with --resume)")
    p.add_argument("--features", default="mel+rhythm", help="feature set, e.g. baseline, mel, mel+rhythm")
    p.add_argument("--minutes", type=float, required=True, help="wall-clock budget of this session")
    p.add_argument("--max-steps", type=int, default=None, help="stop at this total step (default: the preset's)")
    p.add_argument("--checkpoint", default=str(DEFAULT_DATASET.parent / "checkpoints" / "model.pt"),
                   help="checkpoint path, written periodically (default: under the git-ignored data/build)")
    p.add_argument("--resume", default=None, help="continue from this checkpoint (writes back to it)")
    p.add_argument("--fine-tune", default=None, metavar="CKPT",
                   help="start a run from this checkpoint's weights, EMA, optimiser moments, preset and normaliser on "
                        "today's dataset (the normaliser is kept: the network's input scaling); writes --checkpoint "
                        "and records CKPT's name, sha256 and step in it")
    p.add_argument("--dataset", default=str(DEFAULT_DATASET), help="dataset .npz (python -m duodance_train.dataset build)")
    p.add_argument("--synthetic", action="store_true", help="train on the synthetic stand-in data instead")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--batch", type=int, default=None, help="windows per step (default: the preset's; ignored with --resume)")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--lr", type=float, default=None,
                   help="AdamW learning rate (default: the preset's); with --resume it replaces the checkpoint's for good")
    p.add_argument("--anneal-to-step", type=int, default=None, metavar="STEP",
                   help="cosine-decay the learning rate from its value now to 0 at this total step, and stop "
                        "there (kept in the checkpoint: a resume goes on down the same curve)")
    p.add_argument("--loss-weight", type=_loss_weight, action="append", default=[], metavar="NAME=VALUE",
                   help="set a loss term's weight (presets.LossWeights), e.g. joint_affinity=2; repeatable. "
                        "Kept in the checkpoint, so it also retunes a --resume for good")
    p.set_defaults(run=_train)

    p = sub.add_parser("distill", help="guidance-distil a trained model (one row per step instead of two)")
    p.add_argument("--teacher", default=None, help="the trained model's checkpoint (a new student starts as its exported weights)")
    p.add_argument("--guidance", type=float, default=None, help="the teacher's guidance weight the student learns")
    p.add_argument("--early-guidance", type=_early_guidance, default=None, metavar="MIN_T:WEIGHT",
                   help="the teacher's weight for the steps with t ≥ MIN_T")
    p.add_argument("--steps", type=int, default=None, help="the DDIM steps whose states the on-policy rows sit on")
    p.add_argument("--lr", type=float, default=1e-4, help="AdamW learning rate of a new student")
    p.add_argument("--checkpoint", default=None, help="where a new student is written")
    p.add_argument("--resume", default=None, help="continue this student (writes back to it)")
    p.add_argument("--minutes", type=float, required=True)
    p.add_argument("--max-steps", type=int, default=None)
    p.add_argument("--dataset", default=str(DEFAULT_DATASET))
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1)
    p.set_defaults(run=_distill)

    p = sub.add_parser("export", help="checkpoint → model directory (ONNX + manifest)")
    p.add_argument("checkpoint")
    p.add_argument("--out", required=True)
    p.add_argument("--name", required=True)
    p.add_argument("--version", default=None)
    p.add_argument("--description", default=None)
    p.add_argument("--notes", default="", help="a paragraph for MODEL_CARD.md (how these weights came to be)")
    p.add_argument("--default", action="store_true",
                   help='mark it the model a server serves when a request names none (manifest "default": true)')
    p.add_argument("--raw-weights", action="store_true",
                   help="ship the last step's weights instead of their moving average (to compare the two)")
    p.add_argument("--guidance", type=float, default=None,
                   help="the manifest's default guidance weight (default: the preset's sampler_guidance)")
    p.add_argument("--early-guidance", type=_early_guidance, default=None, metavar="MIN_T:WEIGHT",
                   help="the manifest's weight for the steps with t ≥ MIN_T (sampler.early_guidance)")
    p.add_argument("--steps", type=int, default=None,
                   help="the manifest's default DDIM steps (default: the preset's sampler_steps)")
    p.set_defaults(run=_export)

    p = sub.add_parser("slim", help="full training state → the checkpoint the repository keeps (EMA, half precision)")
    p.add_argument("checkpoint")
    p.add_argument("--out", required=True)
    p.set_defaults(run=_slim)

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

    p = sub.add_parser("bench", help="time the denoiser (ORT, torch) and the reference sampler")
    p.add_argument("--sizes", default="tiny,default", help="presets or LATENTxBLOCKS variants of default")
    p.add_argument("--features", default="mel+rhythm")
    p.add_argument("--repeats", type=int, default=10)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--song-preset", default=None, help="also time the sampler on a 30 s and a 3 min song")
    p.add_argument("--steps", type=int, default=None, help="sampler steps (default: the preset's)")
    p.add_argument("--max-batch", type=int, default=64)
    p.set_defaults(run=_bench)

    p = sub.add_parser("goldens", help="tiny test model + golden sampler fixtures for the Rust parity tests")
    p.add_argument("--model-dir", default=str(REPO / "tests" / "fixtures" / "models" / "tiny-test"))
    p.add_argument("--golden-dir", default=str(REPO / "tests" / "fixtures" / "golden"))
    p.add_argument("--train-minutes", type=float, default=0.0, help="0 = random init (a parity fixture)")
    p.set_defaults(run=_goldens)

    args = parser.parse_args(argv)
    args.run(args)


if __name__ == "__main__":
    main()
