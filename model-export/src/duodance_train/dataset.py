"""The DuoDance salsa dataset: build it with one command, load it with one call.

Build (from ``model-export/``)::

    .venv/bin/python -m duodance_train.dataset build            # full, ~minutes
    .venv/bin/python -m duodance_train.dataset build --tiny     # 2 takes, 2 tempos, synthetic only

writes ``data/build/duodance-salsa-v1.npz`` (``-tiny`` in the name for the tiny build), its JSON
index with sha256 checksums (the npz and every audio file), ``data/skeleton.json``,
``data/DATASET_CARD.md`` and ``data/contact_sheet.png`` (the tiny build writes the card and sheet
into the build directory, so it never overwrites the committed ones). Audio features come from
``target/release/duodance features`` on the exact audio of each pair; ``--skip-features`` builds
without them (the loader then returns empty feature dicts) while that binary is not ready.

Loader API (for the trainer)::

    from duodance_train.dataset import load_dataset
    from duodance_train.representation import canonicalize, mirror_pair, swap_dancers
    data = load_dataset("data/build/duodance-salsa-v1.npz")
    for pair in data.split("train"):
        pair.motion          # float32 [T, 524], 30 fps, world frame, lead | follow, not normalised,
                             # not canonicalised: crop windows, then canonicalize(window, 0)
        pair.features        # {"baseline": [T, 35], "mel": [T, 80], "rhythm": [T, 8]} float32,
                             # frame i ↔ t = i / 30 s of the pair's audio, cropped to T
        pair.music_beats_s   # the music's beats (s): exact for synthetic music, tracked for real
        pair.dance_beats_s, pair.dance_counts  # the beats the dancers step on, with counts 1…8
        pair.tempo_bpm       # the music's tempo; pair.take, pair.split ("train" | "test"),
        pair.source          # "synthetic" | "real" | "stretched"; pair.audio (file name), pair.warp_ratio

Augmentation: :class:`Augmentation` flags, applied per window before canonicalising
(``window = Augmentation(mirror=True).apply(window, rng)``): mirroring
(:func:`representation.mirror_pair`: left/right swap of joints and x → −x) and dancer-order swap
(:func:`representation.swap_dancers`), each with probability 1/2 when on. Both are off by
default: a mirrored salsa starts on the wrong foot, and swapping makes the lead slot follow.
Tempo warps are built in: every take appears at several tempos, each the dance tempo of its
music by :func:`pairing.dance_tempo` ([100, 200) bpm; warp ratios 0.5–1.33), see :mod:`pairing`.

Splits are by take and by audio (:mod:`dataset_build`): the test takes never appear in training;
synthetic pieces of the two splits use different seeds and tempos (test tempos lie between training
tempos), and the real tracks are split by piece (the two encodings of moo-moo-boogie stay together).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import audio_cli
from .cmu_salsa import DEFAULT_DATA_DIR, TAKES, take_pair_motion
from .representation import mirror_pair, swap_dancers
from .skeleton import write_skeleton_json

DATASET_NAME = "duodance-salsa"
FORMAT_VERSION = 1
MODEL_EXPORT = Path(__file__).resolve().parents[2]
DEFAULT_OUT = MODEL_EXPORT / "data" / "build"


class DatasetError(ValueError):
    """A dataset file is missing, corrupt (checksum) or of another format version."""


@dataclass(frozen=True)
class Augmentation:
    """Which random augmentations a trainer applies to each ``[T, 524]`` window (p = 1/2 each)."""

    mirror: bool = False
    swap_dancers: bool = False

    def apply(self, window: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        if self.mirror and rng.random() < 0.5:
            window = mirror_pair(window)
        if self.swap_dancers and rng.random() < 0.5:
            window = swap_dancers(window)
        return window


@dataclass
class Pair:
    """One motion–music pair (see the module docstring for the fields' meaning)."""

    motion: np.ndarray
    features: dict[str, np.ndarray]
    music_beats_s: np.ndarray
    dance_beats_s: np.ndarray
    dance_counts: np.ndarray
    tempo_bpm: float
    take: str
    split: str
    source: str
    audio: str
    warp_ratio: float
    beat_multiplier: float


@dataclass
class Dataset:
    pairs: list[Pair]
    index: dict = field(default_factory=dict)

    def split(self, name: str) -> list[Pair]:
        return [p for p in self.pairs if p.split == name]


def sha256_of(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def load_dataset(path: str | Path, verify: bool = True) -> Dataset:
    """Load a built dataset (the ``.npz``; its ``.json`` index must sit beside it)."""
    path = Path(path)
    index_path = path.with_suffix(".json")
    if not path.exists() or not index_path.exists():
        raise DatasetError(f"{path} or {index_path} is missing: run `python -m duodance_train.dataset build`")
    index = json.loads(index_path.read_text())
    if index.get("format_version") != FORMAT_VERSION:
        raise DatasetError(f"{index_path}: format version {index.get('format_version')}, expected {FORMAT_VERSION}")
    if verify and sha256_of(path) != index["npz_sha256"]:
        raise DatasetError(f"{path}: sha256 differs from {index_path}")
    arrays = np.load(path)
    pairs = []
    for entry in index["pairs"]:
        frames = entry["frames"]
        features = {name: arrays[f"features__{entry['audio_id']}__{name}"][:frames] for name in entry["feature_sets"]}
        pairs.append(Pair(
            motion=arrays[f"motion__{entry['id']}"],
            features=features,
            music_beats_s=np.asarray(entry["music_beats_s"]),
            dance_beats_s=np.asarray(entry["dance_beats_s"]),
            dance_counts=np.asarray(entry["dance_counts"]),
            tempo_bpm=entry["tempo_bpm"], take=entry["take"], split=entry["split"], source=entry["source"],
            audio=entry["audio"], warp_ratio=entry["warp_ratio"], beat_multiplier=entry["beat_multiplier"],
        ))
    return Dataset(pairs, index)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m duodance_train.dataset", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    b = sub.add_parser("build", help="build the dataset, its index, card and contact sheet")
    b.add_argument("--tiny", action="store_true", help="2 takes, 3 tempos, synthetic only (for tests/CI)")
    b.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output directory (default data/build)")
    b.add_argument("--skip-features", action="store_true", help="do not call `duodance features`")
    b.add_argument("--binary", type=Path, default=audio_cli.DEFAULT_BINARY, help="the duodance release binary")
    b.add_argument("--data-dir", type=Path, default=DEFAULT_DATA_DIR, help="the CMU salsa BVH directory")
    b.add_argument("--no-card", action="store_true", help="skip the dataset card and contact sheet")
    k = sub.add_parser("skeleton", help="write only skeleton.json (rest offsets of both dancers)")
    k.add_argument("--out", type=Path, default=MODEL_EXPORT / "data" / "skeleton.json")
    k.add_argument("--data-dir", type=Path, default=DEFAULT_DATA_DIR, help="the CMU salsa BVH directory")
    args = parser.parse_args(argv)
    if args.command == "skeleton":
        _, dancers = take_pair_motion(TAKES[0], args.data_dir)
        write_skeleton_json(args.out, {role: d.offsets for role, d in dancers.items()})
        return 0
    from .dataset_build import BuildConfig, build
    from .dataset_card import write_card_and_sheet

    make = BuildConfig.tiny if args.tiny else BuildConfig.full
    config = make(with_features=not args.skip_features, binary=args.binary, data_dir=args.data_dir, out_dir=args.out)
    try:
        npz_path = build(config)
    except (audio_cli.AudioCliError, DatasetError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    if not args.no_card:
        official = args.out == DEFAULT_OUT and not args.tiny
        target = MODEL_EXPORT / "data" if official else args.out
        write_card_and_sheet(npz_path, target, config)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
