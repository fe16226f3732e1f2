"""Motion-quality, distribution and duet metrics on joint positions, after the field's reference code.

Every function takes positions in the contract's layout (docs/contracts.md §2): one dancer is
``[T, 22, 3]`` (metres, Y-up, SMPL joint order, ``fps`` frames per second), a couple is
``[2, T, 22, 3]`` (lead, follow). Definitions follow the published code, read from source:

- kinetic (72-d there, 66-d here: 22 joints) and geometric ("manual", 32-d) features, FID and
  Div — Bailando ``utils/features/{kinetic,manual_new,utils}.py`` and ``utils/metrics_new.py``;
- the beat-align score (BAS) — Bailando ``utils/beat_align_score.py``;
- the physical foot-contact score (PFC) — EDGE ``eval/eval_pfc.py`` (z-up there, Y-up here);
- multimodality — InterGen ``utils/metrics.py::calculate_multimodality`` (all pairs instead of a
  random subset, so small sample counts give a deterministic number);
- duet features (FID_cd), beat echo degree and foot skating — Duolando ``utils/metrics_duet.py``
  and ``utils/metric_footskating_dur.py``.

Deliberate differences from the reference code, each because the reference is wrong for us:
- Bailando's energy-expenditure term computes ``p[t] − p[t−1] / dt`` (an operator-precedence
  slip that mixes position into the acceleration); here it is the intended finite-difference
  acceleration ``(p[t+1] − 2·p[t] + p[t−1]) / dt²``.
- Bailando's geometric features hard-code a 1/120 s frame time for their velocity thresholds on
  60 fps data; here the true frame time ``1 / fps`` is used, so a threshold in m/s means m/s.
- Feature dimensions that are constant over the reference set are left out before FID and Div
  (:func:`normalize_by_reference`); Bailando divides them by std + 1e-10.
- Cross-penetration and hand contact: Duolando measures them on SMPL-X meshes, which a
  22-joint skeleton does not have. Here the skeleton's bones stand in for the body (see
  :func:`cross_penetration_percent` and :func:`hand_contact_percent`).
- Foot skating measures the pelvis' horizontal (x, z) motion; Duolando zeroes index 2 of its
  SMPL-X joints before taking the pelvis speed.

Kept as in the reference although odd: two geometric features that read the chest where their
names suggest a wrist (see :func:`geometric_features`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import linalg
from scipy.ndimage import gaussian_filter1d
from scipy.signal import argrelextrema

from .constants import FPS, N_JOINTS, PARENTS

# Joint indices (SMPL order, docs/contracts.md §2).
PELVIS, L_HIP, R_HIP, SPINE1, L_KNEE, R_KNEE, SPINE2, L_ANKLE, R_ANKLE, SPINE3 = range(10)
L_FOOT, R_FOOT, NECK, L_COLLAR, R_COLLAR, HEAD, L_SHOULDER, R_SHOULDER = range(10, 18)
L_ELBOW, R_ELBOW, L_WRIST, R_WRIST = range(18, 22)
UP_AXIS = 1  # Y-up
HORIZONTAL_AXES = [0, 2]

# Bailando kinetic features: velocity averaged over a sliding window of ±2 frames.
KINETIC_SLIDING_WINDOW = 2
# Bailando geometric features scale their thresholds by SMPL's mean-body proportions (metres).
SMPL_HUMERUS_LENGTH = 0.2561
SMPL_SHOULDER_WIDTH = 0.3908
SMPL_HIP_WIDTH = 0.1190
# Bailando beat-align score: Gaussian smoothing of joint speed (σ, frames) and the tolerance σ of
# the score (frames; the reference divides by 2·9).
BAS_SMOOTHING_SIGMA = 5
BAS_TOLERANCE_FRAMES = 3
# Duolando duet feature: key joints whose 10×10 cross-dancer distances are time-averaged.
DUET_KEY_JOINTS = [PELVIS, L_ANKLE, R_ANKLE, L_FOOT, R_FOOT, HEAD, L_SHOULDER, R_SHOULDER,
                   L_WRIST, R_WRIST]
# Duolando foot skating, per frame (its thresholds are per-frame displacements at 30 fps).
SKATING_PELVIS_M_PER_FRAME = 0.03
SKATING_ANKLE_M_PER_FRAME = 0.01
# A joint of one dancer closer than this to a bone of the other (bone = segment joint–parent,
# the body's centre line) is inside the partner's body: real limbs are ≥ 5 cm thick.
PENETRATION_DISTANCE_M = 0.01
# Hands "held": a wrist of each dancer within this distance (the data card's hand-holding check).
HAND_CONTACT_DISTANCE_M = 0.15


class MetricInputError(ValueError):
    """Positions or feature sets of the wrong shape or size for a metric."""


def check_dancer(positions: np.ndarray, min_frames: int = 3) -> np.ndarray:
    """One dancer's positions as float64 [T ≥ min_frames, 22, 3], finite; else MetricInputError."""
    positions = np.asarray(positions, dtype=np.float64)
    if positions.ndim != 3 or positions.shape[1:] != (N_JOINTS, 3):
        raise MetricInputError(f"expected [T, {N_JOINTS}, 3] positions, got {positions.shape}")
    if positions.shape[0] < min_frames:
        raise MetricInputError(f"need at least {min_frames} frames, got {positions.shape[0]}")
    if not np.isfinite(positions).all():
        raise MetricInputError("positions contain NaN or infinity")
    return positions


