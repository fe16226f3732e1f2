"""The 262-d representation: exact inverse, FK reproduction, mirroring, canonicalisation (§2, §3)."""

import numpy as np
import pytest

from duodance_train import cmu_salsa, representation as rep
from duodance_train.cmu_salsa import matrix_to_euler_deg, take_pair_motion
from duodance_train.skeleton import per_joint_rotations
from duodance_train.constants import CONTACT, DIMS_PER_DANCER, PAIR_DIMS, PARENTS
from duodance_train.rotations import (
    euler_to_matrix, matrix_to_rot6d, rot6d_to_matrix, rotation_between, slerp_matrices, yaw_rotation,
)

pytestmark = pytest.mark.skipif(not cmu_salsa.DEFAULT_DATA_DIR.exists(), reason="no CMU data")


@pytest.fixture(scope="module")
def take10():
    return take_pair_motion("10")


def test_positions_round_trip_within_1mm(take10):
    pair, dancers = take10
    assert pair.shape[1] == PAIR_DIMS and pair.dtype == np.float32
    for i, role in enumerate(("lead", "follow")):
        decoded = rep.positions_of(pair[:, i * DIMS_PER_DANCER:(i + 1) * DIMS_PER_DANCER])
        assert np.abs(decoded - dancers[role].positions).max() < 1e-3


def test_fk_from_rotations_reproduces_positions_within_1cm(take10):
    pair, dancers = take10
    for i, role in enumerate(("lead", "follow")):
        x = pair[:, i * DIMS_PER_DANCER:(i + 1) * DIMS_PER_DANCER]
        rebuilt = rep.fk_positions(x, dancers[role].offsets)
        assert np.linalg.norm(rebuilt - rep.positions_of(x), axis=-1).max() < 0.01


def test_per_joint_rotations_for_gltf_reproduce_positions(take10):
    _, dancers = take10
    dancer = dancers["lead"]
    rotations = per_joint_rotations(dancer.bone_rotations)
    rebuilt = np.zeros_like(dancer.positions)
    rebuilt[:, 0] = dancer.positions[:, 0]
    for j in range(1, 22):
        parent = PARENTS[j]
        rebuilt[:, j] = rebuilt[:, parent] + rotations[:, parent] @ dancer.offsets[j]
    assert np.linalg.norm(rebuilt - dancer.positions, axis=-1).max() < 0.01


def test_velocities_and_contacts(take10):
    pair, _ = take10
    x = pair[:, :DIMS_PER_DANCER]
    pos = rep.positions_of(x)
    vel = x[:, 66:132].reshape(-1, 22, 3)
    np.testing.assert_allclose(vel[:-1], pos[1:] - pos[:-1], atol=1e-5)
    np.testing.assert_allclose(vel[-1], vel[-2])
    contacts = x[:, CONTACT]
    assert set(np.unique(contacts)) <= {0.0, 1.0}
    assert 0.2 < contacts.mean() < 0.95  # dancers stand on their feet, and lift them
    lifted = pos[:, 10, 1] > 0.05
    assert contacts[lifted, 1].max() == 0.0  # a toe above 5 cm is never in contact


def test_mirror_is_an_involution_and_consistent_with_fk(take10):
    pair, dancers = take10
    x = pair[:, :DIMS_PER_DANCER]
    mirrored = rep.mirror(x)
    np.testing.assert_allclose(rep.mirror(mirrored), x, atol=1e-6)
    pos, mpos = rep.positions_of(x), rep.positions_of(mirrored)
    np.testing.assert_allclose(mpos[:, 1, 0], -pos[:, 2, 0], atol=1e-6)  # new left hip = old right hip, x flipped
    rebuilt = rep.fk_positions(mirrored, dancers["lead"].offsets)
    assert np.linalg.norm(rebuilt - mpos, axis=-1).max() < 0.01  # the DAZ figure is symmetric to 2 mm


