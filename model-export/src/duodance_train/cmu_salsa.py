"""The CMU salsa duets (subjects 60 = lead, 61 = follow) with every fact of their README honoured.

Facts (``../shared/data/cmu-salsa/README.md``, all measured there):
- The files say 120 fps; the capture is **60 fps** (:data:`CAPTURE_FPS`). We keep every second frame
  to reach the model's 30 fps (exact sub-sampling, no interpolation).
- The two dancers are in **different units**: ``m per BVH unit = CMU unit / s`` with the fitted
  ``s`` per subject (lead 1.274 m, follow 1.192 m per unit). The whole file (offsets and root
  channels) is scaled, so each dancer keeps the DAZ figure's proportions at their own size.
- Y-up, rest pose faces +Z, the DAZ figure's left side at +X.
- The first :data:`DROP_FRAMES` frames are dropped (fingers jump out of the T-pose).
- Marker-swap glitches of the lead's feet: bursts of frame-to-frame jumps > 10 cm. They are found,
  not hard-coded (:func:`find_glitch_segments`), and repaired by interpolating every channel
  (slerp for rotations, linear for the root position) across the burst. On these files the bursts
  found coincide with the README's list when its frame numbers are read as file indices
  (ours + 3): 60_04 262–347, 60_09 379–391, 60_10 303–362, 60_11 211–215, 60_13 617–631,
  60_15 728–731 and 1805–1806 (see tests/test_data_cmu.py). A single jump that never comes back
  is fast stepping, not a glitch, and is kept.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .asfamc import read_amc, read_asf
from .bvh import BvhMotion, read_bvh
from .constants import CONTACT_JOINTS, FPS
from .representation import encode
from .rotations import euler_to_matrix, matrix_to_quaternion, quaternion_to_matrix, slerp_matrices
from .skeleton import rest_offsets_from_daz, retarget_daz

TAKES = ["01", "02", "03", "04", "05", "06", "07", "09", "10", "11", "12", "13", "14", "15"]
SUBJECTS = {"lead": "60", "follow": "61"}
CAPTURE_FPS = 60
DROP_FRAMES = 3
CMU_UNIT_M = 0.0254 / 0.45  # ASF "length 0.45": inches / 0.45 → 0.056444 m
# Fitted root scale per subject (P_bvh = s · P_cmu + R_root · d), README.
BVH_SCALE_S = {"lead": 0.044314, "follow": 0.047368}
METRES_PER_UNIT = {role: CMU_UNIT_M / s for role, s in BVH_SCALE_S.items()}  # 1.274 / 1.192
# Fitted d (file units, hip frame): the DAZ hip is the CMU root + R_root · d. The pelvis is the CMU root
# projected on the figure's mid-plane (d.x, 3 mm, dropped) so the skeleton stays left/right symmetric.
BVH_ROOT_D = {"lead": np.array([-0.0028, -0.1157, 0.0346]), "follow": np.array([0.0003, -0.0954, 0.0453])}
PELVIS_FROM_DAZ_HIP = {role: -d * np.array([0.0, 1.0, 1.0]) for role, d in BVH_ROOT_D.items()}

GLITCH_JUMP_M = 0.10  # a foot joint moving more than this between 60 fps frames is a marker swap
GLITCH_BURST_GAP = 12  # frames (0.2 s): jumps closer than this belong to one burst
GLITCH_JOINTS = ["lFoot", "rFoot", "lFoot_end", "rFoot_end"]

DEFAULT_DATA_DIR = Path(__file__).resolve().parents[3].parent / "shared" / "data" / "cmu-salsa"


class CmuSalsaError(ValueError):
    """A take is missing or inconsistent (e.g. lead and follow frame counts differ)."""


@dataclass
class DancerCapture:
    """One dancer of one take after the README's fixes, still at :data:`CAPTURE_FPS`."""

    bvh: BvhMotion  # hierarchy and offsets in file units
    values: np.ndarray  # [F, C] repaired channel values, first frames dropped
    metres_per_unit: float
    pelvis_offset_units: np.ndarray  # [3] pelvis relative to the DAZ hip, hip frame (≈ −d)
    repaired: list[tuple[int, int]]  # [start, stop) frame ranges that were interpolated


def take_path(data_dir: Path, role: str, take: str) -> Path:
    return Path(data_dir) / f"{SUBJECTS[role]}_{take}_scaled.bvh"


