"""Pairing motion with music by time-warping the motion so its beats land on the music's beats.

1. **Dance beats of the music.** The dancers step once per dance beat, and the dance tempo is
   the music's tempo times the power of two that puts it in :data:`DANCE_TEMPO_BPM`
   (:func:`dance_multiplier`, the one music-tempo → dance-tempo rule; docs/contracts.md §2b): at
   ``beat_multiplier = 2`` the dance beats are the music beats plus their midpoints (slow music
   danced at double time), at ``0.5`` every second music beat (fast music danced at half time).
   The take is then slowed or sped up to that tempo; a pair whose warp ratio falls outside
   :data:`WARP_RATIO_RANGE` is refused (:class:`PairingError`).
2. **Anchors.** Motion beat ``i`` ↔ dance beat ``j = i − i₁ + j₁``, where ``i₁`` is a motion beat on
   count 1 and ``j₁`` a dance beat on count 1 of the music (synthetic music knows its counts; for a
   tracked real song its first beat is taken as count 1). ``i₁`` is the first count-1 beat late
   enough that music time 0 maps to a motion frame ≥ 0, so the pair starts at the song's start and
   feature frame ``n`` ↔ motion frame ``n`` (both at ``n / 30`` s).
3. **Warp.** Source frame ``s(t)`` is piecewise linear through the anchors ``(music time, motion
   frame)`` and extended beyond the first/last anchor with the mean slope; a beat interval warped
   by more than :data:`LOCAL_SPEED_SPREAD` × the median refuses the pair. Output frame ``n`` (time
   ``n/30``) shows the motion at ``s(n/30)``; the pair ends where the motion or the music ends.
4. **Resampling.** Positions are interpolated linearly between the two neighbouring source frames;
   bone rotations by slerp; then the 262-d representation is re-encoded, so velocities, local
   rotations, facing and contacts belong to the warped motion.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .constants import DIMS_PER_DANCER, FPS
from .kinematic_beats import BeatGrid, beat_grid
from .representation import encode, positions_of
from .rotations import slerp_matrices

# Dance tempi (steps per minute) a couple uses: 100 is a slow, deliberate salsa step, 200 would
# be a fast one. The range is half open, [100, 200): music from 100 up to 200 bpm is stepped on the
# beat, slower music at double time, music from 200 bpm at half time. Half open, every tempo and
# its octaves get one dance tempo: music heard at half or double its tempo (a beat tracker's usual
# mistake) is danced alike, 200-bpm music heard at 100 included.
DANCE_TEMPO_BPM = (100.0, 200.0)
# The float error of beat times would put a tempo of exactly 100 or 200 bpm (beats 18 or 9 frames
# apart) a hair on either side of an end (99.99999999999999 or 100.00000000000006): the range's ends
# are taken this much lower, so such a tempo counts as the end it is.
RANGE_END_TOLERANCE_BPM = 1e-6
# The music's tempo is read from spans of this many beat intervals. Tracked beats lie on the 30-fps
# frame grid, so a single interval is a whole number of frames: music at 190-210 bpm has intervals
# of mostly 9 frames (exactly 200 bpm), at 95-105 of 18 (exactly 100), and the median interval
# would put it on an end of the range whatever its tempo; 8 intervals are an eighth of a frame fine.
TEMPO_SPAN_BEATS = 8
# Dance tempo / take tempo. The CMU takes step at 164–188, so the slowest dance tempo needs a take
# slowed to about 0.53 of its speed.
WARP_RATIO_RANGE = (0.5, 1.33)
# One beat interval's warp speed relative to the pair's median: the dancers' own beat-to-beat jitter
# is about ±20%; 0.5 or 2 means the music tracker skipped or doubled a beat.
LOCAL_SPEED_SPREAD = (0.6, 1.6)


class PairingError(ValueError):
    """The music cannot be paired with this take (tempo ratio out of range, too few beats)."""


@dataclass
class Warp:
    """How a take was warped onto a piece of music."""

    source_frames: np.ndarray  # [N] fractional motion frame shown at output frame n (t = n / 30 s)
    dance_beats_s: np.ndarray  # [B] the beats the dancers step on, music time (s)
    dance_counts: np.ndarray  # [B] 1…8
    beat_multiplier: float  # dance beats per music beat (1, 2 or 0.5)
    ratio: float  # dance tempo / motion tempo (the warp's speed-up)


def music_tempo(beats_s: np.ndarray) -> float:
    """Tempo (bpm) from the median span of :data:`TEMPO_SPAN_BEATS` beat intervals (of all of them,
    for fewer beats): median, so a beat the tracker missed or added moves it little; spans, so
    beats on the frame grid give the tempo to an eighth of a frame."""
    beats_s = np.asarray(beats_s, dtype=np.float64)
    if len(beats_s) < 2:
        raise PairingError("music has fewer than 2 beats")
    span = min(TEMPO_SPAN_BEATS, len(beats_s) - 1)
    return 60.0 * span / float(np.median(beats_s[span:] - beats_s[:-span]))


def dance_beats(beats_s: np.ndarray, counts: np.ndarray | None, multiplier: float) -> tuple[np.ndarray, np.ndarray]:
    """Music beats → the beats danced on, with counts (``counts=None``: first beat is count 1)."""
    beats_s = np.asarray(beats_s, dtype=np.float64)
    counts = np.arange(len(beats_s)) % 8 + 1 if counts is None else np.asarray(counts)
    if multiplier == 1.0:
        return beats_s, counts
    if multiplier == 2.0:
        mids = (beats_s[:-1] + beats_s[1:]) / 2
        both = np.empty(2 * len(beats_s) - 1)
        both[0::2], both[1::2] = beats_s, mids
        first = int(counts[0]) if len(counts) else 1
        return both, (first - 1 + np.arange(len(both))) % 8 + 1
    if multiplier == 0.5:
        # Keep beats of the same parity as count 1 so that count 1 survives.
        ones = np.nonzero(counts % 2 == 1)[0]
        start = int(ones[0]) if len(ones) else 0
        kept = beats_s[start::2]
        first = (int(counts[start]) + 1) // 2 if len(counts) else 1
        return kept, (first - 1 + np.arange(len(kept))) % 8 + 1
    raise PairingError(f"beat multiplier {multiplier} is not 1, 2 or 0.5")


def dance_multiplier(music_bpm: float) -> float:
    """Dance beats per music beat (1, 2 or 0.5): the factor that puts ``music_bpm`` into the half
    open :data:`DANCE_TEMPO_BPM`. Music outside [50, 400) bpm has no dance tempo (:class:`PairingError`)."""
    low, high = DANCE_TEMPO_BPM
    for multiplier in (1.0, 2.0, 0.5):
        if low - RANGE_END_TOLERANCE_BPM <= music_bpm * multiplier < high - RANGE_END_TOLERANCE_BPM:
            return multiplier
    raise PairingError(f"music at {music_bpm:.1f} bpm has no dance tempo in {DANCE_TEMPO_BPM} bpm "
                       "at its own, double or half time")


def dance_tempo(music_bpm: float) -> float:
    """The tempo (bpm) a couple steps at to music of ``music_bpm``: :func:`dance_multiplier`'s rule."""
    return music_bpm * dance_multiplier(music_bpm)