def check_couple(couple: np.ndarray, min_frames: int = 3) -> np.ndarray:
    """A couple's positions as float64 [2, T ≥ min_frames, 22, 3] (lead, follow); else MetricInputError."""
    couple = np.asarray(couple, dtype=np.float64)
    if couple.ndim != 4 or couple.shape[0] != 2:
        raise MetricInputError(f"expected [2, T, {N_JOINTS}, 3] (lead, follow), got {couple.shape}")
    for dancer in couple:
        check_dancer(dancer, min_frames)
    return couple


# ---------------------------------------------------------------------------------------------
# Bailando features (one vector per dancer and clip)
# ---------------------------------------------------------------------------------------------

def _root_relative_to_first_frame(positions: np.ndarray) -> np.ndarray:
    """Bailando subtracts the root's position at frame 0 from every joint of every frame."""
    return positions - positions[:1, :1, :]


def _clipped_window_mean(values: np.ndarray, first: np.ndarray, last: np.ndarray) -> np.ndarray:
    """Mean of ``values[first[i] : last[i] + 1]`` for each i (inclusive, pre-clipped bounds).

    values: [N, ...]; first, last: [M] int → [M, ...].
    """
    cumulative = np.concatenate([np.zeros_like(values[:1]), np.cumsum(values, axis=0)])
    count = (last - first + 1).reshape((-1,) + (1,) * (values.ndim - 1))
    return (cumulative[last + 1] - cumulative[first]) / count


def kinetic_features(positions: np.ndarray, fps: float = FPS) -> np.ndarray:
    """Bailando's kinetic features: per joint, mean horizontal and vertical squared velocity and
    mean acceleration magnitude ("energy expenditure"), each averaged over a ±2-frame window.

    positions: [T, 22, 3] metres → [66] float64 (joint-major: h, v, e of joint 0, then joint 1…).
    Units: (m/s)², (m/s)², m/s².
    """
    positions = _root_relative_to_first_frame(check_dancer(positions, min_frames=4))
    frames = positions.shape[0]
    dt = 1.0 / fps
    steps = np.diff(positions, axis=0)  # [T-1, J, 3], step k = p[k+1] − p[k]
    # Frame i (1…T−1) averages steps k = i+j−1 for j in −w…w, kept where 0 ≤ k ≤ T−2.
    i = np.arange(1, frames)
    w = KINETIC_SLIDING_WINDOW
    first = np.clip(i - w - 1, 0, frames - 2)
    last = np.clip(i + w - 1, 0, frames - 2)
    velocity = _clipped_window_mean(steps, first, last) / dt  # [T-1, J, 3]
    horizontal = np.sum(velocity[..., HORIZONTAL_AXES] ** 2, axis=-1).mean(axis=0)
    vertical = (velocity[..., UP_AXIS] ** 2).mean(axis=0)
    # Acceleration centred on frame c = i+j for j in −w…w, kept where 1 ≤ c ≤ T−2.
    # (With T ≥ 4 and w = 2 every frame has at least one valid centre.)
    second_differences = positions[2:] - 2 * positions[1:-1] + positions[:-2]  # centre c = m+1
    first_c = np.clip(i - w, 1, frames - 2)
    last_c = np.clip(i + w, 1, frames - 2)
    acceleration = _clipped_window_mean(second_differences, first_c - 1, last_c - 1) / dt**2
    expenditure = np.linalg.norm(acceleration, axis=-1).mean(axis=0)
    return np.stack([horizontal, vertical, expenditure], axis=1).reshape(-1)


