"""Step tempo, beat locking and the bootstrap on couples whose rhythm is known by construction."""

import numpy as np
import pytest

from duodance_train import motion_tempo as mt
from duodance_train.metrics import MetricInputError
from eval_synthetic import facing_pair, stepping_couple


@pytest.mark.parametrize("bpm", [92.0, 120.0, 137.0, 165.0, 178.0])
def test_step_tempo_of_a_couple_stepping_on_a_grid_is_that_grid(bpm):
    couple, _ = stepping_couple(bpm)
    detected = mt.dominant_step_tempo(mt.step_speed(couple))
    # Within the search grid's resolution and the 5% criterion's tenth.
    assert abs(detected / bpm - 1.0) < 0.01


def test_tempo_match_accepts_half_and_double_time_only():
    assert mt.tempo_matches(120.0, 120.0)
    assert mt.tempo_matches(240.0 * 0.97, 120.0)
    assert mt.tempo_matches(61.0, 120.0)
    assert not mt.tempo_matches(120.0 * 1.06, 120.0)
    assert not mt.tempo_matches(180.0, 120.0)  # a 3:2 relation is not following
    assert not mt.tempo_matches(float("nan"), 120.0)


def test_a_still_couple_has_no_tempo_and_no_landings():
    couple = facing_pair(150)
    assert np.isnan(mt.dominant_step_tempo(mt.step_speed(couple)))
    assert mt.foot_landings(couple[0]).size == 0
    assert not mt.clip_rhythm(couple, np.arange(0, 150, 15.0), 120.0).follows_tempo


def test_landings_on_the_beat_lock_and_landings_on_another_grid_do_not():
    couple, beats = stepping_couple(120.0)
    matched = mt.clip_rhythm(couple, beats, 120.0)
    assert matched.landing_phases.count >= 14  # both dancers, ~8 steps each in 5 s
    assert mt.phase_locking_value([matched.landing_phases]) > 0.95
    # Scored against the beats of an unrelated 157-bpm song, pooled over several clips.
    shuffled = [mt.clip_rhythm(stepping_couple(120.0, phase_frames=p)[0],
                               np.arange(q, 150, 1800 / 157.0), 157.0)
                for p, q in [(0, 3), (4, 0), (7, 5), (2, 9), (11, 1), (5, 6)]]
    assert mt.pooled_plv(shuffled) < 0.3


def test_landing_phase_is_the_fraction_of_the_beat_interval():
    phases = mt.landing_phases(np.array([-1.0, 10.0, 15.0, 25.0, 40.0]), np.array([10.0, 20.0, 30.0]))
    np.testing.assert_allclose(phases, [0.0, np.pi, np.pi])  # before first / after last dropped


def test_pooled_plv_is_not_the_mean_of_clip_plvs():
    # Two clips each perfectly locked, but at opposite phases: pooled they cancel.
    a = mt.PhaseSum.of(np.zeros(10))
    b = mt.PhaseSum.of(np.full(10, np.pi))
    assert mt.phase_locking_value([a]) == pytest.approx(1.0)
    assert mt.phase_locking_value([a, b]) == pytest.approx(0.0, abs=1e-12)
    assert np.isnan(mt.phase_locking_value([]))


def test_bootstrap_interval_excludes_zero_only_when_matched_beats_shuffled():
    grids = [stepping_couple(bpm, phase_frames=p) for bpm, p in
             [(120, 0), (131, 2), (144, 5), (158, 1), (166, 3), (175, 4), (98, 6), (110, 2)]]
    bpms = [120, 131, 144, 158, 166, 175, 98, 110]
    order = mt.derangement(len(grids), seed=1)
    matched = [mt.clip_rhythm(c, b, bpm) for (c, b), bpm in zip(grids, bpms)]
    shuffled = [mt.clip_rhythm(grids[i][0], grids[j][1], bpms[j]) for i, j in enumerate(order)]
    gap = mt.paired_bootstrap_difference(matched, shuffled, mt.pooled_plv, resamples=300)
    assert gap.excludes_zero() and gap.low > 0.3
    same = mt.paired_bootstrap_difference(matched, matched, mt.tempo_fraction, resamples=300)
    assert same.estimate == 0.0 and not same.excludes_zero()