# Music beats (s) whose dance beats `tests/fixtures/contracts/dance-beats.json` records, so the
# server's copy of the rule (duodance_motion::beat_sync::dance_beats) is pinned to this one:
# each multiplier, both ends of the range (beats 18 and 9 frames apart), a drifting track, and
# music with no dance tempo.
DANCE_BEATS_CASES = {
    "on the beat, 120 bpm": [k * 0.5 for k in range(12)],
    "double time, 80 bpm": [0.1 + k * 0.75 for k in range(10)],
    "half time, 240 bpm": [k * 0.25 for k in range(17)],
    "18 frames apart, 100 bpm": [k * 18 / 30 for k in range(10)],
    "9 frames apart, 200 bpm: half time": [k * 9 / 30 for k in range(13)],
    "195 bpm on the frame grid": [round(k * 60 / 195 * 30) / 30 for k in range(20)],
    "97.5 bpm on the frame grid: double time": [round(k * 60 / 97.5 * 30) / 30 for k in range(12)],
    "a tracked drifting song": [f / 30 for f in (3, 19, 36, 52, 69, 85, 102, 118, 133, 150)],
    "30 bpm: no dance tempo": [k * 2.0 for k in range(6)],
    "one beat": [0.5],
}


def dance_beats_golden() -> dict:
    """The fixture's content: each case's music beats and its dance beats (None: no dance tempo)."""
    cases = {}
    for name, beats in DANCE_BEATS_CASES.items():
        try:
            danced = dance_beats(np.asarray(beats), None, dance_multiplier(music_tempo(np.asarray(beats))))[0].tolist()
        except PairingError:
            danced = None
        cases[name] = {"music_beats_s": beats, "dance_beats_s": danced}
    return {"rule": "pairing.dance_beats(beats, None, dance_multiplier(music_tempo(beats)))", "cases": cases}


def choose_multiplier(music_bpm: float, motion_bpm: float) -> float:
    """:func:`dance_multiplier` of the music, refused when a take stepping at ``motion_bpm`` would
    have to be warped outside :data:`WARP_RATIO_RANGE` to reach that tempo."""
    multiplier = dance_multiplier(music_bpm)
    ratio = music_bpm * multiplier / motion_bpm
    if not WARP_RATIO_RANGE[0] <= ratio <= WARP_RATIO_RANGE[1]:
        raise PairingError(f"music at {music_bpm:.1f} bpm is danced at {music_bpm * multiplier:.1f}, which a take at "
                           f"{motion_bpm:.1f} bpm reaches only with warp ratio {ratio:.2f}, outside {WARP_RATIO_RANGE}")
    return multiplier


