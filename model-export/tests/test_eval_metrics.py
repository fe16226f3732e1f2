"""Each metric of metrics.py on motions whose answer is known by construction."""

import numpy as np
import pytest

from duodance_train import metrics as m
from duodance_train.constants import FPS, N_JOINTS
from eval_synthetic import STANDING_POSE, facing_pair, stepping_couple


def _reference_kinetic_features(positions, fps):
    """Bailando's per-frame loops written out literally (with the intended acceleration), to check
    the vectorised version against."""
    p = positions - positions[:1, :1]
    frames, dt, w = len(p), 1.0 / fps, 2
    out = []
    for joint in range(p.shape[1]):
        h = v = e = 0.0
        for i in range(1, frames):
            steps = [p[i + j, joint] - p[i + j - 1, joint] for j in range(-w, w + 1)
                     if i + j - 1 >= 0 and i + j < frames]
            velocity = np.mean(steps, axis=0) / dt
            h += velocity[0] ** 2 + velocity[2] ** 2
            v += velocity[1] ** 2
            acc = [(p[i + j + 1, joint] - 2 * p[i + j, joint] + p[i + j - 1, joint]) / dt**2
                   for j in range(-w, w + 1) if i + j - 1 >= 0 and i + j + 1 < frames]
            e += np.linalg.norm(np.mean(acc, axis=0))
        out += [h / (frames - 1), v / (frames - 1), e / (frames - 1)]
    return np.array(out)


def _random_smooth_motion(frames, seed):
    rng = np.random.default_rng(seed)
    drift = np.cumsum(rng.normal(0, 0.01, size=(frames, N_JOINTS, 3)), axis=0)
    return STANDING_POSE + drift


def test_kinetic_features_equal_the_literal_reference_loops():
    motion = _random_smooth_motion(24, seed=0)
    np.testing.assert_allclose(m.kinetic_features(motion), _reference_kinetic_features(motion, FPS),
                               rtol=1e-10, atol=1e-12)


def test_kinetic_features_of_constant_velocity():
    t = np.arange(60)[:, None, None] / FPS
    motion = STANDING_POSE + t * np.array([0.3, 0.4, 0.0])  # 0.5 m/s: 0.3 horizontal, 0.4 up
    features = m.kinetic_features(motion).reshape(N_JOINTS, 3)
    np.testing.assert_allclose(features[:, 0], 0.09)
    np.testing.assert_allclose(features[:, 1], 0.16)
    np.testing.assert_allclose(features[:, 2], 0.0, atol=1e-9)


# Bailando's geometric features frame by frame, one reference helper per feature kind (the
# reference's argument conventions: f_move reads names 1–3, f_nmove names 1–4, …).
_NAMES = ["root", "lhip", "rhip", "belly", "lknee", "rknee", "spine", "lankle", "rankle", "chest",
          "ltoes", "rtoes", "neck", "linshoulder", "rinshoulder", "head", "lshoulder", "rshoulder",
          "lelbow", "relbow", "lwrist", "rwrist"]
_HL, _SW, _HW = m.SMPL_HUMERUS_LENGTH, m.SMPL_SHOULDER_WIDTH, m.SMPL_HIP_WIDTH
_FEATURES = [
    ("nmove", "neck", "rhip", "lhip", "rwrist", 1.8 * _HL), ("nmove", "neck", "lhip", "rhip", "lwrist", 1.8 * _HL),
    ("nplane", "chest", "neck", "neck", "rwrist", 0.2 * _HL), ("nplane", "chest", "neck", "neck", "lwrist", 0.2 * _HL),
    ("move", "belly", "chest", "chest", "rwrist", 1.8 * _HL), ("move", "belly", "chest", "chest", "lwrist", 1.8 * _HL),
    ("angle", "relbow", "rshoulder", "relbow", "rwrist", (0, 110)),
    ("angle", "lelbow", "lshoulder", "lelbow", "lwrist", (0, 110)),
    ("nplane", "lshoulder", "rshoulder", "lwrist", "rwrist", 2.5 * _SW),
    ("move", "lwrist", "rwrist", "rwrist", "lwrist", 1.4 * _HL), ("move", "rwrist", "root", "lwrist", "root", 1.4 * _HL),
    ("move", "lwrist", "root", "rwrist", "root", 1.4 * _HL), ("fast", "rwrist", 2.5 * _HL), ("fast", "lwrist", 2.5 * _HL),
    ("plane", "root", "lhip", "ltoes", "rankle", 0.38 * _HL), ("plane", "root", "rhip", "rtoes", "lankle", 0.38 * _HL),
    ("nplane", "zero", "y_unit", "y_min", "rankle", 1.2 * _HL), ("nplane", "zero", "y_unit", "y_min", "lankle", 1.2 * _HL),
    ("nplane", "lhip", "rhip", "lankle", "rankle", 2.1 * _HW),
    ("angle", "rknee", "rhip", "rknee", "rankle", (0, 110)), ("angle", "lknee", "lhip", "lknee", "lankle", (0, 110)),
    ("fast", "rankle", 2.5 * _HL), ("fast", "lankle", 2.5 * _HL),
    ("angle", "neck", "root", "rshoulder", "relbow", (25, 180)), ("angle", "neck", "root", "lshoulder", "lelbow", (25, 180)),
    ("angle", "neck", "root", "rhip", "rknee", (50, 180)), ("angle", "neck", "root", "lhip", "lknee", (50, 180)),
    ("plane", "rankle", "neck", "lankle", "root", 0.5 * _HL), ("angle", "neck", "root", "zero", "y_unit", (70, 110)),
    ("nplane", "zero", "minus_y_unit", "y_min", "rwrist", -1.2 * _HL),
    ("nplane", "zero", "minus_y_unit", "y_min", "lwrist", -1.2 * _HL), ("fast", "root", 2.3 * _HL),
]


