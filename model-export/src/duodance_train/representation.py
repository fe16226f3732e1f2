"""The 262-d per-dancer motion representation (InterGen, non-canonical) and its exact inverse.

Layout per dancer and frame (docs/contracts.md §2; slices in constants.py):

- ``[0:66]``   global joint positions, joint-major, metres (Y-up, both dancers in one world frame);
- ``[66:132]`` velocities ``pos[t+1] − pos[t]`` in metres per frame (30 fps); the last frame repeats
  the previous velocity;
- ``[132:258]`` ``L_1 … L_21`` as 6D = rows 0 and 1 of each 3×3 matrix, row-major. ``L_j`` is the
  rotation of the bone ending at joint j relative to its parent's bone, the root's bone rotation
  being the facing ``R_y(θ)``; FK and its composition order are in :mod:`skeleton`;
- ``[258:262]`` foot contacts (0/1) of joints ``[7, 10, 8, 11]``.

Root orientation is not stored: ``θ`` comes from the positions of one frame exactly as in the
canonicalisation (§3): ``across = (p_rhip − p_lhip) + (p_rshoulder − p_lshoulder)`` with y = 0,
``forward = (across.z, 0, −across.x)``, ``θ = atan2(forward.x, forward.z)``. Decoding therefore is
``positions = x[0:66]`` (exact), and FK(offsets, ``x[0:3]``, ``R_y(θ)``, 6D) reproduces the same
positions (to float error on the CMU data, checked within 1 cm by the tests).

Foot contacts follow InterGen's rule: a foot joint is in contact at frame t when it moves less than
:data:`CONTACT_SPEED_M_PER_FRAME` to frame t+1 and is below its height threshold above the floor
(y = 0): 0.12 m for ankles, 0.05 m for the toe joints.

A pair frame is 524 values, lead | follow; :func:`canonicalize` implements §3 on ``[T, 524]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .constants import CONTACT, CONTACT_JOINTS, DIMS_PER_DANCER, N_JOINTS, PARENTS, POS, ROT, VEL
from .rotations import matrix_to_rot6d, rot6d_to_matrix, yaw_rotation
from .skeleton import MIRROR_JOINTS, forward_kinematics

LEFT_HIP, RIGHT_HIP, LEFT_SHOULDER, RIGHT_SHOULDER = 1, 2, 16, 17
CONTACT_SPEED_M_PER_FRAME = np.sqrt(0.001)  # InterGen: squared displacement < 0.001 m² per frame
CONTACT_HEIGHT_M = np.array([0.12, 0.05, 0.12, 0.05])  # ankle, toe, ankle, toe (CONTACT_JOINTS order)


class RepresentationError(ValueError):
    """An array does not have the representation's shape."""


def _check_positions(positions: np.ndarray) -> None:
    if positions.ndim != 3 or positions.shape[1:] != (N_JOINTS, 3) or positions.shape[0] < 2:
        raise RepresentationError(f"positions must be [frames ≥ 2, {N_JOINTS}, 3], got {positions.shape}")


def heading(positions: np.ndarray) -> np.ndarray:
    """Facing angle θ per frame from hips and shoulders (§3). positions: ``[..., 22, 3]`` → ``[...]``."""
    across = (positions[..., RIGHT_HIP, :] - positions[..., LEFT_HIP, :]) + (
        positions[..., RIGHT_SHOULDER, :] - positions[..., LEFT_SHOULDER, :]
    )
    # forward = up × across = (across.z, 0, −across.x); normalisation does not change atan2.
    return np.arctan2(across[..., 2], -across[..., 0])


def velocities(positions: np.ndarray) -> np.ndarray:
    """``pos[t+1] − pos[t]`` per frame, last frame repeating the previous one: ``[F, 22, 3]``."""
    vel = np.diff(positions, axis=0)
    return np.concatenate([vel, vel[-1:]], axis=0)


def foot_contacts(positions: np.ndarray) -> np.ndarray:
    """InterGen's contact labels ``[F, 4]`` (0/1) for :data:`CONTACT_JOINTS`; the floor is y = 0."""
    feet = positions[:, CONTACT_JOINTS]
    speed = np.linalg.norm(velocities(positions)[:, CONTACT_JOINTS], axis=-1)
    return ((speed < CONTACT_SPEED_M_PER_FRAME) & (feet[..., 1] < CONTACT_HEIGHT_M)).astype(np.float32)


def local_rotations(positions: np.ndarray, bone_rotations: np.ndarray) -> np.ndarray:
    """``L_j = G_parent⁻¹ G_j`` for j = 1…21 with ``G_0`` replaced by the facing: ``[F, 21, 3, 3]``."""
    bones = bone_rotations.copy()
    bones[:, 0] = yaw_rotation(heading(positions))
    parents = np.asarray(PARENTS[1:])
    return np.swapaxes(bones[:, parents], -1, -2) @ bones[:, 1:]


def encode(positions: np.ndarray, bone_rotations: np.ndarray) -> np.ndarray:
    """One dancer's ``[F, 262]`` float32 from positions ``[F, 22, 3]`` (m) and bone rotations ``[F, 22, 3, 3]``."""
    _check_positions(positions)
    if bone_rotations.shape != positions.shape[:2] + (3, 3):
        raise RepresentationError(f"bone rotations must be {positions.shape[:2] + (3, 3)}, got {bone_rotations.shape}")
    frames = positions.shape[0]
    out = np.zeros((frames, DIMS_PER_DANCER), dtype=np.float64)
    out[:, POS] = positions.reshape(frames, -1)
    out[:, VEL] = velocities(positions).reshape(frames, -1)
    out[:, ROT] = matrix_to_rot6d(local_rotations(positions, bone_rotations)).reshape(frames, -1)
    out[:, CONTACT] = foot_contacts(positions)
    return out.astype(np.float32)