def find_glitch_segments(foot_positions_m: np.ndarray) -> list[tuple[int, int]]:
    """Bursts of marker-swap jumps: ``[start, stop)`` frame ranges to re-create by interpolation.

    foot_positions_m: ``[F, K, 3]`` positions of the foot joints in metres at 60 fps. A burst is two
    or more frame-to-frame jumps > :data:`GLITCH_JUMP_M` with gaps ≤ :data:`GLITCH_BURST_GAP`; the
    frames after its first jump up to its last jump are bad (the foot leaves and comes back).
    """
    step = np.linalg.norm(np.diff(foot_positions_m, axis=0), axis=-1).max(axis=1)
    jumps = np.nonzero(step > GLITCH_JUMP_M)[0]
    bursts: list[list[int]] = []
    for k in jumps:
        if bursts and k - bursts[-1][-1] <= GLITCH_BURST_GAP:
            bursts[-1].append(int(k))
        else:
            bursts.append([int(k)])
    return [(b[0] + 1, b[-1] + 1) for b in bursts if len(b) >= 2]


def interpolate_frames(bvh: BvhMotion, values: np.ndarray, segments: list[tuple[int, int]]) -> np.ndarray:
    """Replace frames ``[start, stop)`` by interpolation between frames ``start−1`` and ``stop``.

    Rotations are slerped per joint and re-expressed as Euler angles in each joint's channel order;
    position channels are interpolated linearly. A burst that reaches the last frame holds the
    frame before it.
    """
    out = values.copy()
    local = bvh.local_rotations(values)
    for start, stop in segments:
        before = start - 1
        after = stop if stop < len(values) else before
        weights = (np.arange(start, stop) - before) / max(after - before, 1)
        for frame, w in zip(range(start, stop), weights):
            out[frame] = (1 - w) * values[before] + w * values[after]
            rot = slerp_matrices(local[before], local[after], np.full(len(bvh.names), w))
            for j, (chans, cols) in enumerate(zip(bvh.channels, bvh.channel_slices())):
                rot_cols = [cols.start + k for k, c in enumerate(chans) if c.endswith("rotation")]
                if rot_cols:
                    order = "".join(c[0].upper() for c in chans if c.endswith("rotation"))
                    out[frame, rot_cols] = matrix_to_euler_deg(rot[j], order)
    return out


def matrix_to_euler_deg(rot: np.ndarray, order: str) -> np.ndarray:
    """Intrinsic Euler angles (degrees) with ``euler_to_matrix(angles, order) == rot``.

    Solved numerically-robustly by trying both branches of the middle angle and keeping the one that
    reproduces ``rot`` best (orders used by these files: ZXY, ZYX).
    """
    best, best_err = None, np.inf
    for flip in (False, True):
        angles = _euler_branch(rot, order, flip)
        err = np.abs(euler_to_matrix(angles, order) - rot).max()
        if err < best_err:
            best, best_err = angles, err
    return best


def _euler_branch(rot: np.ndarray, order: str, flip: bool) -> np.ndarray:
    # Decompose through a quaternion round trip to a clean matrix, then use the closed form of
    # R = R_a(α) R_b(β) R_c(γ) for the permutation (a, b, c) of the axes.
    rot = quaternion_to_matrix(matrix_to_quaternion(rot))
    a, b, c = ("XYZ".index(ax) for ax in order)
    sign = 1.0 if (b - a) % 3 == 1 else -1.0  # even permutation of (a, b, c)
    beta = np.arcsin(np.clip(sign * rot[a, c], -1.0, 1.0))
    alpha = np.arctan2(-sign * rot[b, c], rot[c, c])
    gamma = np.arctan2(-sign * rot[a, b], rot[a, a])
    if flip:
        beta = np.pi - beta
        alpha += np.pi
        gamma += np.pi
    return np.rad2deg(np.array([alpha, beta, gamma]))


