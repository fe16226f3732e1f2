"""Does the couple dance *to* the music? Step tempo and beat locking of joint positions.

The judged rhythm numbers of a shipped model, measured the same way on real and generated
motion so the real motion is the ceiling:

- **step tempo per clip** (:func:`dominant_step_tempo`): the summed 3-D foot speed of both dancers
  is autocorrelated and a comb of 1-, 2-, 4- and 8-beat lags (interpolated between integer lags)
  picks the tempo. Salsa's strongest periodicity is the 4-beat half-basic and its per-beat
  modulation is weak, so the 4- and 8-beat terms are what make the detector work (measured in
  ``../shared/notes/tempo-prototype.md``); interpolation avoids the bias of integer lags towards
  1800/11 = 163.6 bpm. A clip follows the music when this tempo is within 5% of the music's tempo
  or its half or double (:func:`tempo_matches`).
- **beat locking** (:func:`landing_phases`, :func:`phase_locking_value`): each foot landing gets the
  phase of its time between the surrounding music beats; the phase-locking value is the length of
  the mean unit phasor (1 = every landing at the same beat phase, ≈ 0 = unrelated).
- **matched vs shuffled** (:func:`paired_bootstrap_difference`): the same clips scored against
  their own music and against another clip's music, with a paired bootstrap 95% interval of the
  difference over clips.

Shared with the data pipeline's ``kinematic_beats.py`` (which finds the beat grid of whole takes to
pair them with music): the speed signal (:func:`kinematic_beats.foot_speed`, the summed 3-D speed
of both dancers' ankles and toes) and its autocorrelation. Different here, because a 5-s clip is
not a take: ``kinematic_beats.estimate_period`` needs 8 beats of its slowest tempo inside the signal
(180 frames at 80 bpm > a 150-frame clip) and scores comb lags beyond the signal as 0, which favours
fast tempos in short clips. :func:`dominant_step_tempo` searches 80–240 bpm (both octaves of
90–180 bpm music) and drops the comb lags with less than 1 s of overlap instead. Both run per clip
on the CMU takes by ``python -m duodance_train.evaluate --detectors``; the figures are in
benchmarks/evaluation.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import kinematic_beats
from .constants import FPS
from .metrics import MetricInputError, check_couple, check_dancer
from .representation import foot_contacts

# Step-tempo detector (validated on the CMU takes: see EVALUATION.md / benchmarks/evaluation.md).
TEMPO_SEARCH_MIN_BPM = 80.0
TEMPO_SEARCH_MAX_BPM = 240.0
TEMPO_SEARCH_STEP_BPM = 0.25
COMB_BEATS = (1, 2, 4, 8)
# A comb lag is used only where at least this many frames overlap (1 s at 30 fps), so the long
# 8-beat lag of slow tempos does not rest on a handful of samples.
MIN_AUTOCORRELATION_OVERLAP_FRAMES = 30
TEMPO_TOLERANCE = 0.05  # relative
TEMPO_OCTAVES = (0.5, 1.0, 2.0)  # half time, same, double time all count as following




def step_speed(couple: np.ndarray) -> np.ndarray:
    """The data pipeline's beat signal on a couple: summed 3-D foot-joint speed of both dancers.

    couple: [2, T, 22, 3] metres at 30 fps → [T] m/s."""
    couple = check_couple(couple)
    return kinematic_beats.foot_speed([couple[0], couple[1]])


def dominant_step_tempo(signal: np.ndarray, fps: float = FPS) -> float:
    """Tempo (bpm) whose comb of 1/2/4/8-beat lags has the highest mean autocorrelation.

    signal: [N] a periodic speed (e.g. :func:`step_speed`), N ≥ 2 beats at the slowest tempo.
    Returns NaN for a constant signal (no periodicity to find)."""
    signal = np.asarray(signal, dtype=np.float64)
    if signal.ndim != 1 or not np.isfinite(signal).all():
        raise MetricInputError(f"expected a finite [N] signal, got shape {signal.shape}")
    max_lag = signal.size - MIN_AUTOCORRELATION_OVERLAP_FRAMES
    slowest_period = 60.0 * fps / TEMPO_SEARCH_MIN_BPM
    if max_lag < slowest_period:
        raise MetricInputError(
            f"{signal.size} samples are too few for tempi down to {TEMPO_SEARCH_MIN_BPM} bpm")
    if np.ptp(signal) == 0.0:
        return float("nan")
    correlation = kinematic_beats.autocorrelation(signal)
    lags = np.arange(correlation.size)
    candidates = np.arange(TEMPO_SEARCH_MIN_BPM, TEMPO_SEARCH_MAX_BPM, TEMPO_SEARCH_STEP_BPM)
    periods = 60.0 * fps / candidates  # frames per beat
    comb_lags = periods[:, None] * np.asarray(COMB_BEATS)[None, :]  # [C, 4]
    usable = comb_lags <= max_lag
    values = np.interp(np.minimum(comb_lags, max_lag), lags, correlation)
    scores = np.where(usable, values, 0.0).sum(axis=1) / usable.sum(axis=1)
    return float(candidates[int(np.argmax(scores))])


def tempo_matches(motion_bpm: float, music_bpm: float, tolerance: float = TEMPO_TOLERANCE) -> bool:
    """The motion tempo is within ``tolerance`` of the music tempo, its half or its double."""
    if not np.isfinite(motion_bpm) or music_bpm <= 0:
        return False
    return any(abs(motion_bpm / (music_bpm * octave) - 1.0) <= tolerance
               for octave in TEMPO_OCTAVES)


def foot_landings(positions: np.ndarray) -> np.ndarray:
    """Frames at which a foot lands: onsets (0 → 1) of the training representation's contact
    labels (:func:`representation.foot_contacts`, InterGen's rule: a foot joint moving less than
    3.2 cm per frame, below 12 cm (ankle) or 5 cm (toe) above the floor), ankles and toes of both
    feet. Reusing the labels the model is trained on makes "landing" mean the same thing in the
    data, the losses and this metric; a model whose feet float above the floor has no landings.

    positions: [T, 22, 3] → sorted frame indices (float)."""
    positions = check_dancer(positions)
    contacts = foot_contacts(positions) > 0.5  # [T, 4]
    onset_frames, _ = np.nonzero(contacts[1:] & ~contacts[:-1])
    return np.sort(onset_frames + 1.0)


def landing_phases(landing_frames: np.ndarray, beat_frames: np.ndarray) -> np.ndarray:
    """Beat phase (radians, 0 = on a beat) of each landing between two music beats.

    Landings before the first or after the last beat have no defined phase and are dropped.
    landing_frames: [L]; beat_frames: [B ≥ 2] increasing → [≤ L]."""
    beats = np.asarray(beat_frames, dtype=np.float64)
    landings = np.asarray(landing_frames, dtype=np.float64)
    if beats.ndim != 1 or beats.size < 2 or np.any(np.diff(beats) <= 0):
        raise MetricInputError("need at least two strictly increasing beat times")
    inside = landings[(landings >= beats[0]) & (landings < beats[-1])]
    index = np.searchsorted(beats, inside, side="right") - 1
    fraction = (inside - beats[index]) / (beats[index + 1] - beats[index])
    return 2.0 * np.pi * fraction


@dataclass(frozen=True)
class PhaseSum:
    """Sufficient statistics of a set of phases: Σ exp(iφ) and the count, so sets can be pooled."""

    phasor_sum: complex
    count: int

    @staticmethod
    def of(phases: np.ndarray) -> "PhaseSum":
        phases = np.asarray(phases, dtype=np.float64)
        return PhaseSum(complex(np.exp(1j * phases).sum()), int(phases.size))


def phase_locking_value(sums: list[PhaseSum]) -> float:
    """|mean of exp(iφ)| over all phases pooled from ``sums``; NaN when there are none."""
    total = sum(s.count for s in sums)
    if total == 0:
        return float("nan")
    return float(abs(sum(s.phasor_sum for s in sums)) / total)


@dataclass(frozen=True)
class ClipRhythm:
    """Rhythm scores of one clip against one music beat grid."""

    motion_bpm: float
    music_bpm: float
    follows_tempo: bool
    landing_phases: PhaseSum


def clip_rhythm(couple: np.ndarray, beat_frames: np.ndarray, music_bpm: float,
                fps: float = FPS) -> ClipRhythm:
    """Step tempo and landing phases of a couple's clip against its music.

    couple: [2, T, 22, 3]; beat_frames: music beat times in frames of this clip; music_bpm > 0."""
    motion_bpm = dominant_step_tempo(step_speed(couple), fps)
    landings = [foot_landings(dancer) for dancer in couple]
    phases = landing_phases(np.concatenate(landings), beat_frames)
    return ClipRhythm(motion_bpm, float(music_bpm), tempo_matches(motion_bpm, music_bpm),
                      PhaseSum.of(phases))


@dataclass(frozen=True)
class Interval:
    """A point estimate with a two-sided confidence interval."""

    estimate: float
    low: float
    high: float

    def excludes_zero(self) -> bool:
        return self.low > 0.0 or self.high < 0.0


def tempo_fraction(clips: list[ClipRhythm]) -> float:
    """Fraction of clips whose step tempo follows the music."""
    return float(np.mean([c.follows_tempo for c in clips])) if clips else float("nan")


def pooled_plv(clips: list[ClipRhythm]) -> float:
    """Phase-locking value of all the clips' landings pooled."""
    return phase_locking_value([c.landing_phases for c in clips])


