"""The memorisation check (nearest training clip) and the FID breakdown by dimension."""

import numpy as np
import pytest

from duodance_train import memorisation, metrics
from duodance_train.rotations import yaw_rotation
from eval_synthetic import stepping_couple

CLIP = 150


def _moved(couple: np.ndarray, yaw: float, offset) -> np.ndarray:
    """The same couple turned about +Y and moved on the floor."""
    return couple @ yaw_rotation(np.float64(yaw)).T + np.asarray(offset, dtype=np.float64)


def test_a_training_clip_turned_and_moved_is_at_distance_zero():
    couple = stepping_couple(120.0, frames=600)[0]
    library = memorisation.clip_library([couple], CLIP)
    assert library.shape == (len(range(0, 600 - CLIP + 1, memorisation.WINDOW_STRIDE_FRAMES)), 2,
                             CLIP // memorisation.FRAME_STEP, 22, 3)
    clip = _moved(couple[:, 60:60 + CLIP], 1.1, [3.0, 0.0, -2.0])
    assert memorisation.nearest_distance(clip, library) < 1e-5


def test_a_different_dance_is_far_and_the_shares_rank_it():
    library = memorisation.clip_library([stepping_couple(120.0, frames=600)[0]], CLIP)
    other = stepping_couple(170.0, frames=CLIP, phase_frames=7.0)[0].copy()
    other[1] += [0.5, 0.0, 0.0]  # the follow half a metre further away
    distance = memorisation.nearest_distance(other, library)
    assert distance > 0.1
    scores = memorisation.score_nearest("x", np.array([distance, 0.0, 0.0]), real_p10_m=0.01)
    assert (scores.clips, scores.below_real_p10) == (3, pytest.approx(2 / 3))


def test_a_clip_of_another_length_is_refused():
    library = memorisation.clip_library([stepping_couple(120.0, frames=300)[0]], CLIP)
    with pytest.raises(ValueError, match="does not match"):
        memorisation.nearest_distance(stepping_couple(120.0, frames=100)[0], library)


def test_a_pose_the_reference_almost_never_holds_makes_the_frechet_distance():
    rng = np.random.default_rng(0)
    reference = rng.uniform(0.2, 0.8, size=(200, 4))
    reference[:, 2] = 0.0
    reference[0, 2] = 0.05  # held once: a tiny std
    other = rng.uniform(0.2, 0.8, size=(60, 4))
    other[:, 2] = rng.uniform(0.0, 0.1, size=60)
    shares = metrics.frechet_diagonal_shares(reference, other)
    assert shares[0][0] == 2 and shares[0][1] > 0.9
    assert sum(share for _, share in shares) == pytest.approx(1.0)
    assert len(metrics.GEOMETRIC_FEATURE_NAMES) == 32
