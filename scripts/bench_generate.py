#!/usr/bin/env python3
"""End-to-end generation benchmark: `duodance generate` (Rust, ONNX Runtime) against the Python
reference sampler (model-export `sampler.py`) with the same model, on the same songs, in one run.
Prints a Markdown table (wall time, real-time factor, peak RSS) for benchmarks/inference.md.

    cargo build --release -p duodance
    OMP_NUM_THREADS=1 model-export/.venv/bin/python scripts/bench_generate.py [--model-dir DIR] [--seconds 30,180] [--threads 1]
        [--reference-model-dir DIR --checkpoint CKPT]

Songs are synthetic (a 120 bpm click track over a chord, 44.1 kHz stereo WAV), so decoding and
resampling are part of the Rust figure. The Python side is timed from the same audio features
(computed by `duodance features`, as training does) to the assembled world motion, with (a) the
ONNX graph through onnxruntime and (b) PyTorch eager: the weights come from `--checkpoint` (the
training checkpoint the model was exported from, e.g. model-export/checkpoints/salsa-mel-rhythm.pt)
or, for the tiny-test fixture, are rebuilt from its seed; either way the torch network is checked
against the ONNX graph before it is timed. `--reference-model-dir` gives the Python rows another
model than the Rust row (a guidance-distilled model against its guided teacher: the same dance
settings, half the network rows); `--checkpoint` is then the reference's. Peak RSS:
`/usr/bin/time -f %M` per process.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
BINARY = ROOT / "target" / "release" / "duodance"
PYTHON = ROOT / "model-export" / ".venv" / "bin" / "python"

# Runs inside a child process so its peak RSS is its own.
# argv: model_dir features.npy engine threads seed [checkpoint.pt]
PYTHON_REFERENCE = r"""
import sys, time, json
import numpy as np, torch
from pathlib import Path
from duodance_train.sampler import EarlyGuidance, ModelDir, sample_song, seeded_noise, window_count, torch_denoiser
model_dir, features_path, engine, threads, seed = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]), int(sys.argv[5])
torch.set_num_threads(threads)
model = ModelDir.open(Path(model_dir), threads=threads)
denoiser = model.denoiser
if engine == "torch":
    manifest = model.manifest
    if len(sys.argv) > 6:
        from duodance_train.train import TrainState
        state = TrainState.load(Path(sys.argv[6]))
        nets = [state.exported_weights()[0], state.model]  # the model shipped the EMA or (--raw-weights) the last step
    else:
        from duodance_train.model import DuetDenoiser
        from duodance_train.presets import get_preset
        from duodance_train.constants import feature_dims
        from duodance_train.goldens import SEED
        torch.manual_seed(SEED)
        nets = [DuetDenoiser(get_preset(manifest["training"]["preset"]), feature_dims(manifest["features"]["set"]))]
    x_t, timestep = np.random.default_rng(0).standard_normal((2, 150, 524)).astype(np.float32), np.array([500, 10])
    audio, mask = np.zeros((2, 150, manifest["features"]["dims"]), np.float32), np.array([1.0, 0.0], np.float32)
    through = lambda d: d.denoise(x_t, timestep, d.encode_audio(audio, mask))
    mismatches = [float(np.abs(through(torch_denoiser(net)) - through(model.denoiser)).max()) for net in nets]
    if min(mismatches) > 1e-3:
        raise SystemExit(f"the torch weights differ from the ONNX graph (max |diff| {min(mismatches)})")
    denoiser = torch_denoiser(nets[mismatches.index(min(mismatches))])
features = np.load(features_path)
s = manifest_sampler = model.manifest["sampler"]
start = time.perf_counter()
noise, step_noise = seeded_noise(seed, window_count(len(features)), s["steps"], s["eta"])
result = sample_song(denoiser, features, model.normalizer, model.alphas_cumprod, steps=s["steps"], guidance=s["guidance"],
                     eta=s["eta"], noise=noise, step_noise=step_noise, max_batch=16,
                     early_guidance=EarlyGuidance(**s["early_guidance"]) if s.get("early_guidance") else None)
