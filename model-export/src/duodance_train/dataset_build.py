"""Building the salsa dataset: splits, music per take, warping, features, the versioned file.

Run through ``python -m duodance_train.dataset build`` (see :mod:`dataset` for outputs and the
loader). One :class:`_Builder` walks the takes of each split; for every take it pairs the
synthetic pieces (made for that take at each tempo of its split) and the split's real tracks,
warps the motion onto each (:mod:`pairing`), and finally asks ``duodance features`` for each
piece once (pairs of one real track share its features) and crops motion and features to one
length. The training split's real tracks are also time-stretched, pitch kept, to music tempi
they leave empty (:func:`_stretched_audio`), each stretched piece paired with a few takes.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import audio_cli
from .cmu_salsa import (
    CAPTURE_FPS, DEFAULT_DATA_DIR, HAND_HOLD_M, TAKES, RetargetedDancer, amc_closest_hands, take_pair_motion,
)
from .constants import CMU_ACKNOWLEDGMENT, DIMS_PER_DANCER, FPS, PAIR_DIMS
from .dataset import DATASET_NAME, DEFAULT_OUT, FORMAT_VERSION, MODEL_EXPORT, sha256_of
from .kinematic_beats import BeatGrid, beat_grid
from .pairing import PairingError, beat_alignment, choose_multiplier, plan_warp, warp_pair
from .representation import fk_positions, positions_of
from .skeleton import write_skeleton_json
from .stretch import stretch_file
from .synth_music import synthesize, write_wav

DEFAULT_MUSIC_DIR = DEFAULT_DATA_DIR.parents[1] / "music" / "tracks"

TEST_TAKES = ("06", "14")  # as in the tempo prototype: one 164 bpm take, one 169 bpm take
# Music tempi of the synthetic pieces: 60–200 bpm and a little beyond, danced by
# pairing.dance_tempo's rule (double time below 100).
TRAIN_TEMPOS = (65, 75, 85, 95, 105, 115, 125, 140, 155, 170, 185, 195, 215)
TEST_TEMPOS = (72, 88, 110, 122, 132, 147, 162, 177, 192)  # between the training tempos: unseen music
# Real training tracks stretched to every one of these music tempi that lies within
# STRETCH_RATE_RANGE of the track's own (further, the phase vocoder smears the attacks), skipping
# targets within STRETCH_MIN_CHANGE of it. Each stretched piece is paired with STRETCH_TAKES of the
# split's takes, rotating, so the stretched music adds tempo coverage without multiplying the data.
STRETCH_TARGETS_BPM = tuple(range(65, 200, 10))
STRETCH_RATE_RANGE = (0.75, 1.33)
STRETCH_MIN_CHANGE = 0.03
STRETCH_TAKES = 4
# A pair whose warped motion steps on fewer of its dance beats than this is refused: the warp and
# the music's beats disagree (on the 8-s latin guitar slowed to 0.56 only 3 of 11 beats matched).
MIN_BEAT_ALIGNMENT = 0.7
SYNTH_VARIANTS = {"train": 1, "test": 1}  # pieces (timbre draws) per take and tempo
SEED_BASE = {"train": 1_000, "test": 900_000}  # disjoint seed ranges: no piece in both splits
TRACKS = {
    "train": ("medium_pangzero_UPiPang.mp3", "short_8s_latin_lmms_latin-guitar03.ogg",
              "slow_frozen-bubble_introzik_44k_s24_45s.flac", "slow_22k_mono_alienblaster_playon.wav",
              "swing_openmsx_moo-moo-boogie_48k_30s.wav", "swing_openmsx_moo-moo-boogie_aac_30s.m4a"),
    "test": ("fast_mono_mu-cade_mcd1.ogg", "slow_lmms_alf42red-mauiwowi_48k_60s.ogg",
             "short_6s_22k_mono_chromium-bsu_music-game.wav", "short_7s_u8_11k_mono_pygame_house-lo.wav",
             "waltz34_openmsx_boogi-marabi_48k.flac"),
}
TRACK_LICENSES = {  # ../shared/music/README.md
    "fast_mono_mu-cade_mcd1.ogg": "BSD-2 (Kenta Cho), mu-cade-data 0.11",
    "medium_pangzero_UPiPang.mp3": "GPL-2+, pangzero 1.4.1",
    "short_6s_22k_mono_chromium-bsu_music-game.wav": "Expat, chromium-bsu-data 0.9.16",
    "short_7s_u8_11k_mono_pygame_house-lo.wav": "LGPL, pygame 2.6.1",
    "short_8s_latin_lmms_latin-guitar03.ogg": "GPL-2+, lmms-common 1.2.2",
    "slow_22k_mono_alienblaster_playon.wav": "GPL-2+, alienblaster-data 1.1.0",
    "slow_frozen-bubble_introzik_44k_s24_45s.flac": "GPL-2, frozen-bubble-data 2.212",
    "slow_lmms_alf42red-mauiwowi_48k_60s.ogg": "CC-BY-SA-3.0 (Armin Heller), lmms-common",
    "swing_openmsx_moo-moo-boogie_48k_30s.wav": "GPL-2, openttd-openmsx 0.4.2 + timgm6mb-soundfont",
    "swing_openmsx_moo-moo-boogie_aac_30s.m4a": "GPL-2, openttd-openmsx 0.4.2 + timgm6mb-soundfont",
    "waltz34_openmsx_boogi-marabi_48k.flac": "GPL-2, openttd-openmsx + timgm6mb-soundfont",
}
SYNTH_LEAD_IN = 0.9  # music time 0 maps to 10% of the way to the first count-1 beat


@dataclass
class BuildConfig:
    """What to build: takes, synthetic tempos and real tracks per split, and where things are."""

    takes: dict[str, tuple[str, ...]]
    tempos: dict[str, tuple[int, ...]]
    tracks: dict[str, tuple[str, ...]]
    stretch_bpm: tuple[int, ...] = ()  # music tempi the training tracks are stretched to (STRETCH_TARGETS_BPM)
    with_features: bool = True
    binary: Path = audio_cli.DEFAULT_BINARY
    data_dir: Path = DEFAULT_DATA_DIR
    music_dir: Path = DEFAULT_MUSIC_DIR
    out_dir: Path = DEFAULT_OUT
    name: str = f"{DATASET_NAME}-v{FORMAT_VERSION}"

    @classmethod
    def full(cls, **overrides) -> "BuildConfig":
        train = tuple(t for t in TAKES if t not in TEST_TAKES)
        return cls({"train": train, "test": TEST_TAKES}, {"train": TRAIN_TEMPOS, "test": TEST_TEMPOS},
                   dict(TRACKS), STRETCH_TARGETS_BPM, **overrides)

    @classmethod
    def tiny(cls, **overrides) -> "BuildConfig":
        return cls({"train": ("10",), "test": ("06",)}, {"train": (150, 185), "test": (162,)},
                   {"train": (), "test": ()}, name=f"{DATASET_NAME}-v{FORMAT_VERSION}-tiny", **overrides)


@dataclass
class _Audio:
    """One piece of music as used by one or more pairs."""

    audio_id: str
    path: Path
    source: str  # "synthetic" | "real" | "stretched" (a real track time-stretched by this build)
    split: str
    tempo_bpm: float
    beats_s: np.ndarray
    counts: np.ndarray | None  # known for synthetic music; None: the first tracked beat is count 1
    duration_s: float
    license: str
    details: dict

    def summary(self) -> dict:
        return {"file": self.path.name, "sha256": sha256_of(self.path), "source": self.source, "split": self.split,
                "tempo_bpm": round(self.tempo_bpm, 3), "duration_s": round(self.duration_s, 3),
                "license": self.license, **self.details}


def _log(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def _synthetic_audio(take: str, grid: BeatGrid, motion_frames: int, tempo: int, seed: int, split: str,
                     out: Path) -> _Audio:
    """A piece made for a take: its count 1 lands near the take's first count-1 beat."""
    ratio = tempo * choose_multiplier(tempo, grid.tempo_bpm) / grid.tempo_bpm
    first_one = grid.beat_frames[np.nonzero(grid.counts == 1)[0][0]]
    first_beat_s = SYNTH_LEAD_IN * first_one / FPS / ratio
    duration_s = first_beat_s + (motion_frames - first_one) / FPS / ratio
    piece = synthesize(tempo, duration_s, seed, first_beat_s=first_beat_s, first_count=1)
    path = out / f"synth_{split}_take{take}_{tempo}bpm_seed{seed}.wav"
    write_wav(path, piece.samples)
    return _Audio(path.stem, path, "synthetic", split, float(tempo), piece.beats_s, piece.counts, piece.duration_s,
                  "generated by duodance_train.synth_music (this project's licence)",
                  {"seed": seed, "instruments": piece.instruments})