def _unit(vectors: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(vectors, axis=-1, keepdims=True)
    return vectors / np.maximum(norm, 1e-12)


def geometric_features(positions: np.ndarray, fps: float = FPS) -> np.ndarray:
    """Bailando's 32 boolean geometric ("manual") features, each averaged over frames 1…T−1.

    positions: [T, 22, 3] metres → [32] float64 in [0, 1] (fraction of frames each holds).
    The features and their order are those of Bailando ``manual_new.py``.
    """
    positions = _root_relative_to_first_frame(check_dancer(positions, min_frames=2))
    cur, prev = positions[1:], positions[:-1]  # [T-1, J, 3]
    dt = 1.0 / fps
    hl, sw, hw = SMPL_HUMERUS_LENGTH, SMPL_SHOULDER_WIDTH, SMPL_HIP_WIDTH
    frames = cur.shape[0]
    zero = np.zeros((frames, 3))
    y_unit = np.tile([0.0, 1.0, 0.0], (frames, 1))
    y_min = np.zeros((frames, 3))
    y_min[:, 1] = cur[..., 1].min(axis=1)

    def j(index: int) -> np.ndarray:
        return cur[:, index]

    def move(j1: int, j2: int, j3: int, threshold: float) -> np.ndarray:
        """Velocity of j3 relative to j1 along the direction j1→j2 exceeds threshold (m/s).
        (Bailando's ``f_move`` takes four names and uses these three.)"""
        velocity = ((cur[:, j3] - cur[:, j1]) - (prev[:, j3] - prev[:, j1])) / dt
        return np.sum(velocity * _unit(cur[:, j2] - cur[:, j1]), axis=-1) > threshold

    def nmove(j1: int, j2: int, j3: int, j4: int, threshold: float) -> np.ndarray:
        """Velocity of j4 relative to j1 along the normal of plane (j1, j2, j3) exceeds threshold."""
        velocity = ((cur[:, j4] - cur[:, j1]) - (prev[:, j4] - prev[:, j1])) / dt
        normal = np.cross(cur[:, j3] - cur[:, j1], cur[:, j2] - cur[:, j1])
        return np.sum(velocity * _unit(normal), axis=-1) > threshold

    def plane(a: np.ndarray, b: np.ndarray, c: np.ndarray, p: np.ndarray, threshold: float):
        """Signed distance of p from the plane through a, b, c exceeds threshold."""
        normal = np.cross(c - a, b - a)
        return np.sum(_unit(normal) * (p - a), axis=-1) > threshold

    def nplane(n1: np.ndarray, n2: np.ndarray, a: np.ndarray, p: np.ndarray, threshold: float):
        """Distance of p from the plane through a with normal n1→n2 exceeds threshold."""
        return np.sum(_unit(n2 - n1) * (p - a), axis=-1) > threshold

    def angle(j1: np.ndarray, j2: np.ndarray, k1: np.ndarray, k2: np.ndarray, low, high):
        """Angle between j1→j2 and k1→k2 strictly inside (low, high) degrees."""
        cosine = np.sum(_unit(j2 - j1) * _unit(k2 - k1), axis=-1)
        degrees = np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0)))
        return (degrees > low) & (degrees < high)

    def fast(index: int, threshold: float) -> np.ndarray:
        return np.linalg.norm(cur[:, index] - prev[:, index], axis=-1) / dt > threshold

    features = [
        nmove(NECK, R_HIP, L_HIP, R_WRIST, 1.8 * hl),
        nmove(NECK, L_HIP, R_HIP, L_WRIST, 1.8 * hl),
        nplane(j(SPINE3), j(NECK), j(NECK), j(R_WRIST), 0.2 * hl),
        nplane(j(SPINE3), j(NECK), j(NECK), j(L_WRIST), 0.2 * hl),
        # The reference passes ("belly", "chest", "chest", "rwrist"/"lwrist") to a function that
        # reads only the first three names: both features are the chest's velocity relative to
        # the belly, kept as written there.
        move(SPINE1, SPINE3, SPINE3, 1.8 * hl),
        move(SPINE1, SPINE3, SPINE3, 1.8 * hl),
        angle(j(R_ELBOW), j(R_SHOULDER), j(R_ELBOW), j(R_WRIST), 0, 110),
        angle(j(L_ELBOW), j(L_SHOULDER), j(L_ELBOW), j(L_WRIST), 0, 110),
        nplane(j(L_SHOULDER), j(R_SHOULDER), j(L_WRIST), j(R_WRIST), 2.5 * sw),
        move(L_WRIST, R_WRIST, R_WRIST, 1.4 * hl),
        move(R_WRIST, PELVIS, L_WRIST, 1.4 * hl),
        move(L_WRIST, PELVIS, R_WRIST, 1.4 * hl),
        fast(R_WRIST, 2.5 * hl),
        fast(L_WRIST, 2.5 * hl),
        plane(j(PELVIS), j(L_HIP), j(L_FOOT), j(R_ANKLE), 0.38 * hl),
        plane(j(PELVIS), j(R_HIP), j(R_FOOT), j(L_ANKLE), 0.38 * hl),
        nplane(zero, y_unit, y_min, j(R_ANKLE), 1.2 * hl),
        nplane(zero, y_unit, y_min, j(L_ANKLE), 1.2 * hl),
        nplane(j(L_HIP), j(R_HIP), j(L_ANKLE), j(R_ANKLE), 2.1 * hw),
        angle(j(R_KNEE), j(R_HIP), j(R_KNEE), j(R_ANKLE), 0, 110),
        angle(j(L_KNEE), j(L_HIP), j(L_KNEE), j(L_ANKLE), 0, 110),
        fast(R_ANKLE, 2.5 * hl),
        fast(L_ANKLE, 2.5 * hl),
        angle(j(NECK), j(PELVIS), j(R_SHOULDER), j(R_ELBOW), 25, 180),
        angle(j(NECK), j(PELVIS), j(L_SHOULDER), j(L_ELBOW), 25, 180),
        angle(j(NECK), j(PELVIS), j(R_HIP), j(R_KNEE), 50, 180),
        angle(j(NECK), j(PELVIS), j(L_HIP), j(L_KNEE), 50, 180),
        plane(j(R_ANKLE), j(NECK), j(L_ANKLE), j(PELVIS), 0.5 * hl),
        angle(j(NECK), j(PELVIS), zero, y_unit, 70, 110),
        nplane(zero, -y_unit, y_min, j(R_WRIST), -1.2 * hl),
        nplane(zero, -y_unit, y_min, j(L_WRIST), -1.2 * hl),
        fast(PELVIS, 2.3 * hl),
    ]
    return np.stack(features, axis=1).astype(np.float64).mean(axis=0)