def _reference_geometric_features(positions, fps):
    p = positions - positions[:1, :1]
    dt = 1.0 / fps

    def at(frame, name):
        if name in ("zero", "y_unit", "minus_y_unit"):
            return {"zero": np.zeros(3), "y_unit": np.array([0.0, 1, 0]), "minus_y_unit": np.array([0.0, -1, 0])}[name]
        if name == "y_min":
            return np.array([0.0, p[frame][:, 1].min(), 0.0])
        return p[frame][_NAMES.index(name)]

    out = []
    for f in range(1, len(p)):
        row = []
        for kind, *names, threshold in _FEATURES:
            cur = [at(f, n) for n in names]
            prev = [at(f - 1, n) for n in names]
            if kind == "move":
                velocity = ((cur[2] - cur[0]) - (prev[2] - prev[0])) / dt
                direction = cur[1] - cur[0]
                row.append(velocity @ direction / np.linalg.norm(direction) > threshold)
            elif kind == "nmove":
                velocity = ((cur[3] - cur[0]) - (prev[3] - prev[0])) / dt
                normal = np.cross(cur[2] - cur[0], cur[1] - cur[0])
                row.append(velocity @ normal / np.linalg.norm(normal) > threshold)
            elif kind == "plane":
                normal = np.cross(cur[2] - cur[0], cur[1] - cur[0])
                row.append(normal @ (cur[3] - cur[0]) / np.linalg.norm(normal) > threshold)
            elif kind == "nplane":
                normal = cur[1] - cur[0]
                row.append(normal @ (cur[3] - cur[2]) / np.linalg.norm(normal) > threshold)
            elif kind == "angle":
                a, b = cur[1] - cur[0], cur[3] - cur[2]
                angle = np.degrees(np.arccos(a @ b / (np.linalg.norm(a) * np.linalg.norm(b))))
                row.append(threshold[0] < angle < threshold[1])
            else:  # fast: names = [joint]
                row.append(np.linalg.norm(cur[0] - prev[0]) / dt > threshold)
        out.append(row)
    return np.asarray(out, dtype=np.float64).mean(axis=0)


def test_geometric_features_equal_the_literal_reference_loops():
    rng = np.random.default_rng(5)
    # Lively random motion so that every kind of feature switches on and off.
    motion = STANDING_POSE + np.cumsum(rng.normal(0, 0.05, size=(40, N_JOINTS, 3)), axis=0)
    expected = _reference_geometric_features(motion, FPS)
    np.testing.assert_array_equal(m.geometric_features(motion), expected)
    assert 0.0 < expected.mean() < 1.0


def test_geometric_features_of_a_still_standing_body():
    features = m.geometric_features(np.broadcast_to(STANDING_POSE, (30, N_JOINTS, 3)))
    assert features.shape == (32,)
    assert set(np.unique(features)) <= {0.0, 1.0}  # a still pose holds each feature always or never
    fast = [12, 13, 21, 22, 31]  # wrists, ankles, root fast: nothing moves
    assert np.all(features[fast] == 0.0)
    assert features[28] == 0.0  # 'lying': the spine is vertical, not 70°–110° from the up axis


def test_geometric_feature_counts_fast_wrist_frames():
    motion = np.broadcast_to(STANDING_POSE, (31, N_JOINTS, 3)).copy()
    motion[16:, m.R_WRIST, 0] += np.arange(15) * 0.1  # 3 m/s from frame 16 on
    features = m.geometric_features(motion)
    assert features[12] == pytest.approx(14 / 30)  # rwrist fast on 14 of the 30 frame pairs
    assert features[13] == 0.0


def test_frechet_distance_zero_for_identical_sets_and_squared_shift_for_shifted_ones():
    rng = np.random.default_rng(1)
    a = rng.normal(size=(200, 5))
    assert m.frechet_distance(a, a) == pytest.approx(0.0, abs=1e-6)
    shift = np.array([1.0, 2.0, 0.0, 0.0, 0.0])
    assert m.frechet_distance(a + shift, a) == pytest.approx(5.0, rel=1e-6)


def test_frechet_distance_of_rank_deficient_sets_is_finite():
    rng = np.random.default_rng(2)
    a, b = rng.normal(size=(6, 20)), rng.normal(size=(7, 20))  # fewer samples than dims
    value = m.frechet_distance(a, b)
    assert np.isfinite(value) and value > 0


