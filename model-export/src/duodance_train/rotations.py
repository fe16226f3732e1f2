"""Rotation maths for the data pipeline, on numpy arrays of any leading shape.

Convention everywhere: rotation matrices act on column vectors (``v_world = R @ v_local``), so a
chain composes left to right from the root (``G_child = G_parent @ L_child``). Angles in radians
unless a name says ``_deg``. Quaternions are ``[w, x, y, z]`` internally (unit, ``w >= 0`` not
enforced); only slerp uses them.
"""

from __future__ import annotations

import numpy as np


def axis_rotation(axis: str, angle: np.ndarray) -> np.ndarray:
    """Rotation about a principal axis ``"x" | "y" | "z"`` by ``angle`` (radians): ``[..., 3, 3]``."""
    angle = np.asarray(angle, dtype=np.float64)
    c, s = np.cos(angle), np.sin(angle)
    one, zero = np.ones_like(angle), np.zeros_like(angle)
    if axis == "x":
        rows = [[one, zero, zero], [zero, c, -s], [zero, s, c]]
    elif axis == "y":
        rows = [[c, zero, s], [zero, one, zero], [-s, zero, c]]
    elif axis == "z":
        rows = [[c, -s, zero], [s, c, zero], [zero, zero, one]]
    else:
        raise ValueError(f"unknown rotation axis {axis!r}")
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def euler_to_matrix(angles_deg: np.ndarray, order: str) -> np.ndarray:
    """Intrinsic Euler angles as in BVH/ASF: ``order="ZXY"`` means ``Rz @ Rx @ Ry``.

    angles_deg: ``[..., 3]`` in the same order as ``order``; returns ``[..., 3, 3]``.
    """
    angles = np.deg2rad(np.asarray(angles_deg, dtype=np.float64))
    result = None
    for i, axis in enumerate(order.lower()):
        r = axis_rotation(axis, angles[..., i])
        result = r if result is None else result @ r
    return result


def yaw_rotation(theta: np.ndarray) -> np.ndarray:
    """``R_y(theta)``: maps +Z to ``(sin θ, 0, cos θ)``. theta: ``[...]`` → ``[..., 3, 3]``."""
    return axis_rotation("y", theta)


def matrix_to_rot6d(rot: np.ndarray) -> np.ndarray:
    """First two rows, row-major (pytorch3d): ``[..., 3, 3]`` → ``[..., 6]``."""
    return rot[..., :2, :].reshape(*rot.shape[:-2], 6)


def rot6d_to_matrix(rot6d: np.ndarray) -> np.ndarray:
    """Gram–Schmidt decode of :func:`matrix_to_rot6d`: ``[..., 6]`` → ``[..., 3, 3]``.

    Row 0 normalised, row 1 orthogonalised against it and normalised, row 2 = row0 × row1.
    """
    a, b = rot6d[..., :3], rot6d[..., 3:6]
    row0 = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b - (row0 * b).sum(-1, keepdims=True) * row0
    row1 = b / np.linalg.norm(b, axis=-1, keepdims=True)
    row2 = np.cross(row0, row1)
    return np.stack([row0, row1, row2], axis=-2)


def rotation_between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The smallest rotation taking direction ``u`` to direction ``v`` (``[..., 3]`` → ``[..., 3, 3]``).

    Rodrigues' formula; for opposite vectors it turns by π about an axis perpendicular to ``u``.
    Zero-length inputs give the identity.
    """
    u = np.asarray(u, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    nu = np.linalg.norm(u, axis=-1, keepdims=True)
    nv = np.linalg.norm(v, axis=-1, keepdims=True)
    degenerate = (nu[..., 0] < 1e-12) | (nv[..., 0] < 1e-12)
    u = u / np.where(nu < 1e-12, 1.0, nu)
    v = v / np.where(nv < 1e-12, 1.0, nv)
    axis = np.cross(u, v)
    cos = np.clip((u * v).sum(-1), -1.0, 1.0)
    opposite = cos < -1.0 + 1e-9
    # For opposite vectors pick any axis perpendicular to u.
    helper = np.where(np.abs(u[..., :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    perpendicular = np.cross(u, helper)
    perpendicular /= np.linalg.norm(perpendicular, axis=-1, keepdims=True)
    k = _skew(axis)
    eye = np.broadcast_to(np.eye(3), k.shape)
    scale = (1.0 / (1.0 + np.where(opposite, 0.0, cos)))[..., None, None]
    rot = eye + k + k @ k * scale
    flip = 2.0 * perpendicular[..., :, None] * perpendicular[..., None, :] - eye
    rot = np.where(opposite[..., None, None], flip, rot)
    return np.where(degenerate[..., None, None], eye, rot)


def _skew(v: np.ndarray) -> np.ndarray:
    zero = np.zeros_like(v[..., 0])
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    return np.stack(
        [np.stack([zero, -z, y], -1), np.stack([z, zero, -x], -1), np.stack([-y, x, zero], -1)], -2
    )


def matrix_to_quaternion(rot: np.ndarray) -> np.ndarray:
    """``[..., 3, 3]`` → ``[..., 4]`` as ``[w, x, y, z]`` (Shepperd's method, numerically stable)."""
    m = rot
    trace = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    candidates = np.stack(
        [
            np.stack([1 + trace, m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0],
                      m[..., 1, 0] - m[..., 0, 1]], -1),
            np.stack([m[..., 2, 1] - m[..., 1, 2], 1 + m[..., 0, 0] - m[..., 1, 1] - m[..., 2, 2],
                      m[..., 0, 1] + m[..., 1, 0], m[..., 0, 2] + m[..., 2, 0]], -1),
            np.stack([m[..., 0, 2] - m[..., 2, 0], m[..., 0, 1] + m[..., 1, 0],
                      1 - m[..., 0, 0] + m[..., 1, 1] - m[..., 2, 2], m[..., 1, 2] + m[..., 2, 1]], -1),
            np.stack([m[..., 1, 0] - m[..., 0, 1], m[..., 0, 2] + m[..., 2, 0],
                      m[..., 1, 2] + m[..., 2, 1], 1 - m[..., 0, 0] - m[..., 1, 1] + m[..., 2, 2]], -1),
        ],
        -2,
    )
    diagonal = np.stack([trace, m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]], -1)
    best = np.argmax(diagonal, axis=-1)
    q = np.take_along_axis(candidates, best[..., None, None], axis=-2)[..., 0, :]
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quaternion_to_matrix(q: np.ndarray) -> np.ndarray:
    """``[..., 4]`` ``[w, x, y, z]`` (any norm) → ``[..., 3, 3]``."""
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def slerp_matrices(a: np.ndarray, b: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """Spherical interpolation from ``a`` (weight 0) to ``b`` (weight 1).

    a, b: ``[..., 3, 3]``; weight: broadcastable to ``a.shape[:-2]``.
    """
    qa, qb = matrix_to_quaternion(a), matrix_to_quaternion(b)
    dot = (qa * qb).sum(-1)
    qb = np.where(dot[..., None] < 0, -qb, qb)  # shortest path
    dot = np.abs(dot)
    weight = np.asarray(weight, dtype=np.float64)[..., None]
    angle = np.arccos(np.clip(dot, -1.0, 1.0))[..., None]
    sin = np.sin(angle)
    near = sin < 1e-6
    safe = np.where(near, 1.0, sin)
    wa = np.where(near, 1.0 - weight, np.sin((1.0 - weight) * angle) / safe)
    wb = np.where(near, weight, np.sin(weight * angle) / safe)
    return quaternion_to_matrix(wa * qa + wb * qb)