def _real_audio(track: str, split: str, config: BuildConfig) -> _Audio:
    path = config.music_dir / track
    tracked = audio_cli.beats(path, config.binary)
    return _Audio(Path(track).stem, path, "real", split, tracked["tempo_bpm"], np.asarray(tracked["beats_s"]), None,
                  tracked["duration_s"], TRACK_LICENSES.get(track, "see ../shared/music/README.md"),
                  {"warnings": tracked.get("warnings", [])})


def _stretched_audio(original: _Audio, target_bpm: int, out: Path) -> _Audio:
    """``original`` time-stretched to ``target_bpm`` with its pitch kept (:func:`stretch.stretch_file`),
    its beats the original's mapped through the stretch."""
    speed = target_bpm / original.tempo_bpm
    path = out / f"stretch_{original.path.stem}_{target_bpm}bpm.wav"
    duration_s = stretch_file(original.path, speed, path)
    return _Audio(path.stem, path, "stretched", original.split, original.tempo_bpm * speed, original.beats_s / speed,
                  None, duration_s, original.license,
                  {"stretched_from": original.path.name, "speed": round(speed, 4), "target_bpm": target_bpm})


def _hand_holding(data_dir: Path) -> dict:
    """The README's hand-holding check on the original skeletons of trial 12 (for the card)."""
    held = amc_closest_hands(data_dir)
    shifted = amc_closest_hands(data_dir, follow_shift_frames=2 * CAPTURE_FPS)
    return {"frames_within_15cm": round(float(np.mean(held < HAND_HOLD_M)), 3),
            "median_m": round(float(np.median(held)), 3),
            "follower_shifted_2s_within_15cm": round(float(np.mean(shifted < HAND_HOLD_M)), 3)}