def paired_bootstrap_difference(matched: list[ClipRhythm], shuffled: list[ClipRhythm],
                                statistic, resamples: int = 2000, seed: int = 0,
                                confidence: float = 0.95) -> Interval:
    """statistic(matched) − statistic(shuffled), with a percentile bootstrap interval that
    resamples clip indices (the same indices for both lists: clip i scored against its own music
    and against another clip's music is one paired observation)."""
    if len(matched) != len(shuffled) or len(matched) < 2:
        raise MetricInputError("need two equally long lists of at least 2 clips")
    rng = np.random.default_rng(seed)
    estimate = statistic(matched) - statistic(shuffled)
    n = len(matched)
    differences = []
    for _ in range(resamples):
        index = rng.integers(0, n, size=n)
        differences.append(statistic([matched[i] for i in index])
                           - statistic([shuffled[i] for i in index]))
    differences = np.asarray(differences)
    differences = differences[np.isfinite(differences)]
    if differences.size == 0:  # e.g. no landings at all: the statistic is undefined
        return Interval(float(estimate), float("nan"), float("nan"))
    tail = (1.0 - confidence) / 2.0 * 100.0
    low, high = np.percentile(differences, [tail, 100.0 - tail])
    return Interval(float(estimate), float(low), float(high))


def phase_shifted_beats(beat_frames: np.ndarray, fraction: float, frames: int) -> np.ndarray:
    """The same beat grid moved later by ``fraction`` (0…1) of its median interval, as music of
    the same tempo in another phase would have it: beats moved past ``frames`` are dropped and
    one beat is added in front (at the first beat − the interval + the shift) where it lies in
    the clip, so the moved grid still covers the clip.

    beat_frames: [B ≥ 2] increasing, clip frames → [≈ B]."""
    beats = np.asarray(beat_frames, dtype=np.float64)
    if beats.ndim != 1 or beats.size < 2 or np.any(np.diff(beats) <= 0):
        raise MetricInputError("need at least two strictly increasing beat times")
    if not 0.0 <= fraction <= 1.0:
        raise MetricInputError(f"fraction {fraction} is outside 0…1")
    interval = float(np.median(np.diff(beats)))
    moved = np.concatenate([[beats[0] - interval], beats]) + fraction * interval
    return moved[(moved >= 0) & (moved < frames)]


def derangement(n: int, seed: int = 0) -> np.ndarray:
    """A permutation of range(n) with no fixed point (n ≥ 2): who gets whose music when shuffled."""
    if n < 2:
        raise MetricInputError("shuffling music needs at least 2 clips")
    rng = np.random.default_rng(seed)
    while True:
        order = rng.permutation(n)
        if np.all(order != np.arange(n)):
            return order
