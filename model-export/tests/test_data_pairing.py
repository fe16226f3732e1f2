"""Time-warp pairing: the warped motion steps on the music's beats; tempo rules; synthetic music."""

import numpy as np
import pytest

from duodance_train import cmu_salsa
from duodance_train.constants import DIMS_PER_DANCER, FPS, SAMPLE_RATE
from duodance_train.kinematic_beats import BeatGrid, beat_grid
from duodance_train.pairing import (
    DANCE_TEMPO_BPM, PairingError, beat_alignment, choose_multiplier, dance_beats, dance_tempo, music_tempo, plan_warp,
    warp_pair,
)
from duodance_train.representation import positions_of
from duodance_train.synth_music import SynthError, synthesize

needs_data = pytest.mark.skipif(not cmu_salsa.DEFAULT_DATA_DIR.exists(), reason="no CMU data")


@pytest.fixture(scope="module")
def take06():
    pair, dancers = cmu_salsa.take_pair_motion("06")
    return pair, dancers, beat_grid(dancers["lead"].positions, dancers["follow"].positions)


def _synthetic_for(grid: BeatGrid, frames: int, tempo: float, seed: int):
    ratio = tempo / grid.tempo_bpm
    first_one = grid.beat_frames[np.nonzero(grid.counts == 1)[0][0]]
    first = 0.9 * first_one / FPS / ratio
    return synthesize(tempo, first + (frames - first_one) / FPS / ratio, seed, first_beat_s=first)


@needs_data
@pytest.mark.parametrize("tempo", [135, 160, 195])
def test_warped_motion_steps_on_the_music_beats(take06, tempo):
    pair, dancers, grid = take06
    piece = _synthetic_for(grid, len(pair), tempo, seed=7)
    warp = plan_warp(grid, len(pair), piece.beats_s, piece.duration_s, piece.counts)
    motion = warp_pair(dancers, warp)
    assert motion.shape[1] == 2 * DIMS_PER_DANCER and motion.dtype == np.float32
    assert beat_alignment(motion, warp) >= 0.8
    redetected = beat_grid(positions_of(motion[:, :DIMS_PER_DANCER]), positions_of(motion[:, DIMS_PER_DANCER:]),
                           bpm_range=(0.87 * tempo, 1.15 * tempo))
    assert len(redetected.beat_frames) > 40
    assert redetected.tempo_bpm == pytest.approx(tempo, rel=0.03)


@needs_data
def test_warp_keeps_the_8_count_on_the_music(take06):
    pair, dancers, grid = take06
    piece = _synthetic_for(grid, len(pair), 170, seed=8)
    warp = plan_warp(grid, len(pair), piece.beats_s, piece.duration_s, piece.counts)
    # Anchors map motion count 1 to music count 1, so the paired counts are the music's counts.
    music_counts = dict(zip(np.round(piece.beats_s, 6), piece.counts))
    assert all(music_counts[round(t, 6)] == c for t, c in zip(warp.dance_beats_s, warp.dance_counts))
    assert warp.source_frames[0] >= 0 and np.all(np.diff(warp.source_frames) > 0)
    assert warp.source_frames[-1] <= len(pair) - 1


def test_tempo_ratio_rules():
    assert choose_multiplier(170, 165) == 1.0
    assert choose_multiplier(90, 170) == 2.0  # slow music danced at double time
    assert choose_multiplier(340, 170) == 0.5
    assert choose_multiplier(250, 165) == 0.5  # 125 / 165 = 0.76
    assert choose_multiplier(115, 185) == 1.0  # pop tempo: on the beat, the take slowed to 0.62
    with pytest.raises(PairingError):
        choose_multiplier(100, 210)  # 100 / 210 = 0.48: too slow a warp
    with pytest.raises(PairingError):
        choose_multiplier(30, 165)  # no dance tempo at 30, 60 or 15 bpm


def test_dance_tempo_rule_covers_60_to_200_and_ignores_octave_errors():
    for music in range(60, 201, 5):
        assert DANCE_TEMPO_BPM[0] <= dance_tempo(music) < DANCE_TEMPO_BPM[1]
    for music in (60, 75, 99, 100, 101, 117, 150, 199, 200):  # a tracker hearing half or double the tempo
        heard = [m for m in (music / 2, music * 2) if 50 <= m < 400]
        assert all(dance_tempo(m) == pytest.approx(dance_tempo(music)) for m in heard), music


def test_music_tempo_of_beats_on_the_frame_grid_is_finer_than_a_frame():
    for bpm in (97.5, 102.5, 195.0, 205.0):
        beats = np.round(np.arange(40) * 60.0 / bpm * FPS) / FPS  # a tracker's beats: whole frames
        assert music_tempo(beats) == pytest.approx(bpm, rel=0.01), bpm
    skipped = np.delete(np.arange(40) * 0.5, 17)  # one beat missed: the median span ignores it
    assert music_tempo(skipped) == pytest.approx(120.0)


@needs_data
def test_a_skipped_music_beat_refuses_the_pair(take06):
    pair, _, grid = take06
    piece = _synthetic_for(grid, len(pair), 165, seed=9)
    beats = np.delete(piece.beats_s, 20)  # a tracker that missed one beat
    counts = np.delete(piece.counts, 20)
    with pytest.raises(PairingError, match="warp speed"):
        plan_warp(grid, len(pair), beats, piece.duration_s, counts)


def test_double_and_half_time_beats():
    beats = np.arange(8) * 0.6
    doubled, counts = dance_beats(beats, None, 2.0)
    np.testing.assert_allclose(doubled, np.arange(15) * 0.3)
    assert list(counts[:9]) == [1, 2, 3, 4, 5, 6, 7, 8, 1]
    halved, counts = dance_beats(np.arange(16) * 0.2, None, 0.5)
    np.testing.assert_allclose(halved, np.arange(8) * 0.4)
    assert counts[0] == 1


def test_synthetic_music_has_onsets_exactly_on_its_beats():
    piece = synthesize(150, 8.0, seed=3, first_beat_s=0.5, first_count=1)
    assert piece.samples.dtype == np.float32 and np.abs(piece.samples).max() <= 1.0
    assert piece.duration_s == pytest.approx(8.0, abs=1 / SAMPLE_RATE)
    np.testing.assert_allclose(np.diff(piece.beats_s), 0.4)
    assert piece.beats_s[0] == 0.5 and list(piece.counts[:9]) == [1, 2, 3, 4, 5, 6, 7, 8, 1]
    # Energy in the 10 ms after each beat exceeds the 10 ms before it (an attack on every beat).
    win = int(0.01 * SAMPLE_RATE)
    starts = np.round(piece.beats_s * SAMPLE_RATE).astype(int)
    after = np.array([np.sum(piece.samples[s:s + win] ** 2) for s in starts])
    before = np.array([np.sum(piece.samples[s - win:s] ** 2) for s in starts])
    assert np.mean(after > 1.5 * before) >= 0.9
    same = synthesize(150, 8.0, seed=3, first_beat_s=0.5, first_count=1)
    np.testing.assert_array_equal(same.samples, piece.samples)
    other = synthesize(150, 8.0, seed=4, first_beat_s=0.5, first_count=1)
    assert not np.array_equal(other.samples, piece.samples)


def test_synth_rejects_bad_parameters():
    with pytest.raises(SynthError):
        synthesize(0, 5.0, seed=1)
    with pytest.raises(SynthError):
        synthesize(120, -1.0, seed=1)