# What each of :func:`geometric_features` holds, in its order (reading the helpers above: "moving"
# is a relative velocity above its threshold, "fast" a speed above it).
GEOMETRIC_FEATURE_NAMES = (
    "right wrist moving out of the torso plane", "left wrist moving out of the torso plane",
    "right wrist above the neck", "left wrist above the neck",
    "chest moving away from the belly", "chest moving away from the belly (second copy)",
    "right elbow bent", "left elbow bent",
    "wrists far apart", "wrists moving apart",
    "left wrist moving along right wrist→pelvis", "right wrist moving along left wrist→pelvis",
    "right wrist fast", "left wrist fast",
    "right ankle in front of the left leg", "left ankle in front of the right leg",
    "right ankle raised", "left ankle raised",
    "ankles wide apart",
    "right knee bent", "left knee bent",
    "right ankle fast", "left ankle fast",
    "right upper arm away from the torso", "left upper arm away from the torso",
    "right thigh raised", "left thigh raised",
    "pelvis out of the ankles–neck plane (bent at the hips)",
    "torso near horizontal",
    "right wrist near the floor", "left wrist near the floor",
    "pelvis fast",
)


# ---------------------------------------------------------------------------------------------
# Distribution metrics on feature sets
# ---------------------------------------------------------------------------------------------

# A feature dimension whose std over the reference set is below this is constant there.
CONSTANT_FEATURE_STD = 1e-8


