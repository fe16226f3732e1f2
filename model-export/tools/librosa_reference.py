"""librosa 0.11 reference for the Rust audio front end (server/crates/audio).

Parity is about the *features*, not the decoders or resamplers: the Rust CLI decodes each track and
dumps its mono 15,360 Hz samples (`duodance features ... --dump-samples`), and librosa computes its
features and beats on exactly those samples. The results are written as small golden files under
`tests/fixtures/audio/librosa/<track>/`, which `server/crates/audio/tests/librosa_parity.rs` compares:

    mel.npy          float16 [frames / stride, 80]  power_to_db(melspectrogram(n_mels=80)), no top_db
    mfcc.npy         float16 [frames / stride, 20]  feature.mfcc(n_mfcc=20)
    chroma_cens.npy  float16 [frames / stride, 12]  feature.chroma_cens()
    onset_env.npy    float16 [frames]               onset.onset_strength()
    reference.json   tempo, beats, onset peaks, frame count, stride, estimated tuning, versions

Every call uses librosa's defaults apart from sr=15360 and hop_length=512 (EDGE's definition).

Usage (from the repository root, after `cargo build --release -p duodance`):
    OMP_NUM_THREADS=1 model-export/.venv/bin/python model-export/tools/librosa_reference.py
    OMP_NUM_THREADS=1 model-export/.venv/bin/python model-export/tools/librosa_reference.py --benchmark

`--benchmark` instead times librosa and the Rust CLI on the same 3-minute clip in the same run and
prints a Markdown table row for benchmarks/audio.md.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import librosa
import numpy as np

SAMPLE_RATE = 15_360  # Hz, docs/contracts.md §1
HOP_LENGTH = 512
N_FFT = 2048
N_MELS_FEATURE = 80
FRAME_STRIDE = 3  # golden matrices keep every 3rd frame (10 per second) to stay small

REPO = Path(__file__).resolve().parents[2]
TRACKS_DIR = REPO.parent / "shared" / "music" / "tracks"
FIXTURES = REPO / "tests" / "fixtures" / "audio" / "librosa"
BINARY = REPO / "target" / "release" / "duodance"

# Spectral goldens (matrices) for a few tracks of different codecs, rates and styles.
SPECTRAL_TRACKS = [
    "swing_openmsx_moo-moo-boogie_48k_30s.wav",
    "short_6s_22k_mono_chromium-bsu_music-game.wav",
    "slow_lmms_alf42red-mauiwowi_48k_60s.ogg",
]
# Beat goldens (small) for every track.
BEAT_TRACKS = sorted(p.name for p in TRACKS_DIR.glob("*") if p.is_file()) if TRACKS_DIR.is_dir() else []


def decode_with_rust(track: Path, binary: Path, workdir: Path) -> np.ndarray:
    """The Rust decoder's mono 15,360 Hz samples of `track` (float32 [n])."""
    samples_path = workdir / "samples.npy"
    subprocess.run(
        [str(binary), "features", str(track), "--set", "mel", "--out", str(workdir / "mel.npy"),
         "--dump-samples", str(samples_path)],
        check=True,
    )
    return np.load(samples_path)


def librosa_features(y: np.ndarray) -> dict[str, np.ndarray]:
    """librosa's definitions of every feature the Rust side reproduces, [frames, dims] each."""
    sr, hop = SAMPLE_RATE, HOP_LENGTH
    mel = librosa.power_to_db(
        librosa.feature.melspectrogram(y=y, sr=sr, n_fft=N_FFT, hop_length=hop, n_mels=N_MELS_FEATURE),
        top_db=None,
    )
    return {
        "mel": mel.T,
        "mfcc": librosa.feature.mfcc(y=y, sr=sr, n_mfcc=20, hop_length=hop).T,
        "chroma_cens": librosa.feature.chroma_cens(y=y, sr=sr, hop_length=hop, n_chroma=12).T,
        "onset_env": librosa.onset.onset_strength(y=y, sr=sr, hop_length=hop),
    }


def librosa_beats(y: np.ndarray, onset_env: np.ndarray) -> dict:
    sr, hop = SAMPLE_RATE, HOP_LENGTH
    tempo, beats = librosa.beat.beat_track(y=y, sr=sr, hop_length=hop)
    onsets = librosa.onset.onset_detect(onset_envelope=onset_env, sr=sr, hop_length=hop)
    return {
        "tempo_bpm": float(np.atleast_1d(tempo)[0]),
        "beat_frames": [int(b) for b in beats],
        "onset_frames": [int(o) for o in onsets],
    }