def plan_warp(
    grid: BeatGrid, motion_frames: int, music_beats_s: np.ndarray, music_duration_s: float,
    music_counts: np.ndarray | None = None,
) -> Warp:
    """The warp of a take (beat grid, length in frames) onto music (beats, duration)."""
    multiplier = choose_multiplier(music_tempo(music_beats_s), grid.tempo_bpm)
    beats_s, counts = dance_beats(music_beats_s, music_counts, multiplier)
    ones_music = np.nonzero(counts == 1)[0]
    ones_motion = np.nonzero(grid.counts == 1)[0]
    if len(ones_music) == 0 or len(ones_motion) == 0:
        raise PairingError("no count 1 in the music or the motion")
    j1 = int(ones_music[0])
    for i1 in ones_motion:
        count = min(len(grid.beat_frames) - i1, len(beats_s) - j1)
        if count < 8:
            raise PairingError(f"only {count} beats can be paired")
        anchor_t = beats_s[j1:j1 + count]
        anchor_f = grid.beat_frames[i1:i1 + count].astype(np.float64)
        slope = (anchor_f[-1] - anchor_f[0]) / (anchor_t[-1] - anchor_t[0])  # motion frames per music second
        if anchor_f[0] - anchor_t[0] * slope >= 0:  # music time 0 maps into the motion
            break
    else:
        raise PairingError("the motion has no count 1 late enough to start with the music")
    local_speed = np.diff(anchor_f) / np.diff(anchor_t)  # motion frames per music second, per beat
    relative = local_speed / np.median(local_speed)
    if relative.min() < LOCAL_SPEED_SPREAD[0] or relative.max() > LOCAL_SPEED_SPREAD[1]:
        raise PairingError(f"beat-to-beat warp speed {relative.min():.2f}…{relative.max():.2f} × its median, "
                           f"outside {LOCAL_SPEED_SPREAD} (skipped or doubled music beats?)")
    out_frames = int(np.floor(music_duration_s * FPS))
    t = np.arange(out_frames) / FPS
    source = np.interp(t, anchor_t, anchor_f)
    source = np.where(t < anchor_t[0], anchor_f[0] + (t - anchor_t[0]) * slope, source)
    source = np.where(t > anchor_t[-1], anchor_f[-1] + (t - anchor_t[-1]) * slope, source)
    source = source[source <= motion_frames - 1]
    if len(source) < 2:
        raise PairingError("the warped motion is shorter than 2 frames")
    ratio = music_tempo(music_beats_s) * multiplier / grid.tempo_bpm
    return Warp(source, anchor_t, counts[j1:j1 + count], multiplier, ratio)


def resample_dancer(positions: np.ndarray, bone_rotations: np.ndarray, source_frames: np.ndarray) -> np.ndarray:
    """One dancer's 262-d motion at fractional source frames (see module docstring, step 4)."""
    lo = np.floor(source_frames).astype(int)
    hi = np.minimum(lo + 1, len(positions) - 1)
    w = source_frames - lo
    warped_positions = (1 - w)[:, None, None] * positions[lo] + w[:, None, None] * positions[hi]
    warped_rotations = slerp_matrices(bone_rotations[lo], bone_rotations[hi], np.repeat(w[:, None], positions.shape[1], 1))
    return encode(warped_positions, warped_rotations)


def warp_pair(dancers: dict, warp: Warp) -> np.ndarray:
    """``[N, 524]`` float32 warped duet; ``dancers`` maps role → object with positions and bone_rotations."""
    return np.concatenate(
        [resample_dancer(dancers[r].positions, dancers[r].bone_rotations, warp.source_frames) for r in ("lead", "follow")],
        axis=1,
    )


ALIGNMENT_TOLERANCE_FRAMES = 2


def beat_alignment(motion: np.ndarray, warp: Warp) -> float:
    """Fraction of the dance beats with a re-detected kinematic beat of the warped motion within
    :data:`ALIGNMENT_TOLERANCE_FRAMES` (the check that warping worked). motion: ``[N, 524]``.

    The detector searches −13%…+15% around the dance tempo; beats outside the detected span (the
    standing lead-in and ending) are not counted.
    """
    dance_bpm = 60.0 / float(np.median(np.diff(warp.dance_beats_s)))
    grid = beat_grid(positions_of(motion[:, :DIMS_PER_DANCER]), positions_of(motion[:, DIMS_PER_DANCER:]),
                     bpm_range=(0.87 * dance_bpm, 1.15 * dance_bpm))
    beats = warp.dance_beats_s * FPS
    beats = beats[(beats > grid.beat_frames[0] - 1) & (beats < grid.beat_frames[-1] + 1)]
    if len(beats) == 0:
        return 0.0
    distance = np.abs(grid.beat_frames[None, :] - beats[:, None]).min(axis=1)
    return float(np.mean(distance <= ALIGNMENT_TOLERANCE_FRAMES))