def normalize_by_reference(reference: np.ndarray, *others: np.ndarray) -> list[np.ndarray]:
    """Scale every set by the reference set's per-dimension mean and std (Bailando ``normalize``).

    reference: [N, D]; others: [M, D] each → [reference', other'...], each [·, D'] where D' drops
    the dimensions that are constant over the reference. Bailando divides those by std + 1e-10,
    which turns any difference in a geometric feature that never fires in the reference (e.g.
    "lying down" in salsa) into a distance of 10¹⁰; with ~100 reference clips instead of AIST++'s
    thousands such dimensions are common, so they are left out (the same ones for every set).
    """
    reference = np.asarray(reference, dtype=np.float64)
    mean, std = reference.mean(axis=0), reference.std(axis=0)
    informative = std > CONSTANT_FEATURE_STD
    mean, std = mean[informative], std[informative]
    return [(np.asarray(s, dtype=np.float64)[:, informative] - mean) / std
            for s in (reference, *others)]


def frechet_diagonal_shares(reference: np.ndarray, other: np.ndarray) -> list[tuple[int, float]]:
    """Which dimensions make a Fréchet distance: (dimension of the raw features, share of the sum)
    per informative dimension, largest first, from the diagonal terms ``(μa − μb)² + (σa − σb)²`` on
    reference-normalised features (the off-diagonal part of the full distance is left out).

    A dimension the reference barely varies in (a pose its clips almost never hold) is divided by
    a tiny std, so a set that holds that pose a little more often gets a large share."""
    reference = np.asarray(reference, dtype=np.float64)
    informative = np.flatnonzero(reference.std(axis=0) > CONSTANT_FEATURE_STD)
    a, b = normalize_by_reference(reference, other)
    terms = (a.mean(axis=0) - b.mean(axis=0)) ** 2 + (a.std(axis=0) - b.std(axis=0)) ** 2
    order = np.argsort(-terms)
    total = float(terms.sum()) or 1.0
    return [(int(informative[i]), float(terms[i]) / total) for i in order]


def frechet_distance(features_a: np.ndarray, features_b: np.ndarray) -> float:
    """Fréchet distance between Gaussians fitted to two feature sets ([N, D] and [M, D]).

    ``|μa − μb|² + tr(Σa + Σb − 2·(Σa·Σb)^½)``; a singular product gets 1e-5 on the diagonal, and a
    numerically imaginary square root keeps its real part, as in Bailando's ``calc_fid``.
    """
    a, b = np.asarray(features_a, np.float64), np.asarray(features_b, np.float64)
    if a.ndim != 2 or b.ndim != 2 or a.shape[1] != b.shape[1]:
        raise MetricInputError(f"feature sets must be [N, D] with equal D: {a.shape}, {b.shape}")
    if a.shape[0] < 2 or b.shape[0] < 2:
        raise MetricInputError("a Fréchet distance needs at least 2 samples per set")
    mean_a, mean_b = a.mean(axis=0), b.mean(axis=0)
    cov_a, cov_b = np.atleast_2d(np.cov(a, rowvar=False)), np.atleast_2d(np.cov(b, rowvar=False))
    covmean = linalg.sqrtm(cov_a @ cov_b)
    if not np.isfinite(covmean).all():
        offset = np.eye(cov_a.shape[0]) * 1e-5
        covmean = linalg.sqrtm((cov_a + offset) @ (cov_b + offset))
    covmean = np.real(covmean)
    diff = mean_a - mean_b
    value = diff @ diff + np.trace(cov_a) + np.trace(cov_b) - 2.0 * np.trace(covmean)
    return float(max(value, 0.0))


def mean_pairwise_distance(features: np.ndarray) -> float:
    """Div: mean Euclidean distance over all unordered pairs of samples ([N, D], N ≥ 2)."""
    features = np.asarray(features, dtype=np.float64)
    if features.ndim != 2 or features.shape[0] < 2:
        raise MetricInputError(f"diversity needs [N ≥ 2, D] features, got {features.shape}")
    distances = linalg.norm(features[:, None, :] - features[None, :, :], axis=-1)
    upper = np.triu_indices(features.shape[0], k=1)
    return float(distances[upper].mean())


def multimodality(features_per_condition: np.ndarray) -> float:
    """Mean distance between samples generated for the same condition, averaged over conditions.

    features_per_condition: [conditions, samples ≥ 2, D] (already normalised).
    """
    features = np.asarray(features_per_condition, dtype=np.float64)
    if features.ndim != 3 or features.shape[1] < 2:
        raise MetricInputError(f"expected [conditions, samples ≥ 2, D], got {features.shape}")
    return float(np.mean([mean_pairwise_distance(group) for group in features]))


@dataclass(frozen=True)
class DistributionScores:
    """FID against a reference set and Div of the set itself, both on reference-normalised features."""

    fid: float
    diversity: float


