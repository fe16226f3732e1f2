"""The kinematic beat grid of a duet: tempo, beat frames and the salsa 8-count.

**Signal.** ``s(t)`` = summed 3-D speed of both dancers' four foot joints (ankles and toes,
m/s), lightly smoothed (Gaussian σ = 1 frame at 30 fps).

**Tempo** (``../shared/notes/tempo-prototype.md``): the per-beat modulation of foot speed is weak
(the salsa "replace" step barely moves the foot), the 4-beat half-basic is strong. The beat period
``P`` (frames, fractional) maximises a comb over the autocorrelation ``A`` of ``s``:
``Σ_k w_k A(k·P)`` for ``k`` in :data:`COMB_BEATS` = 1, 2, 4, 8 beats, ``A`` read through a cubic spline
at fractional lags (integer lags bias many takes to 11 frames = 163.6 bpm), then refined by a
parabola through the best candidate and its neighbours.

**Beat phase convention.** *A beat is a foot landing*: the frame where a step ends, i.e. the
summed foot speed has just dropped to a minimum (the stepping foot has arrived and the weight
transfers). Beats are tracked by dynamic programming (Ellis 2007) on the landing evidence of
:func:`landing_evidence` with transitions around ``P``, so the grid may drift with the dancers'
tempo. Beats are only sought between the first and last second of stepping
(:func:`dancing_span`): several takes begin with the couple standing.

**Which beat is "1".** Salsa steps on 1 2 3, pauses on 4, steps on 5 6 7, pauses on 8. The foot
motion *arriving* at beat ``b`` (mean ``s`` over the interval from beat ``b−1`` to ``b``) is lowest
for the pause beats, so the residue class mod 4 with the least arriving motion is counts 4/8 and the
next beat is 1 or 5. On 1 the lead steps with the left foot (forward basic, "on 1"), on 5 with the
right; the class whose arriving lead left-foot motion exceeds the right is count 1. Both contrasts
are returned (:class:`BeatGrid`) so the dataset card can report how clear they are.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.ndimage import gaussian_filter1d, uniform_filter1d

from .constants import CONTACT_JOINTS, FPS, N_JOINTS

COMB_BEATS = (1, 2, 4, 8)
COMB_WEIGHTS = (0.5, 0.5, 1.0, 1.0)  # the 4- and 8-beat terms carry the salsa periodicity
DEFAULT_BPM_RANGE = (140.0, 210.0)  # the CMU takes run 163–188 bpm
SMOOTH_SIGMA_FRAMES = 1.0
TRACK_TIGHTNESS = 30.0  # Ellis' α: cost of a beat interval deviating from P (log-ratio squared)
LEFT_FOOT, RIGHT_FOOT = [7, 10], [8, 11]
ACTIVE_FRACTION = 0.4  # of the median 1-s foot speed: below it the couple stands rather than dances


class BeatError(ValueError):
    """The motion is too short or too still for a beat grid."""


@dataclass
class BeatGrid:
    """A duet's beats. Frames are at 30 fps; counts are 1…8 of the salsa 8-count."""

    tempo_bpm: float
    beat_frames: np.ndarray  # [B] int, foot-landing frames, increasing
    counts: np.ndarray  # [B] int in 1…8
    pause_contrast: float  # arriving motion on the pause beats / on the other beats (< 1: a pause)
    left_right_contrast: float  # lead left/right foot motion arriving on "1" (> 1: left leads)


def foot_speed(positions_by_dancer: list[np.ndarray], joints: list[int] = CONTACT_JOINTS) -> np.ndarray:
    """Summed speed ``[T]`` (m/s) of ``joints`` over dancers; positions ``[T, 22, 3]`` each, 30 fps."""
    total = None
    for positions in positions_by_dancer:
        if positions.ndim != 3 or positions.shape[1] != N_JOINTS:
            raise BeatError(f"positions must be [T, {N_JOINTS}, 3], got {positions.shape}")
        vel = np.diff(positions[:, joints], axis=0, prepend=positions[:1, joints])
        speed = np.linalg.norm(vel, axis=-1).sum(-1) * FPS
        total = speed if total is None else total + speed
    return gaussian_filter1d(total, SMOOTH_SIGMA_FRAMES)


def autocorrelation(signal: np.ndarray) -> np.ndarray:
    """Unbiased-normalised autocorrelation ``[T]`` of the mean-removed signal, ``A(0) = 1``."""
    x = signal - signal.mean()
    n = len(x)
    spectrum = np.fft.rfft(x, 2 * n)
    ac = np.fft.irfft(spectrum * np.conj(spectrum))[:n]
    ac /= np.arange(n, 0, -1)  # unbiased: each lag averaged over its overlap
    return ac / ac[0] if ac[0] > 0 else ac


def comb_score(ac: np.ndarray, period: np.ndarray) -> np.ndarray:
    """``Σ_k w_k A(k·P)``, ``A`` read at fractional lags through a cubic spline; lags beyond the signal count 0.

    A spline, not linear interpolation: a piecewise-linear ``A`` peaks on integer lags and would pull
    the tempo towards 1800 / n bpm again.
    """
    spline = CubicSpline(np.arange(len(ac)), ac)
    score = np.zeros_like(period, dtype=np.float64)
    for beats, weight in zip(COMB_BEATS, COMB_WEIGHTS):
        lags = beats * period
        score += weight * np.where(lags <= len(ac) - 1, spline(np.minimum(lags, len(ac) - 1)), 0.0)
    return score