def test_a_phase_shifted_grid_keeps_the_tempo_and_covers_the_clip():
    beats = np.arange(5.0, 150.0, 15.0)
    moved = mt.phase_shifted_beats(beats, 0.4, 150)
    np.testing.assert_allclose(np.diff(moved), 15.0)
    np.testing.assert_allclose(moved[[0, -1]], [11.0, 146.0])
    np.testing.assert_allclose(mt.phase_shifted_beats(beats, 0.7, 150)[0], 5.0 - 15.0 + 10.5)  # added in front
    np.testing.assert_allclose(mt.phase_shifted_beats(beats, 0.0, 150), beats)
    with pytest.raises(MetricInputError):
        mt.phase_shifted_beats(beats, 1.5, 150)


def test_the_shuffled_control_of_one_steady_song_is_not_the_song_itself():
    # One 120-bpm song cut into 5-s clips of exactly 10 beats each: every clip's grid is the same,
    # so another clip's beats equal the clip's own; moved by a random fraction of a beat they are
    # music in an unrelated phase, and perfectly locked steps beat them.
    clips = [stepping_couple(120.0) for _ in range(8)]
    matched = [mt.clip_rhythm(c, b, 120.0) for c, b in clips]
    order = mt.derangement(len(clips), seed=0)
    unmoved = [mt.clip_rhythm(clips[i][0], clips[j][1], 120.0) for i, j in enumerate(order)]
    phases = np.random.default_rng(0).uniform(0.0, 1.0, len(clips))
    moved = [mt.clip_rhythm(clips[i][0], mt.phase_shifted_beats(clips[j][1], phase, 150), 120.0)
             for (i, j), phase in zip(enumerate(order), phases)]
    assert not mt.paired_bootstrap_difference(matched, unmoved, mt.pooled_plv, resamples=300).excludes_zero()
    assert mt.paired_bootstrap_difference(matched, moved, mt.pooled_plv, resamples=300).low > 0.0


def test_derangement_moves_every_clip():
    order = mt.derangement(7, seed=3)
    assert sorted(order) == list(range(7)) and np.all(order != np.arange(7))
    with pytest.raises(MetricInputError):
        mt.derangement(1)


def test_bad_input_is_a_typed_error():
    with pytest.raises(MetricInputError):
        mt.dominant_step_tempo(np.ones(20))  # too short for 80 bpm
    with pytest.raises(MetricInputError):
        mt.step_speed(np.zeros((3, 150, 22, 3)))
    with pytest.raises(MetricInputError):
        mt.landing_phases(np.array([1.0]), np.array([5.0]))


def test_a_couple_that_never_lands_has_an_undefined_plv_not_a_crash():
    still = facing_pair(150) + np.array([0.0, 0.5, 0.0])  # floating: no foot ever in contact
    clips = [mt.clip_rhythm(still, np.arange(0, 150, 15.0), 120.0) for _ in range(3)]
    assert np.isnan(mt.pooled_plv(clips))
    gap = mt.paired_bootstrap_difference(clips, clips, mt.pooled_plv, resamples=50)
    assert not gap.excludes_zero() and np.isnan(gap.low)


def test_rhythm_change_of_the_same_clips_is_zero_and_a_frozen_couple_loses_the_tempo():
    from duodance_train.evaluation_scoring import EvaluationError, cut_couple, rhythm_change

    stepping = [stepping_couple(bpm, frames=300) for bpm in (100, 120, 150, 180)]
    before = [c for i, (couple, beats) in enumerate(stepping) for c in cut_couple(f"s{i}", couple, beats / 30.0)]
    same = rhythm_change(before, before, resamples=200)
    assert same.clips == len(before) == 8
    assert same.tempo[0] == same.tempo[1] == 1.0 and same.tempo[2].estimate == 0.0
    assert same.acceleration[2].low == same.acceleration[2].high == 0.0
    # The same clips with the feet held still: no step tempo, no landings, less acceleration.
    frozen = [type(c)(c.performance, c.start_frame, facing_pair(c.couple.shape[1]), c.beat_frames) for c in before]
    change = rhythm_change(before, frozen, resamples=200)
    assert change.tempo[1] == 0.0 and change.tempo[2].high < 0.0
    assert change.acceleration[1] == 0.0 and change.acceleration[2].high < 0.0
    with pytest.raises(EvaluationError):
        rhythm_change(before, before[::-1])