def write_goldens(binary: Path) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        workdir = Path(tmp)
        for name in BEAT_TRACKS:
            y = decode_with_rust(TRACKS_DIR / name, binary, workdir)
            spectral = name in SPECTRAL_TRACKS
            onset_env = librosa.onset.onset_strength(y=y, sr=SAMPLE_RATE, hop_length=HOP_LENGTH)
            out = FIXTURES / Path(name).stem
            out.mkdir(parents=True, exist_ok=True)
            reference = {
                "source_file": name,
                "librosa_version": librosa.__version__,
                "n_samples": int(len(y)),
                "frames": int(len(onset_env)),
                "frame_stride": FRAME_STRIDE,
                "estimated_tuning_bins": float(librosa.estimate_tuning(y=y, sr=SAMPLE_RATE, bins_per_octave=36)),
                **librosa_beats(y, onset_env),
            }
            if spectral:
                features = librosa_features(y)
                for key in ("mel", "mfcc", "chroma_cens"):
                    np.save(out / f"{key}.npy", np.ascontiguousarray(features[key][::FRAME_STRIDE], dtype=np.float16))
                np.save(out / "onset_env.npy", features["onset_env"].astype(np.float16))
            (out / "reference.json").write_text(json.dumps(reference, indent=1) + "\n")
            print(f"{name}: {reference['frames']} frames, tempo {reference['tempo_bpm']:.1f}, "
                  f"{len(reference['beat_frames'])} beats, spectral={spectral}")


def benchmark(binary: Path, seconds: float, repeats: int) -> None:
    """Times the same features (baseline + mel + rhythm inputs) in librosa and in Rust."""
    with tempfile.TemporaryDirectory() as tmp:
        workdir = Path(tmp)
        # A 3-minute clip: the longest track, repeated, written as a 15,360 Hz float WAV so that
        # both sides start from the same samples and decoding is a negligible part of either.
        import soundfile

        source = decode_with_rust(TRACKS_DIR / "waltz34_openmsx_boogi-marabi_48k.flac", binary, workdir)
        n = int(seconds * SAMPLE_RATE)
        y = np.resize(source, n).astype(np.float32)
        clip = workdir / "clip.wav"
        soundfile.write(clip, y, SAMPLE_RATE, subtype="FLOAT")

        # Warm librosa up first (numba compiles its beat tracker on first use), then take the
        # median of `repeats` runs of each side.
        warm = y[: 10 * SAMPLE_RATE]
        librosa_beats(warm, librosa_features(warm)["onset_env"])
        librosa_times, rust_times = [], []
        for _ in range(repeats):
            start = time.perf_counter()
            features = librosa_features(y)
            librosa_beats(y, features["onset_env"])
            librosa_times.append(time.perf_counter() - start)

            start = time.perf_counter()
            subprocess.run([str(binary), "features", str(clip), "--set", "baseline+mel+rhythm",
                            "--out", str(workdir / "all.npy")], check=True)
            rust_times.append(time.perf_counter() - start)
        librosa_s, rust_s = float(np.median(librosa_times)), float(np.median(rust_times))
        frames = np.load(workdir / "all.npy").shape
        print(f"| {seconds:.0f} s clip, [frames, dims] = {list(frames)} | librosa {librosa_s:.2f} s | "
              f"duodance features {rust_s:.2f} s | {librosa_s / rust_s:.1f}× |")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--binary", type=Path, default=BINARY, help="the duodance binary")
    parser.add_argument("--benchmark", action="store_true", help="time librosa vs Rust instead")
    parser.add_argument("--seconds", type=float, default=180.0, help="benchmark clip length")
    parser.add_argument("--repeats", type=int, default=3, help="benchmark runs per side (median)")
    args = parser.parse_args()
    if not args.binary.exists():
        sys.exit(f"{args.binary} not found: run `cargo build --release -p duodance` first")
    if not TRACKS_DIR.is_dir():
        sys.exit(f"{TRACKS_DIR} not found (the shared music set)")
    if args.benchmark:
        benchmark(args.binary, args.seconds, args.repeats)
    else:
        write_goldens(args.binary)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