def estimate_period(speed: np.ndarray, bpm_range: tuple[float, float] = DEFAULT_BPM_RANGE) -> float:
    """Beat period in frames (fractional) from the comb, searched over ``bpm_range``."""
    if len(speed) < 8 * FPS * 60 / bpm_range[0] or not np.isfinite(speed).all() or speed.std() < 1e-6:
        raise BeatError(f"need ≥ 8 beats of moving feet, got {len(speed)} frames")
    ac = autocorrelation(speed)
    periods = np.arange(FPS * 60 / bpm_range[1], FPS * 60 / bpm_range[0], 0.02)
    score = comb_score(ac, periods)
    best = int(np.argmax(score))
    if 0 < best < len(periods) - 1:  # parabola through the peak and its neighbours
        y0, y1, y2 = score[best - 1:best + 2]
        curvature = y0 - 2 * y1 + y2
        shift = 0.5 * (y0 - y2) / curvature if curvature < 0 else 0.0
        return float(periods[best] + shift * (periods[1] - periods[0]))
    return float(periods[best])


def landing_evidence(speed: np.ndarray, period: float) -> np.ndarray:
    """How much a frame looks like a landing: the drop of speed over the last third of a beat, plus stillness.

    ``e(t) = max(0, s(t − h) − s(t)) − s(t)/2`` (normalised by the std of ``s``), ``h = P / 3``. Pure
    stillness (``−s``) cannot place the beat inside a pause, where the feet are still for a whole
    beat; the drop peaks where a step ends.
    """
    lag = max(1, int(round(period / 3)))
    earlier = np.concatenate([np.full(lag, speed[0]), speed[:-lag]])
    return (np.maximum(0.0, earlier - speed) - 0.5 * speed) / (speed.std() + 1e-9)


def track_beats(speed: np.ndarray, period: float) -> np.ndarray:
    """Foot-landing frames ``[B]`` by dynamic programming on ``−speed`` around ``period`` frames."""
    evidence = landing_evidence(speed, period)
    n = len(evidence)
    score = evidence.copy()
    previous = np.full(n, -1)
    lo, hi = int(np.floor(0.5 * period)), int(np.ceil(1.6 * period))
    for t in range(lo, n):
        candidates = np.arange(max(0, t - hi), t - lo + 1)
        if len(candidates) == 0:
            continue
        penalty = TRACK_TIGHTNESS * np.log((t - candidates) / period) ** 2
        total = score[candidates] - penalty
        k = int(np.argmax(total))
        score[t] = evidence[t] + total[k]
        previous[t] = candidates[k]
    # The last beat is the best-scoring frame within one period of the end.
    end = n - 1 - int(np.argmax(score[::-1][: int(np.ceil(period))]))
    beats = [end]
    while previous[beats[-1]] >= 0:
        beats.append(int(previous[beats[-1]]))
    return np.array(beats[::-1])


def _arriving(signal: np.ndarray, beats: np.ndarray) -> np.ndarray:
    """Mean of ``signal`` over (beat_{b−1}, beat_b] for b = 1…B−1; NaN for b = 0."""
    out = np.full(len(beats), np.nan)
    for b in range(1, len(beats)):
        out[b] = signal[beats[b - 1] + 1:beats[b] + 1].mean()
    return out


def assign_counts(lead: np.ndarray, follow: np.ndarray, beats: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Counts 1…8 per beat and the two contrasts (see the module docstring)."""
    arriving = _arriving(foot_speed([lead, follow]), beats)
    index = np.arange(len(beats))
    by_class = np.array([np.nanmean(arriving[index % 4 == r]) for r in range(4)])
    pause = int(np.argmin(by_class))
    pause_contrast = float(by_class[pause] / np.mean(np.delete(by_class, pause)))
    first = (pause + 1) % 4  # beats of this class mod 4 are counts 1 or 5
    left = _arriving(foot_speed([lead], LEFT_FOOT), beats)
    right = _arriving(foot_speed([lead], RIGHT_FOOT), beats)
    ratio = {}
    for candidate in (first, first + 4):
        members = index[(index % 8 == candidate) & (index > 0)]
        ratio[candidate] = np.nanmean(left[members]) / np.nanmean(right[members]) if len(members) else 1.0
    one, five = sorted(ratio, key=ratio.get, reverse=True)
    counts = (index - one) % 8 + 1
    left_right = float(ratio[one] / ratio[five])
    return counts, pause_contrast, left_right


def dancing_span(speed: np.ndarray) -> tuple[int, int]:
    """``[start, stop)`` frames between the first and last second of real stepping.

    Takes begin (and some end) with the couple standing; beats there would be noise. A frame is
    dancing when the foot speed averaged over 1 s exceeds :data:`ACTIVE_FRACTION` of its median.
    """
    average = uniform_filter1d(speed, FPS)
    active = np.nonzero(average > ACTIVE_FRACTION * np.median(average))[0]
    if len(active) == 0:
        raise BeatError("the feet never move")
    return int(active[0]), int(active[-1]) + 1


def beat_grid(
    lead_positions: np.ndarray, follow_positions: np.ndarray, bpm_range: tuple[float, float] = DEFAULT_BPM_RANGE
) -> BeatGrid:
    """The beat grid of a duet; positions ``[T, 22, 3]`` metres at 30 fps (beats only while dancing)."""
    speed = foot_speed([lead_positions, follow_positions])
    start, stop = dancing_span(speed)
    period = estimate_period(speed[start:stop], bpm_range)
    beats = start + track_beats(speed[start:stop], period)
    counts, pause_contrast, left_right = assign_counts(lead_positions, follow_positions, beats)
    return BeatGrid(FPS * 60.0 / period, beats, counts, pause_contrast, left_right)