def distribution_scores(reference: np.ndarray, candidate: np.ndarray) -> DistributionScores:
    """FID(candidate, reference) and Div(candidate), normalised by the reference set ([N, D], [M, D])."""
    reference_n, candidate_n = normalize_by_reference(reference, candidate)
    return DistributionScores(fid=frechet_distance(candidate_n, reference_n),
                              diversity=mean_pairwise_distance(candidate_n))


# ---------------------------------------------------------------------------------------------
# Beat alignment and physical plausibility
# ---------------------------------------------------------------------------------------------

def kinematic_velocity_minima(positions: np.ndarray) -> np.ndarray:
    """Bailando's motion beats: local minima of the Gaussian-smoothed (σ = 5 frames) mean joint
    speed (m per frame). positions: [T, 22, 3] → frame indices (into the T−1 speed samples)."""
    positions = check_dancer(positions)
    speed = np.linalg.norm(np.diff(positions, axis=0), axis=-1).mean(axis=1)
    smoothed = gaussian_filter1d(speed, BAS_SMOOTHING_SIGMA, mode="reflect")
    return argrelextrema(smoothed, np.less)[0]


def beat_align_score(music_beats: np.ndarray, motion_beats: np.ndarray) -> float:
    """Bailando BAS: mean over music beats of ``exp(−d² / (2·3²))``, d = frames to the nearest
    motion beat. 0 when there are no motion beats (the reference would fail)."""
    music_beats = np.asarray(music_beats, dtype=np.float64)
    motion_beats = np.asarray(motion_beats, dtype=np.float64)
    if music_beats.size == 0:
        raise MetricInputError("the beat-align score needs at least one music beat")
    if motion_beats.size == 0:
        return 0.0
    nearest = np.min(np.abs(music_beats[:, None] - motion_beats[None, :]), axis=1)
    return float(np.mean(np.exp(-(nearest**2) / (2 * BAS_TOLERANCE_FRAMES**2))))


def beat_echo_degree(couple: np.ndarray) -> float:
    """Duolando BED: the beat-align score with the lead's motion beats standing in for the music
    and the follow's motion beats as the motion. couple: [2, T, 22, 3]."""
    couple = check_couple(couple)
    lead_beats = kinematic_velocity_minima(couple[0])
    if lead_beats.size == 0:
        return 0.0
    return beat_align_score(lead_beats, kinematic_velocity_minima(couple[1]))


def physical_foot_contact(positions: np.ndarray, fps: float = FPS) -> float:
    """EDGE PFC for one clip (lower is better): mean over frames of
    ``min(left ankle, left toe speed) · min(right…) · a_root``, ×10⁴, where foot speeds are
    horizontal metres per frame and ``a_root`` is the root acceleration with its downward part
    clamped to 0, divided by its maximum over the clip. positions: [T, 22, 3]."""
    positions = check_dancer(positions, min_frames=4)
    dt = 1.0 / fps
    root_velocity = np.diff(positions[:, PELVIS], axis=0) / dt
    root_acceleration = np.diff(root_velocity, axis=0) / dt  # [T-2, 3]
    root_acceleration[:, UP_AXIS] = np.maximum(root_acceleration[:, UP_AXIS], 0.0)
    magnitude = np.linalg.norm(root_acceleration, axis=-1)
    peak = magnitude.max()
    if peak <= 0.0:
        return 0.0
    magnitude = magnitude / peak
    feet = positions[:, [L_ANKLE, L_FOOT, R_ANKLE, R_FOOT]][..., HORIZONTAL_AXES]
    foot_speed = np.linalg.norm(feet[2:] - feet[1:-1], axis=-1)  # [T-2, 4]
    left = np.minimum(foot_speed[:, 0], foot_speed[:, 1])
    right = np.minimum(foot_speed[:, 2], foot_speed[:, 3])
    return float(np.mean(left * right * magnitude) * 1e4)


def mean_joint_acceleration(positions: np.ndarray, fps: float = FPS) -> float:
    """Smoothness: mean magnitude of the second finite difference of every joint, m/s².

    positions: [..., T, 22, 3] (one dancer or a couple; the mean runs over all of them)."""
    positions = np.asarray(positions, dtype=np.float64)
    if positions.ndim < 3 or positions.shape[-2:] != (N_JOINTS, 3) or positions.shape[-3] < 3:
        raise MetricInputError(f"expected [..., T ≥ 3, {N_JOINTS}, 3], got {positions.shape}")
    acceleration = (positions[..., 2:, :, :] - 2 * positions[..., 1:-1, :, :]
                    + positions[..., :-2, :, :]) * fps**2
    return float(np.linalg.norm(acceleration, axis=-1).mean())


