"""Memorisation check: how close is a generated 5-s clip to the nearest clip of the training set,
against how close the held-out real takes come to theirs.

A model that replays its training motion has nearest-clip distances far below those of real
dances it never saw (the held-out takes: new performances of the same style); a model that
composes new motion has distances of the same order. Both sides are measured the same way:
each 5-s couple is put in its canonical frame (docs/contracts.md §3: the lead's pelvis at x = z = 0
facing +Z at the clip's first frame) and compared, frame by frame, with every training window of
the same length, canonicalised the same way, taken every :data:`WINDOW_STRIDE_FRAMES`; the
distance is the mean per-joint Euclidean distance over frames, joints and both dancers (metres),
on every :data:`FRAME_STEP`-th frame.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from .representation import canonical_transform_of

# Training windows start every 0.5 s, so a clip aligned anywhere is within 0.25 s of one.
WINDOW_STRIDE_FRAMES = 30
# Distances on every 5th frame (12 fps): 5 s is 30 poses, enough to tell one phrase from another,
# and the library of the whole training split stays a few hundred MB.
FRAME_STEP = 5
# Library rows compared per numpy call (bounds the temporary to about 100 MB).
CHUNK_ROWS = 4_096


def canonical_couple(couple: np.ndarray) -> np.ndarray:
    """couple: [2, F, 22, 3] joint positions (lead, follow) → the same in the canonical frame of
    its first frame, float32."""
    couple = np.asarray(couple, dtype=np.float64)
    rigid = canonical_transform_of(couple[0, 0])
    return (couple @ rigid.rotation.T + rigid.translation).astype(np.float32)


def clip_library(couples: Iterable[np.ndarray], clip_frames: int) -> np.ndarray:
    """Every window of ``clip_frames`` starting each :data:`WINDOW_STRIDE_FRAMES` of each
    performance ([2, T, 22, 3] each), canonicalised and subsampled: [N, 2, clip_frames / FRAME_STEP, 22, 3]."""
    windows = [canonical_couple(couple[:, start:start + clip_frames])[:, ::FRAME_STEP]
               for couple in couples
               for start in range(0, couple.shape[1] - clip_frames + 1, WINDOW_STRIDE_FRAMES)]
    if not windows:
        raise ValueError(f"no performance is {clip_frames} frames long")
    return np.stack(windows)


def nearest_distance(couple: np.ndarray, library: np.ndarray) -> float:
    """Distance (metres, see the module doc) from one clip [2, F, 22, 3] to its nearest library
    window."""
    query = canonical_couple(couple)[:, ::FRAME_STEP]
    if query.shape != library.shape[1:]:
        raise ValueError(f"clip {query.shape} does not match the library's windows {library.shape[1:]}")
    best = np.inf
    for start in range(0, len(library), CHUNK_ROWS):
        chunk = library[start:start + CHUNK_ROWS]
        distances = np.linalg.norm(chunk - query, axis=-1).mean(axis=(1, 2, 3))
        best = min(best, float(distances.min()))
    return best


@dataclass(frozen=True)
class NearestClipScores:
    """One row of the memorisation table: nearest-training-clip distances (metres) of its clips."""

    label: str
    clips: int
    median_m: float
    p10_m: float
    # Share of clips nearer to the training set than the 10th percentile of the held-out real
    # clips (0.10 for a model as novel as real motion, near 1 for one that replays its data).
    below_real_p10: float


def score_nearest(label: str, distances: np.ndarray, real_p10_m: float) -> NearestClipScores:
    distances = np.asarray(distances, dtype=np.float64)
    return NearestClipScores(label, int(distances.size), float(np.median(distances)),
                             float(np.percentile(distances, 10)),
                             float(np.mean(distances < real_p10_m)))
