"""Kinematic beats: tempo, phase convention (foot landings), the 8-count, on known and real motion."""

import numpy as np
import pytest

from duodance_train.kinematic_beats import BeatError, beat_grid

# The salsa basic: which foot of the lead steps into each count (None = the pause).
STEPS = {1: "left", 2: "right", 3: "left", 4: None, 5: "right", 6: "left", 7: "right", 8: None}


def synthetic_duet(period: float, beats: int, start_count: int = 1, lead_in: float = 20.0):
    """Feet that step with a raised-cosine speed profile and land exactly on beat k at lead_in + k·period."""
    frames = int(lead_in + beats * period + 20)
    t = np.arange(frames, dtype=np.float64)
    lead = np.zeros((frames, 22, 3))
    lead[:, :, 1] = 0.5
    for k in range(1, beats):
        count = (start_count - 1 + k) % 8 + 1
        foot = STEPS[count]
        if foot is None:
            continue
        joints = [7, 10] if foot == "left" else [8, 11]
        a, b = lead_in + (k - 1) * period, lead_in + k * period
        phase = np.clip((t - a) / (b - a), 0, 1)
        progress = phase - np.sin(2 * np.pi * phase) / (2 * np.pi)  # speed ∝ 1 − cos: zero at both ends
        lead[:, joints, 2] += 0.15 * progress[:, None] * (1 if count < 4 else -1)
    follow = lead.copy()
    follow[:, :, 2] += 0.7
    landings = lead_in + np.arange(beats) * period
    counts = (start_count - 1 + np.arange(beats)) % 8 + 1
    return lead, follow, landings, counts


@pytest.mark.parametrize("bpm", [165.0, 181.3])
def test_tempo_phase_and_counts_of_a_known_dance(bpm):
    period = 30 * 60 / bpm
    lead, follow, landings, counts = synthetic_duet(period, beats=64, start_count=3)
    grid = beat_grid(lead, follow)
    assert grid.tempo_bpm == pytest.approx(bpm, rel=0.005)
    # Every true landing (away from the ends) has a detected beat within one frame. The pause beats
    # are excluded: with both feet still from count 3 to 4 any frame in between is a speed minimum.
    inner, inner_counts = landings[2:-2], counts[2:-2]
    stepped = inner[(inner_counts != 4) & (inner_counts != 8)]
    nearest = np.array([np.abs(grid.beat_frames - x).min() for x in stepped])
    assert np.mean(nearest <= 1.0) >= 0.95
    # Counts: the detected beat nearest each landing carries that landing's count.
    for x, count in zip(inner, inner_counts):
        assert grid.counts[np.argmin(np.abs(grid.beat_frames - x))] == count
    assert grid.pause_contrast < 0.5 and grid.left_right_contrast > 2


def test_still_motion_is_a_typed_error():
    still = np.zeros((400, 22, 3))
    with pytest.raises(BeatError):
        beat_grid(still, still)
    with pytest.raises(BeatError):
        beat_grid(np.zeros((400, 21, 3)), np.zeros((400, 21, 3)))