def load_dancer(data_dir: Path, role: str, take: str) -> DancerCapture:
    """Read one dancer's BVH, drop the first frames and repair glitch bursts."""
    bvh = read_bvh(take_path(data_dir, role, take))
    if bvh.frame_count <= DROP_FRAMES + 1:
        raise CmuSalsaError(f"{role} take {take}: only {bvh.frame_count} frames")
    values = bvh.values[DROP_FRAMES:]
    scale = METRES_PER_UNIT[role]
    positions, _ = bvh.forward_kinematics(values)
    feet = positions[:, [bvh.index(n) for n in GLITCH_JOINTS]] * scale
    segments = find_glitch_segments(feet)
    return DancerCapture(bvh, interpolate_frames(bvh, values, segments), scale, PELVIS_FROM_DAZ_HIP[role], segments)


def load_take(take: str, data_dir: Path = DEFAULT_DATA_DIR) -> dict[str, DancerCapture]:
    """Both dancers of a take, ``{"lead": …, "follow": …}``, with equal frame counts."""
    if take not in TAKES:
        raise CmuSalsaError(f"unknown take {take!r}; takes are {TAKES}")
    dancers = {role: load_dancer(data_dir, role, take) for role in SUBJECTS}
    counts = {role: len(d.values) for role, d in dancers.items()}
    if len(set(counts.values())) != 1:
        raise CmuSalsaError(f"take {take}: lead and follow frame counts differ: {counts}")
    return dancers


FLOOR_PERCENTILE = 5.0  # the lowest foot joint's height at this percentile of frames is the floor


@dataclass
class RetargetedDancer:
    """One dancer on the 22-joint skeleton at 30 fps, feet on y = 0."""

    positions: np.ndarray  # [T, 22, 3] metres
    bone_rotations: np.ndarray  # [T, 22, 3, 3] (skeleton.py convention)
    offsets: np.ndarray  # [22, 3] metres
    floor_shift_m: float  # subtracted from y: the DAZ legs are not the dancer's legs
    repaired_60fps: list[tuple[int, int]]  # glitch frame ranges interpolated (60 fps, after the drop)


def retarget_capture(capture: DancerCapture) -> RetargetedDancer:
    """DAZ → SMPL joints, every second frame (60 → 30 fps), floor at the feet's low percentile.

    The floor shift is per dancer and take because each dancer's DAZ leg length differs from the
    real one by a different amount; it moves the whole body vertically and keeps contacts defined
    relative to y = 0.
    """
    step = CAPTURE_FPS // FPS
    positions, rotations = retarget_daz(
        capture.bvh, capture.values[::step], capture.metres_per_unit, capture.pelvis_offset_units
    )
    floor = float(np.percentile(positions[:, CONTACT_JOINTS, 1].min(axis=1), FLOOR_PERCENTILE))
    positions[..., 1] -= floor
    offsets = rest_offsets_from_daz(capture.bvh, capture.metres_per_unit, capture.pelvis_offset_units)
    return RetargetedDancer(positions, rotations, offsets, floor, capture.repaired)


def take_pair_motion(take: str, data_dir: Path = DEFAULT_DATA_DIR) -> tuple[np.ndarray, dict[str, RetargetedDancer]]:
    """A take as ``[T, 524]`` float32 (lead | follow, world frame, 30 fps) and both retargeted dancers."""
    dancers = {role: retarget_capture(c) for role, c in load_take(take, data_dir).items()}
    pair = np.concatenate(
        [encode(dancers[role].positions, dancers[role].bone_rotations) for role in ("lead", "follow")], axis=1
    )
    return pair, dancers


HAND_BONES = ("lhand", "rhand")  # ASF bones whose end points are the hands
HAND_HOLD_M = 0.15


def amc_closest_hands(data_dir: Path = DEFAULT_DATA_DIR, follow_shift_frames: int = 0) -> np.ndarray:
    """Per 60 fps frame of trial 12 on the original CMU skeletons: the smallest of the four lead–follow
    hand distances (m), the follower optionally shifted in time (the README's control)."""
    skeletons = {role: read_asf(Path(data_dir) / "asfamc" / f"{SUBJECTS[role]}.asf") for role in SUBJECTS}
    hands = {}
    for role, skeleton in skeletons.items():
        positions = read_amc(Path(data_dir) / "asfamc" / f"{SUBJECTS[role]}_12.amc", skeleton)
        hands[role] = [positions[:, skeleton.index(bone)] for bone in HAND_BONES]
    follow = [np.roll(h, follow_shift_frames, axis=0) for h in hands["follow"]]
    return np.min([np.linalg.norm(a - b, axis=1) for a in hands["lead"] for b in follow], axis=0)
