"""The rhythm detectors on the real CMU duets (../shared/data/cmu-salsa): the ceiling of the judged
numbers. Music beats here are each take's own kinematic beat grid (kinematic_beats.beat_grid on the
whole take), i.e. what the data pipeline warps music onto."""

import numpy as np
import pytest

from duodance_train import cmu_salsa, metrics
from duodance_train import motion_tempo as mt
from duodance_train.evaluate import REAL_LABEL
from duodance_train.evaluation_scoring import ClipFeatures, score_row
from duodance_train.evaluation_songs import (UNSEEN_SEED_BASE, UNSEEN_TEMPOS_BPM, cmu_take_clips, real_test_clips,
                                             training_clips)

pytestmark = pytest.mark.skipif(not cmu_salsa.DEFAULT_DATA_DIR.exists(),
                                reason="../shared/data/cmu-salsa is not on this machine")


@pytest.fixture(scope="module")
def takes():
    return cmu_take_clips()


@pytest.fixture(scope="module")
def real_clips(takes):
    return takes[0]


@pytest.fixture(scope="module")
def rhythm(real_clips):
    matched = [mt.clip_rhythm(c.couple, c.beat_frames, c.music_bpm) for c in real_clips]
    order = mt.derangement(len(real_clips), seed=0)
    shuffled = [mt.clip_rhythm(c.couple, real_clips[j].beat_frames, real_clips[j].music_bpm)
                for c, j in zip(real_clips, order)]
    return matched, shuffled


def test_real_step_tempo_follows_the_takes_tempo_as_often_as_the_prototype_found(takes, rhythm):
    clips, take_bpm = takes
    matched, _ = rhythm
    # The acceptance criteria quote 0.64 for the prototype's detector on real motion against each
    # take's tempo (../shared/notes/tempo-prototype.md); far below would be a broken detector, far
    # above one that cannot fail (the note found ~0.6 to be the ceiling). Against the beat grid's
    # local tempo of each clip (which drifts with the dancers) it is lower but still a majority.
    vs_take = np.mean([mt.tempo_matches(r.motion_bpm, take_bpm[c.performance])
                       for r, c in zip(matched, clips)])
    assert 0.55 <= vs_take <= 0.75
    assert 0.5 <= mt.tempo_fraction(matched) <= vs_take


def test_real_landings_lock_to_their_beats_and_not_to_another_takes(rhythm):
    matched, shuffled = rhythm
    # The acceptance criteria's reference: real motion 0.20 with the prototype's landings (ours:
    # benchmarks/evaluation.md).
    assert 0.12 <= mt.pooled_plv(matched) <= 0.30
    assert mt.pooled_plv(shuffled) < 0.08
    gap = mt.paired_bootstrap_difference(matched, shuffled, mt.pooled_plv, resamples=500)
    assert gap.excludes_zero() and gap.low > 0


def test_real_partners_hold_hands_and_do_not_interpenetrate(real_clips):
    contact = np.mean([metrics.hand_contact_percent(c.couple) for c in real_clips])
    penetration = np.mean([metrics.cross_penetration_percent(c.couple) for c in real_clips])
    assert contact > 5.0  # a couple holds hands for a good part of the dance
    assert penetration < 5.0


def test_real_motion_is_smooth_and_does_not_skate(real_clips):
    acceleration = np.mean([metrics.mean_joint_acceleration(c.couple) for c in real_clips])
    assert 1.0 < acceleration < 15.0  # m/s²; the prototype's jittery model reached 10–22
    skating = np.mean([metrics.foot_skating_percent(d) for c in real_clips for d in c.couple])
    assert skating < 1.0


@pytest.fixture(scope="module")
def dataset():
    from duodance_train.dataset import DEFAULT_OUT, load_dataset

    path = DEFAULT_OUT / "duodance-salsa-v1.npz"
    if not path.exists():
        pytest.skip("the dataset is not built (python -m duodance_train.dataset build)")
    return load_dataset(path, verify=False)


def test_unseen_music_was_never_paired_in_the_dataset(dataset):
    seeds = [info["seed"] for info in dataset.index["audio"].values() if "seed" in info]
    assert seeds and max(seeds) < UNSEEN_SEED_BASE
    # New pieces at tempos no training piece was synthesised at (real training tracks may share a
    # tempo with them; they are other music).
    train_tempi = {p.tempo_bpm for p in dataset.split("train") if p.source == "synthetic"}
    assert train_tempi and not train_tempi & set(UNSEEN_TEMPOS_BPM)


def test_ground_truth_row_of_the_built_dataset(dataset):
    """The real row of EVALUATION.md: the held-out takes warped onto held-out music, scored against
    their dance beats, FID against the training clips."""
    reference = ClipFeatures.of(training_clips(dataset, max_clips=200))
    row = score_row(REAL_LABEL, real_test_clips(dataset), reference, resamples=300)
    # Warped onto constant-tempo music, real motion follows it about as often as the prototype's
    # 0.64 and locks to it at least as well as its 0.20; against another clip's music it does not.
    assert 0.55 <= row.tempo_fraction <= 0.8
    assert row.plv >= 0.15 and row.plv_shuffled < 0.08 and row.plv_gap.low > 0
    assert row.tempo_gap.low > 0