def _take_summary(split: str, pair_motion: np.ndarray, dancers: dict[str, RetargetedDancer], grid: BeatGrid) -> dict:
    """Per-take facts for the index and the card (tempo, contrasts, README checks, FK error)."""
    roots = dancers["lead"].positions[:, 0] - dancers["follow"].positions[:, 0]
    fk_error = max(
        np.linalg.norm(fk_positions(pair_motion[:, k:k + DIMS_PER_DANCER], dancers[role].offsets)
                       - positions_of(pair_motion[:, k:k + DIMS_PER_DANCER]), axis=-1).max()
        for k, role in ((0, "lead"), (DIMS_PER_DANCER, "follow")))
    return {
        "split": split, "frames": len(pair_motion), "tempo_bpm": round(grid.tempo_bpm, 2),
        "beats": len(grid.beat_frames), "pause_contrast": round(grid.pause_contrast, 3),
        "left_right_contrast": round(grid.left_right_contrast, 3),
        "floor_shift_m": {r: round(d.floor_shift_m, 4) for r, d in dancers.items()},
        "median_root_distance_m": round(float(np.median(np.linalg.norm(roots[:, [0, 2]], axis=1))), 3),
        "fk_max_error_m": float(f"{fk_error:.2e}"),
        "repaired_lead_frames_60fps": dancers["lead"].repaired_60fps,
    }