def test_diversity_and_multimodality():
    points = np.array([[0.0, 0.0], [3.0, 4.0], [6.0, 8.0]])
    assert m.mean_pairwise_distance(points) == pytest.approx((5 + 10 + 5) / 3)
    identical = np.zeros((4, 3, 2))
    assert m.multimodality(identical) == 0.0
    assert m.multimodality(np.stack([points, points])) == pytest.approx(20 / 3)


def test_distribution_scores_normalise_by_the_reference():
    rng = np.random.default_rng(3)
    reference = rng.normal(scale=100.0, size=(300, 4))  # raw scale must not matter
    scores = m.distribution_scores(reference, reference)
    assert scores.fid == pytest.approx(0.0, abs=1e-6)
    # Unit-variance 4-d Gaussian: mean distance between two samples ≈ 2.66 (= √2·E|N(0, I₄)|).
    assert scores.diversity == pytest.approx(2.66, rel=0.05)


def test_beat_align_score():
    beats = np.array([10.0, 25.0, 40.0])
    assert m.beat_align_score(beats, beats) == pytest.approx(1.0)
    assert m.beat_align_score(beats, beats + 3) == pytest.approx(np.exp(-0.5))
    assert m.beat_align_score(beats, np.array([])) == 0.0


def test_velocity_minima_of_a_stepping_body_sit_between_steps():
    couple, beats = stepping_couple(120.0, frames=150)
    minima = m.kinematic_velocity_minima(couple[0])
    assert minima.size >= 5
    # Each foot rests from its beat until the next swing starts 0.4 beat (6 frames) later: every
    # minimum of the smoothed speed lies near the middle of a rest.
    rest_centres = beats + 3.0
    assert m.beat_align_score(minima.astype(float), rest_centres) > 0.8


def test_beat_echo_degree_of_partners_stepping_together():
    couple, _ = stepping_couple(140.0)
    assert m.beat_echo_degree(couple) == pytest.approx(1.0)


def test_pfc_zero_without_root_acceleration():
    assert m.physical_foot_contact(facing_pair(40)[0]) == 0.0
    gliding = facing_pair(40)[0] + (np.arange(40) ** 2 * 1e-3)[:, None, None] * np.array([1.0, 0, 0])
    assert m.physical_foot_contact(gliding) > 0.0  # root accelerating while both feet slide


def test_mean_joint_acceleration():
    t = np.arange(30)[:, None, None] / FPS
    assert m.mean_joint_acceleration(STANDING_POSE + t * np.array([1.0, 0, 0])) == pytest.approx(0.0, abs=1e-9)
    falling = STANDING_POSE + 0.5 * 9.81 * t**2 * np.array([0, -1.0, 0])
    assert m.mean_joint_acceleration(falling) == pytest.approx(9.81)


def test_duet_features_measure_partner_distance():
    couple = facing_pair(10, distance=0.8)
    features = m.duet_features(couple).reshape(10, 10)
    assert features[0, 0] == pytest.approx(0.8)  # pelvis to pelvis (both at x = 0)


def test_cross_penetration_and_hand_contact():
    apart = facing_pair(20, distance=1.0)
    assert m.cross_penetration_percent(apart) == 0.0
    overlapping = apart.copy()
    overlapping[1, 10:] = overlapping[0, 10:]  # the follow walks into the lead for half the clip
    assert m.cross_penetration_percent(overlapping) == pytest.approx(50.0)
    holding = facing_pair(20, distance=0.7)  # wrists at z = 0.05 and 0.65: 0.6 m apart
    assert m.hand_contact_percent(holding) == 0.0
    holding[1, :5, m.R_WRIST] = holding[0, :5, m.L_WRIST] + np.array([0.0, 0.0, 0.1])
    assert m.hand_contact_percent(holding) == pytest.approx(25.0)


def test_foot_skating_of_a_gliding_body():
    still = facing_pair(31)[0]
    assert m.foot_skating_percent(still) == 0.0
    glide = still + (np.arange(31) * 0.05)[:, None, None] * np.array([1.0, 0.0, 0.0])
    assert m.foot_skating_percent(glide) == pytest.approx(100.0 * 29 / 30)


@pytest.mark.parametrize("bad", [np.zeros((10, 21, 3)), np.zeros((2, 22, 3)),
                                 np.full((10, 22, 3), np.nan)])
def test_bad_positions_are_a_typed_error(bad):
    with pytest.raises(m.MetricInputError):
        m.kinetic_features(bad)
    with pytest.raises(m.MetricInputError):
        m.cross_penetration_percent(np.stack([bad, bad, bad]))  # three dancers


def test_dimensions_constant_in_the_reference_are_left_out():
    rng = np.random.default_rng(4)
    reference = np.column_stack([rng.normal(size=50), np.zeros(50)])  # dim 1 never fires
    candidate = np.column_stack([rng.normal(size=50), np.ones(50)])
    reference_n, candidate_n = m.normalize_by_reference(reference, candidate)
    assert reference_n.shape == candidate_n.shape == (50, 1)
    assert m.distribution_scores(reference, candidate).fid < 1.0