def positions_of(x: np.ndarray) -> np.ndarray:
    """The exact inverse for positions: ``[..., 262]`` → ``[..., 22, 3]``."""
    return x[..., POS].reshape(x.shape[:-1] + (N_JOINTS, 3))


def rotations_of(x: np.ndarray) -> np.ndarray:
    """Local rotations ``[..., 21, 3, 3]`` decoded from the 6D (Gram–Schmidt)."""
    return rot6d_to_matrix(x[..., ROT].reshape(x.shape[:-1] + (N_JOINTS - 1, 6)).astype(np.float64))


def fk_positions(x: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Positions ``[F, 22, 3]`` rebuilt by FK from the stored root position, facing and 6D rotations."""
    positions = positions_of(x).astype(np.float64)
    root_rotation = yaw_rotation(heading(positions))
    rebuilt, _ = forward_kinematics(offsets, positions[:, 0], root_rotation, rotations_of(x))
    return rebuilt


def mirror(x: np.ndarray) -> np.ndarray:
    """Left/right mirror image of one dancer ``[..., 262]``: x → −x and left ↔ right joints.

    Positions and velocities: negate x and permute joints. Rotations: ``L' = M L_{mirror(j)} M`` with
    ``M = diag(−1, 1, 1)``, which negates 6D entries R[0,1], R[0,2], R[1,0]. Contacts swap feet.
    Exact for a left/right symmetric skeleton (the DAZ figure is, to 2 mm at the head).
    """
    out = x.copy()
    perm = np.asarray(MIRROR_JOINTS)
    flip = np.array([-1.0, 1.0, 1.0], dtype=x.dtype)
    for part in (POS, VEL):
        joints = x[..., part].reshape(x.shape[:-1] + (N_JOINTS, 3))
        out[..., part] = (joints[..., perm, :] * flip).reshape(x.shape[:-1] + (-1,))
    rot = x[..., ROT].reshape(x.shape[:-1] + (N_JOINTS - 1, 6))
    rot = rot[..., perm[1:] - 1, :] * np.array([1, -1, -1, -1, 1, 1], dtype=x.dtype)
    out[..., ROT] = rot.reshape(x.shape[:-1] + (-1,))
    out[..., CONTACT] = x[..., CONTACT][..., [2, 3, 0, 1]]
    return out


def mirror_pair(pair: np.ndarray) -> np.ndarray:
    """Mirror both dancers of ``[..., 524]`` (roles kept: the lead stays the lead)."""
    return np.concatenate([mirror(pair[..., :DIMS_PER_DANCER]), mirror(pair[..., DIMS_PER_DANCER:])], axis=-1)


def swap_dancers(pair: np.ndarray) -> np.ndarray:
    """Dancer-order swap: ``lead | follow`` → ``follow | lead``."""
    return np.concatenate([pair[..., DIMS_PER_DANCER:], pair[..., :DIMS_PER_DANCER]], axis=-1)


@dataclass(frozen=True)
class Rigid:
    """p ↦ rotation · p + translation, rotation about +Y (§3's canonical transforms and the
    sampler's window transforms). rotation: (3, 3), translation: (3,)."""

    rotation: np.ndarray
    translation: np.ndarray

    @staticmethod
    def identity() -> "Rigid":
        return Rigid(np.eye(3), np.zeros(3))

    def inverse(self) -> "Rigid":
        return Rigid(self.rotation.T, -self.rotation.T @ self.translation)

    def then(self, other: "Rigid") -> "Rigid":
        """`other ∘ self`: apply self first."""
        return Rigid(other.rotation @ self.rotation, other.rotation @ self.translation + other.translation)

    def apply(self, motion: np.ndarray) -> np.ndarray:
        """motion: (..., 262·d) for d dancers → float64 of the same shape; positions move,
        velocities rotate, 6D rotations and contacts are unchanged (they are local to the dancer,
        and the facing that decodes them is re-derived from the moved positions)."""
        dancers = motion.shape[-1] // DIMS_PER_DANCER
        out = np.array(motion, dtype=np.float64).reshape(*motion.shape[:-1], dancers, DIMS_PER_DANCER)
        pos = out[..., POS].reshape(*out.shape[:-1], N_JOINTS, 3)
        vel = out[..., VEL].reshape(*out.shape[:-1], N_JOINTS, 3)
        out[..., POS] = (pos @ self.rotation.T + self.translation).reshape(*out.shape[:-1], -1)
        out[..., VEL] = (vel @ self.rotation.T).reshape(*out.shape[:-1], -1)
        return out.reshape(motion.shape)


def canonical_transform(frame: np.ndarray) -> Rigid:
    """§3's C_f from one frame whose first 262 values are the lead's."""
    return canonical_transform_of(positions_of(np.asarray(frame)[:DIMS_PER_DANCER]))


def canonical_transform_of(lead: np.ndarray) -> Rigid:
    """§3's C_f from the lead's joint positions ``[22, 3]`` at frame f: subtract the lead pelvis'
    (x, 0, z), then rotate by −θ (its heading) so the lead faces +Z."""
    lead = np.asarray(lead, dtype=np.float64)
    root = np.array([lead[0, 0], 0.0, lead[0, 2]])
    rotation = yaw_rotation(-float(heading(lead)))
    return Rigid(rotation, -rotation @ root)


def canonicalize(pair: np.ndarray, frame: int = 0) -> np.ndarray:
    """§3 canonical form of a pair window ``[T, 524]`` at ``frame``: lead pelvis at x = z = 0
    facing +Z (in ``pair``'s dtype)."""
    return canonical_transform(pair[frame]).apply(pair).astype(pair.dtype)