print(json.dumps({"sample_s": time.perf_counter() - start, "frames": len(result.motion)}))
"""


def synthetic_song(path: Path, seconds: float, rate: int = 44_100) -> None:
    import soundfile

    t = np.arange(int(seconds * rate)) / rate
    chord = sum(0.08 * np.sin(2 * np.pi * f * t) for f in (220.0, 277.2, 329.6))
    click = (np.mod(t, 0.5) < 0.01) * 0.5 * np.sin(2 * np.pi * 2000 * t)
    mono = (chord + click).astype(np.float32)
    soundfile.write(path, np.stack([mono, mono], axis=1), rate, subtype="PCM_16")


def timed(command: list[str], env: dict | None = None) -> tuple[float, int, str]:
    """(wall seconds, peak RSS MiB, stdout) of one process under /usr/bin/time."""
    full = ["/usr/bin/time", "-f", "TIME %e %M"] + command
    done = subprocess.run(full, capture_output=True, text=True, env=env, check=False)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed:\n{done.stderr[-2000:]}")
    line = [l for l in done.stderr.splitlines() if l.startswith("TIME ")][-1]
    wall, rss_kib = line.split()[1:]
    return float(wall), int(rss_kib) // 1024, done.stdout


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model-dir", type=Path, default=ROOT / "tests" / "fixtures" / "models" / "tiny-test")
    parser.add_argument("--seconds", default="30,180")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--no-torch", action="store_true", help="skip the PyTorch eager reference")
    parser.add_argument("--reference-model-dir", type=Path, default=None,
                        help="the model of the Python rows (default: --model-dir)")
    parser.add_argument("--checkpoint", type=Path, default=None,
                        help="training checkpoint of the Python rows' model, for the PyTorch eager row (default: rebuild the tiny fixture from its seed)")
    args = parser.parse_args()
    reference_dir = args.reference_model_dir or args.model_dir
    feature_set = None
    for role, model_dir in (("Rust", args.model_dir), ("Python", reference_dir)):
        manifest = json.loads((model_dir / "manifest.json").read_text())
        if feature_set not in (None, manifest["features"]["set"]):
            raise SystemExit("--reference-model-dir must take the same feature set as --model-dir")
        feature_set = manifest["features"]["set"]
        print(f"{role} rows: model {manifest['name']} ({manifest['version']}), steps {manifest['sampler']['steps']}, "
              f"guidance {manifest['sampler']['guidance']}, early guidance {manifest['sampler'].get('early_guidance')}, "
              f"eta {manifest['sampler']['eta']}")
    print(f"{args.threads} thread(s), load average before: {os.getloadavg()[0]:.1f}")
    print()
    print("| song | implementation | wall s | RTF (song s / wall s) | peak RSS MiB |")
    print("|---|---|---|---|---|")
    env = dict(os.environ, OMP_NUM_THREADS=str(args.threads), PYTHONPATH=str(ROOT / "model-export" / "src"))
    with tempfile.TemporaryDirectory() as tmp:
        for seconds in [float(s) for s in args.seconds.split(",")]:
            song = Path(tmp) / f"song_{seconds:.0f}s.wav"
            synthetic_song(song, seconds)
            wall, rss, _ = timed([str(BINARY), "generate", str(song), "--out", str(Path(tmp) / "dance.json"),
                                  "--models-dir", str(args.model_dir.parent), "--model", args.model_dir.name,
                                  "--seed", str(args.seed), "--threads", str(args.threads)], env)
            print(f"| {seconds:.0f} s | Rust `duodance generate` (decode → features → sample → decode → JSON) | {wall:.2f} | {seconds / wall:.2f} | {rss} |", flush=True)
            features = Path(tmp) / "features.npy"
            subprocess.run([str(BINARY), "features", str(song), "--set", feature_set, "--out", str(features)], check=True)
            engines = ["onnxruntime"] + ([] if args.no_torch else ["torch"])
            for engine in engines:
                checkpoint = [str(args.checkpoint)] if engine == "torch" and args.checkpoint else []
                wall, rss, out = timed([str(PYTHON), "-c", PYTHON_REFERENCE, str(reference_dir), str(features), engine,
                                        str(args.threads), str(args.seed), *checkpoint], env)
                sample_s = json.loads(out.strip().splitlines()[-1])["sample_s"]
                print(f"| {seconds:.0f} s | Python reference sampler, {engine} (sampling only: {sample_s:.2f} s) | {wall:.2f} | {seconds / sample_s:.2f} (sampling) | {rss} |", flush=True)
    print()
    print(f"load average after: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    sys.exit(main())