@dataclass
class _Builder:
    """The growing dataset: arrays for the npz, pair and audio records for the index."""

    config: BuildConfig
    audio_dir: Path
    arrays: dict[str, np.ndarray] = field(default_factory=dict)
    pairs: list[dict] = field(default_factory=list)
    audios: dict[str, _Audio] = field(default_factory=dict)
    takes: dict[str, dict] = field(default_factory=dict)
    offsets: dict[str, np.ndarray] = field(default_factory=dict)
    refused: list[str] = field(default_factory=list)

    def real_tracks(self) -> dict[str, list[_Audio]]:
        """Each split's tracks with their tracked beats; unreadable ones are refused, not fatal."""
        real = {split: [] for split in self.config.tracks}
        for split, tracks in self.config.tracks.items():
            for track in tracks:
                if not self.config.with_features:  # no binary: no beats either
                    self.refused.append(f"track {track}: skipped with --skip-features")
                    continue
                try:
                    real[split].append(_real_audio(track, split, self.config))
                except audio_cli.AudioCliError as exc:
                    self.refused.append(f"track {track}: {exc}")
        return real

    def stretched_tracks(self, originals: list[_Audio]) -> list[_Audio]:
        """The training tracks stretched to the config's ``stretch_bpm``; unreadable ones are
        refused, not fatal. MP4/M4A tracks are skipped: the stretch reads audio with soundfile,
        which has no MP4 demuxer (the one training M4A is the WAV's own encoding)."""
        pieces = []
        for original in originals:
            if original.path.suffix.lower() in (".m4a", ".mp4"):
                continue
            for target in self.config.stretch_bpm:
                speed = target / original.tempo_bpm
                if not STRETCH_RATE_RANGE[0] <= speed <= STRETCH_RATE_RANGE[1] or abs(speed - 1) < STRETCH_MIN_CHANGE:
                    continue
                try:
                    pieces.append(_stretched_audio(original, target, self.audio_dir))
                except (OSError, RuntimeError) as exc:
                    self.refused.append(f"track {original.path.name} stretched to {target} bpm: {exc}")
        return pieces

    def add_take(self, take: str, split: str, real: list[_Audio]) -> None:
        pair_motion, dancers = take_pair_motion(take, self.config.data_dir)
        for role, dancer in dancers.items():
            self.offsets.setdefault(role, dancer.offsets)
        grid = beat_grid(dancers["lead"].positions, dancers["follow"].positions)
        self.takes[take] = _take_summary(split, pair_motion, dancers, grid)
        pieces = list(real)
        for tempo in self.config.tempos[split]:
            try:
                choose_multiplier(tempo, grid.tempo_bpm)
            except PairingError as exc:
                self.refused.append(f"take {take}, synthetic {tempo} bpm: {exc}")
                continue
            for variant in range(SYNTH_VARIANTS[split]):
                seed = SEED_BASE[split] + 10_000 * TAKES.index(take) + 10 * tempo + variant
                pieces.append(_synthetic_audio(take, grid, len(pair_motion), tempo, seed, split, self.audio_dir))
        for audio in pieces:
            try:
                warp = plan_warp(grid, len(pair_motion), audio.beats_s, audio.duration_s, audio.counts)
            except PairingError as exc:
                self.refused.append(f"take {take}, {audio.path.name}: {exc}")
                continue
            motion = warp_pair(dancers, warp)
            alignment = beat_alignment(motion, warp)
            if alignment < MIN_BEAT_ALIGNMENT:
                self.refused.append(f"take {take}, {audio.path.name}: beat alignment {alignment:.2f} "
                                    f"< {MIN_BEAT_ALIGNMENT} at warp ratio {warp.ratio:.2f}")
                continue
            self.audios.setdefault(audio.audio_id, audio)
            pair_id = f"p{len(self.pairs):04d}"
            self.arrays[f"motion__{pair_id}"] = motion
            self.pairs.append({
                "id": pair_id, "take": take, "split": split, "source": audio.source, "audio": audio.path.name,
                "audio_id": audio.audio_id, "frames": len(motion), "tempo_bpm": round(audio.tempo_bpm, 3),
                "warp_ratio": round(warp.ratio, 4), "beat_multiplier": warp.beat_multiplier,
                "music_beats_s": np.round(audio.beats_s, 5).tolist(),
                "dance_beats_s": np.round(warp.dance_beats_s, 5).tolist(),
                "dance_counts": warp.dance_counts.tolist(), "feature_sets": [],
                "beat_alignment": round(alignment, 3),
            })

    def add_features(self) -> None:
        """``duodance features`` once per piece; motion and features cropped to one length."""
        for audio in list(self.audios.values()):
            try:
                features = {name: audio_cli.features(audio.path, name, self.audio_dir / f"{audio.audio_id}.{name}.npy",
                                                     self.config.binary) for name in audio_cli.BASE_SETS}
            except audio_cli.AudioCliError as exc:
                if audio.source == "synthetic":
                    raise  # our own WAV failing is a bug, not a bad song
                self.refused.append(f"track {audio.path.name}: {exc}")
                self.drop_audio(audio.audio_id)
                continue
            if audio.source == "synthetic":  # what the tracker hears in music whose beats we know
                audio.details["tracked_tempo_bpm"] = round(audio_cli.beats(audio.path, self.config.binary)["tempo_bpm"], 2)
            frames = min(len(f) for f in features.values())
            for name, array in features.items():
                self.arrays[f"features__{audio.audio_id}__{name}"] = array
            for pair in self.pairs:
                if pair["audio_id"] == audio.audio_id:
                    pair["frames"] = min(pair["frames"], frames)
                    pair["feature_sets"] = list(audio_cli.BASE_SETS)
                    key = f"motion__{pair['id']}"
                    self.arrays[key] = self.arrays[key][:pair["frames"]]

    def drop_audio(self, audio_id: str) -> None:
        for pair in [p for p in self.pairs if p["audio_id"] == audio_id]:
            del self.arrays[f"motion__{pair['id']}"]
        self.pairs = [p for p in self.pairs if p["audio_id"] != audio_id]
        del self.audios[audio_id]

    def write(self, started: float) -> Path:
        out = Path(self.config.out_dir)
        npz_path = out / f"{self.config.name}.npz"
        np.savez(npz_path, **self.arrays)
        official = self.config.out_dir == DEFAULT_OUT
        skeleton_path = MODEL_EXPORT / "data" / "skeleton.json" if official else out / "skeleton.json"
        write_skeleton_json(skeleton_path, self.offsets)
        index = {
            "name": self.config.name, "format_version": FORMAT_VERSION, "fps": FPS, "pair_dims": PAIR_DIMS,
            "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "build_seconds": round(time.time() - started, 1),
            "npz": npz_path.name, "npz_sha256": sha256_of(npz_path), "skeleton": skeleton_path.name,
            "test_takes": list(self.config.takes["test"]), "takes": self.takes,
            "audio": {key: audio.summary() for key, audio in self.audios.items()},
            "amc_take12_hands": _hand_holding(self.config.data_dir),
            "features_binary": ({"file": str(self.config.binary), "sha256": sha256_of(self.config.binary),
                                 "version": audio_cli.version(self.config.binary)} if self.config.with_features else None),
            "pairs": self.pairs, "refused": self.refused, "acknowledgment": CMU_ACKNOWLEDGMENT,
        }
        npz_path.with_suffix(".json").write_text(json.dumps(index, indent=1) + "\n")
        return npz_path