# ---------------------------------------------------------------------------------------------
# Duet metrics
# ---------------------------------------------------------------------------------------------

def duet_features(couple: np.ndarray) -> np.ndarray:
    """Duolando duet feature: the time-averaged 10×10 matrix of distances (metres) between the
    follow's and the lead's key joints. couple: [2, T, 22, 3] → [100] (follow-major rows)."""
    couple = check_couple(couple, min_frames=1)
    lead, follow = couple[0][:, DUET_KEY_JOINTS], couple[1][:, DUET_KEY_JOINTS]
    distances = np.linalg.norm(follow[:, :, None, :] - lead[:, None, :, :], axis=-1)
    return distances.mean(axis=0).reshape(-1)


def _point_to_bone_distances(points: np.ndarray, skeleton: np.ndarray) -> np.ndarray:
    """Distance from each point to each bone segment (joint–parent).

    points: [T, P, 3]; skeleton: [T, 22, 3] → [T, P, 21] metres."""
    children = np.arange(1, N_JOINTS)
    parents = np.asarray(PARENTS)[children]
    start, end = skeleton[:, parents], skeleton[:, children]  # [T, 21, 3]
    bone = end - start
    relative = points[:, :, None, :] - start[:, None, :, :]  # [T, P, 21, 3]
    length_sq = np.maximum(np.sum(bone**2, axis=-1), 1e-12)[:, None, :]
    along = np.clip(np.sum(relative * bone[:, None], axis=-1) / length_sq, 0.0, 1.0)
    closest = start[:, None] + along[..., None] * bone[:, None]
    return np.linalg.norm(points[:, :, None, :] - closest, axis=-1)


def cross_penetration_percent(couple: np.ndarray) -> float:
    """Percent of frames in which some joint of one dancer lies within 1 cm of a bone (segment
    joint–parent, the body's centre line) of the other: with limbs ≥ 5 cm thick that is a body
    passing through the partner's. couple: [2, T, 22, 3]."""
    couple = check_couple(couple, min_frames=1)
    lead, follow = couple
    lead_in_follow = _point_to_bone_distances(lead, follow).min(axis=(1, 2))
    follow_in_lead = _point_to_bone_distances(follow, lead).min(axis=(1, 2))
    inside = np.minimum(lead_in_follow, follow_in_lead) < PENETRATION_DISTANCE_M
    return float(100.0 * inside.mean())


def hand_contact_percent(couple: np.ndarray) -> float:
    """Percent of frames in which a wrist of the lead is within 15 cm of a wrist of the follow
    (hand holding; the data card measures the same on the real takes). couple: [2, T, 22, 3]."""
    couple = check_couple(couple, min_frames=1)
    lead, follow = couple[0][:, [L_WRIST, R_WRIST]], couple[1][:, [L_WRIST, R_WRIST]]
    closest = np.linalg.norm(lead[:, :, None] - follow[:, None, :], axis=-1).min(axis=(1, 2))
    return float(100.0 * (closest < HAND_CONTACT_DISTANCE_M).mean())


def foot_skating_percent(positions: np.ndarray) -> float:
    """Duolando foot skating: percent of frames where the pelvis moves horizontally more than
    3 cm per frame while both ankles move less than 1 cm per frame relative to the pelvis (the
    body glides without stepping). Thresholds are per frame at 30 fps. positions: [T, 22, 3]."""
    positions = check_dancer(positions)
    pelvis = positions[:, PELVIS]
    pelvis_speed = np.linalg.norm(np.diff(pelvis[:, HORIZONTAL_AXES], axis=0), axis=-1)
    ankle_speeds = [np.linalg.norm(np.diff(positions[:, ankle] - pelvis, axis=0), axis=-1)
                    for ankle in (L_ANKLE, R_ANKLE)]
    skating = ((pelvis_speed > SKATING_PELVIS_M_PER_FRAME)
               & (ankle_speeds[0] < SKATING_ANKLE_M_PER_FRAME)
               & (ankle_speeds[1] < SKATING_ANKLE_M_PER_FRAME))
    # Duolando's loop skips the first speed sample; so does this.
    return float(100.0 * skating[1:].sum() / len(pelvis_speed))
