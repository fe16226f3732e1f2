"""The songs of the evaluation and the real clips it scores them against.

- :func:`held_out_songs`: the dataset's held-out test takes on their music, real motion included;
- :func:`unseen_synthetic_songs`: synthesised music at tempos and seeds training never used;
- :func:`training_clips` (the FID reference), :func:`real_test_clips` and :func:`cmu_take_clips`
  (the raw CMU takes on their own beat grids): real motion cut into clips;
- :func:`dance_beats_for`: the beats a couple is expected to step on to a piece of music.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .constants import FPS
from .evaluation_scoring import Clip, EvaluationError, Performance, cut_clips

if TYPE_CHECKING:
    from .dataset import Dataset


@dataclass(frozen=True)
class Song:
    """Music the model dances to.

    features: [F, A] raw features of the model's feature set (as ``duodance features`` writes);
    beats_s: its dance beats, seconds (see :class:`evaluation_scoring.Performance`);
    real_motion: [F, 524] the real couple on this music (held-out takes only, else None);
    music_beats_s: the music's beats the service's beat sync moves the steps onto (the beat
    tracker's of the song's audio; for the dataset's synthetic pieces the synthesizer's, which
    the dataset keeps), or None."""

    name: str
    source: str
    features: np.ndarray
    beats_s: np.ndarray
    real_motion: np.ndarray | None = None
    music_beats_s: np.ndarray | None = None


def trim_song(song: Song, seconds: float) -> Song:
    """The song cut to ``seconds`` (at most ``seconds · FPS + 1`` frames): its features, its beats
    and its real motion."""
    frames = min(len(song.features), int(round(seconds * FPS)) + 1)
    real = song.real_motion[:frames] if song.real_motion is not None else None
    music = song.music_beats_s[song.music_beats_s < frames / FPS] if song.music_beats_s is not None else None
    return Song(song.name, song.source, song.features[:frames],
                song.beats_s[song.beats_s < frames / FPS], real, music)


# Unseen synthetic music: tempos below, inside and between the training tempos (90–180 bpm; the
# dataset's are 125–215 train, 132–207 test) and seeds outside the dataset's ranges (SEED_BASE in
# dataset.py: 1,000… train, 900,000… test), so no piece was heard in training or is a test pair.
UNSEEN_TEMPOS_BPM = (90.0, 108.0, 126.0, 144.0, 162.0, 180.0)
UNSEEN_SEED_BASE = 7_000_000


def held_out_songs(dataset: "Dataset", feature_set: str, max_songs: int,
                   min_seconds: float) -> list[Song]:
    """The test split's pairs (held-out takes on held-out music: synthetic pieces at tempos between
    the training tempos and real test tracks) of at least ``min_seconds``, real motion included,
    at most ``max_songs`` of them spread evenly over the split (source, then tempo order) so every
    tempo region is represented."""
    from .train import compose_features

    pairs = sorted((p for p in dataset.split("test") if len(p.motion) >= min_seconds * FPS),
                   key=lambda p: (p.source, p.tempo_bpm, p.take))
    if not pairs:
        raise EvaluationError(f"the dataset has no test pairs of {min_seconds:g} s or more")
    if not all(feature_set.split("+")[0] in p.features for p in pairs):
        raise EvaluationError("the dataset was built without features (--skip-features)")
    chosen = [pairs[i] for i in np.unique(np.linspace(0, len(pairs) - 1, max_songs).round().astype(int))]
    return [Song(f"take {p.take} on {p.audio} ({p.tempo_bpm:.0f} bpm)",
                 f"held-out takes' music ({p.source})", compose_features(p.features, feature_set),
                 np.asarray(p.dance_beats_s), np.asarray(p.motion, np.float64), np.asarray(p.music_beats_s))
            for p in chosen]


def training_clips(dataset: "Dataset", max_clips: int, seed: int = 0) -> list[Clip]:
    """Up to ``max_clips`` real clips of the training split, drawn without replacement: the FID
    reference (ground truth = test vs train)."""
    clips = [clip for p in dataset.split("train")
             for clip in cut_clips(Performance(p.take, p.motion, p.dance_beats_s, "train"))]
    if len(clips) > max_clips:
        keep = np.random.default_rng(seed).choice(len(clips), size=max_clips, replace=False)
        clips = [clips[i] for i in sorted(keep)]
    return clips


def real_test_clips(dataset: "Dataset") -> list[Clip]:
    """Every clip of the test split's real (warped) motion against its dance beats."""
    return [clip for p in dataset.split("test")
            for clip in cut_clips(Performance(p.take, p.motion, p.dance_beats_s, "test"))]


def dance_beats_for(music_beats_s: np.ndarray) -> np.ndarray:
    """The beats a couple is expected to step on: the music's beats, with their midpoints added
    (double time) or every second one kept (half time) by the data pipeline's music-tempo →
    dance-tempo rule (:func:`pairing.dance_multiplier`). Without this, perfect double-time
    stepping on 90-bpm music would land half on beats and half between: PLV 0."""
    from .pairing import dance_beats, dance_multiplier, music_tempo

    return dance_beats(music_beats_s, None, dance_multiplier(music_tempo(music_beats_s)))[0]


def unseen_synthetic_songs(feature_set: str, seconds: float, workdir,
                           tempos: tuple[float, ...] = UNSEEN_TEMPOS_BPM,
                           binary=None) -> list[Song]:
    """Synthesised latin pieces (``synth_music``) at ``tempos``, features by the ``duodance``
    binary (default: the release build) on the rendered WAV, the front end of training and
    serving."""
    from pathlib import Path

    from . import audio_cli, synth_music

    songs = []
    for index, bpm in enumerate(tempos):
        piece = synth_music.synthesize(bpm, seconds, seed=UNSEEN_SEED_BASE + index)
        wav = Path(workdir) / f"unseen-{bpm:g}bpm.wav"
        synth_music.write_wav(wav, piece.samples)
        features = audio_cli.features(wav, feature_set, wav.with_suffix(".npy"),
                                      binary or audio_cli.DEFAULT_BINARY)
        tracked = np.asarray(audio_cli.beats(wav, binary or audio_cli.DEFAULT_BINARY)["beats_s"])
        songs.append(Song(f"synthetic {bpm:g} bpm (seed {UNSEEN_SEED_BASE + index})",
                          "unseen synthetic music", features,
                          dance_beats_for(piece.beats_s), music_beats_s=tracked))
    return songs


def cmu_take_clips(takes: list[str] | None = None) -> tuple[list[Clip], dict[str, float]]:
    """5-s clips of the raw CMU takes (not warped), each with its own kinematic beat grid
    (:func:`kinematic_beats.beat_grid` on the whole take: the grid the data pipeline warps music
    onto), and each take's tempo by performance name. Independent of the dataset build: the
    detectors' ceiling on untouched real motion."""
    from . import cmu_salsa, kinematic_beats

    clips, take_bpm = [], {}
    for take in takes or cmu_salsa.TAKES:
        pair, dancers = cmu_salsa.take_pair_motion(take)
        grid = kinematic_beats.beat_grid(dancers["lead"].positions, dancers["follow"].positions)
        name = f"take {take}"
        take_bpm[name] = grid.tempo_bpm
        clips += cut_clips(Performance(name, pair, grid.beat_frames / FPS, "cmu takes"))
    return clips, take_bpm