def build(config: BuildConfig) -> Path:
    """Build the dataset; returns the ``.npz`` path (its ``.json`` index beside it). Progress: stderr."""
    started = time.time()
    audio_dir = Path(config.out_dir) / "audio"
    audio_dir.mkdir(parents=True, exist_ok=True)
    for stale in [*audio_dir.glob("synth_*.wav"), *audio_dir.glob("stretch_*.wav"),
                  *audio_dir.glob("*.npy")]:  # this build's own outputs
        stale.unlink()
    if config.with_features and not audio_cli.available(config.binary):
        raise audio_cli.AudioCliError(
            f"{config.binary} has no working `features` subcommand yet; build it "
            "(`cargo build --release -p duodance`) or pass --skip-features")
    builder = _Builder(config, audio_dir)
    real = builder.real_tracks()
    stretched = builder.stretched_tracks(real.get("train", []))
    _log(f"{len(stretched)} stretched pieces: {time.time() - started:.0f} s")
    train_takes = config.takes.get("train", ())
    for split, takes in config.takes.items():
        for take in takes:
            mine = [piece for k, piece in enumerate(stretched) if split == "train" and take in
                    {train_takes[(k * STRETCH_TAKES + i) % len(train_takes)] for i in range(STRETCH_TAKES)}]
            builder.add_take(take, split, real[split] + mine)
            _log(f"take {take} ({split}): {sum(p['take'] == take for p in builder.pairs)} pairs, "
                 f"{time.time() - started:.0f} s")
    if config.with_features:
        builder.add_features()
        _log(f"features of {len(builder.audios)} pieces: {time.time() - started:.0f} s")
    npz_path = builder.write(started)
    _log(f"wrote {npz_path} ({npz_path.stat().st_size / 1e6:.1f} MB, {len(builder.pairs)} pairs) "
         f"in {time.time() - started:.0f} s")
    return npz_path