def test_swap_dancers():
    pair = np.arange(2 * PAIR_DIMS, dtype=np.float32).reshape(2, PAIR_DIMS)
    swapped = rep.swap_dancers(pair)
    np.testing.assert_array_equal(swapped[:, :DIMS_PER_DANCER], pair[:, DIMS_PER_DANCER:])
    np.testing.assert_array_equal(rep.swap_dancers(swapped), pair)


def test_canonicalize_puts_the_lead_at_the_origin_facing_z(take10):
    pair, dancers = take10
    window = pair[100:250]
    canon = rep.canonicalize(window, 0)
    lead = rep.positions_of(canon[0, :DIMS_PER_DANCER])
    assert abs(lead[0, 0]) < 1e-5 and abs(lead[0, 2]) < 1e-5
    assert abs(rep.heading(lead)) < 1e-5
    # Rigid: distances within and between dancers are unchanged, heights too.
    before, after = rep.positions_of(window[:, DIMS_PER_DANCER:]), rep.positions_of(canon[:, DIMS_PER_DANCER:])
    np.testing.assert_allclose(after[..., 1], before[..., 1], atol=1e-5)
    np.testing.assert_allclose(np.linalg.norm(after[:, 0] - rep.positions_of(canon[:, :DIMS_PER_DANCER])[:, 0], axis=-1),
                               np.linalg.norm(before[:, 0] - rep.positions_of(window[:, :DIMS_PER_DANCER])[:, 0], axis=-1),
                               atol=1e-5)
    # Rotations decode to the same FK after the move (the facing moves with the positions).
    rebuilt = rep.fk_positions(canon[:, DIMS_PER_DANCER:], dancers["follow"].offsets)
    assert np.linalg.norm(rebuilt - after, axis=-1).max() < 0.01
    np.testing.assert_allclose(rep.canonical_transform(window[0]).inverse().apply(canon), window, atol=1e-4)


def test_heading_convention():
    # A character at rest faces +Z with its left side at +X: right − left points to −X.
    pos = np.zeros((22, 3))
    pos[1], pos[2], pos[16], pos[17] = [0.1, 0, 0], [-0.1, 0, 0], [0.2, 0, 0], [-0.2, 0, 0]
    assert rep.heading(pos) == pytest.approx(0.0)
    turned = pos @ yaw_rotation(0.7).T
    assert rep.heading(turned) == pytest.approx(0.7)


def test_bad_shapes_are_typed_errors():
    with pytest.raises(rep.RepresentationError):
        rep.encode(np.zeros((5, 21, 3)), np.zeros((5, 21, 3, 3)))
    with pytest.raises(rep.RepresentationError):
        rep.encode(np.zeros((5, 22, 3)), np.zeros((5, 22, 3)))


def test_rotation_helpers():
    rng = np.random.default_rng(1)
    angles = rng.uniform(-170, 170, (50, 3))
    angles[:, 1] = rng.uniform(-85, 85, 50)
    for order in ("ZXY", "ZYX"):
        rot = euler_to_matrix(angles, order)
        back = np.stack([euler_to_matrix(matrix_to_euler_deg(r, order), order) for r in rot])
        np.testing.assert_allclose(back, rot, atol=1e-9)
    rot = euler_to_matrix(angles, "ZXY")
    np.testing.assert_allclose(rot6d_to_matrix(matrix_to_rot6d(rot)), rot, atol=1e-12)
    np.testing.assert_allclose(matrix_to_rot6d(rot)[:, :3], rot[:, 0, :])  # rows, not columns
    u, v = rng.normal(size=(50, 3)), rng.normal(size=(50, 3))
    r = rotation_between(u, v)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", r, u / np.linalg.norm(u, axis=1, keepdims=True)),
                               v / np.linalg.norm(v, axis=1, keepdims=True), atol=1e-9)
    np.testing.assert_allclose(rotation_between(u, -u) @ u[..., None], -u[..., None], atol=1e-9)
    half = slerp_matrices(np.eye(3), yaw_rotation(1.0), 0.5)
    np.testing.assert_allclose(half, yaw_rotation(0.5), atol=1e-12)
