"""Training losses on the predicted clean motion (InterGen's definitions, weights in presets.py).

All geometric terms work on denormalised values: metres, metres per frame at 30 fps, except the
acceleration (m/s², so its weight reads on the scale of real motion's ≈ 3 m/s² mean). Per dancer
(lead and follow alike): velocity, acceleration, foot contact, bone length; between the dancers:
the masked distance map and the relative orientation, only at low noise (t ≤ 700, InterGen's T_BAR);
the floor (feet no lower than the data's) with them; the joint affinity (the hold), the separation
(no joint inside the partner's limbs) and the capsule overlap (no body volume inside the partner's)
up to their own preset bound, every noise level in the default. The simple term is the MSE on
normalised x0.
"""

from __future__ import annotations

import torch

from .constants import BODY_CAPSULES, CONTACT, CONTACT_JOINTS, DIMS_PER_DANCER, FPS, N_JOINTS, PARENTS, POS
from .metrics import HAND_CONTACT_DISTANCE_M
from .presets import LossWeights

DISTANCE_MAP_RADIUS = 1.0  # m: InterGen compares only lead–follow joint pairs predicted closer than this
# m: joint pairs the data has this close count for the joint-affinity term: the evaluation's
# hand-contact radius, so the loss and the judged metric agree on what touching is (InterGen: 0.1 m).
JOINT_AFFINITY_RADIUS = HAND_CONTACT_DISTANCE_M
# m: a joint of one dancer closer than this to a bone (centre line) of the other is inside the
# partner's limb (limbs are ≥ 5 cm thick); the evaluation counts penetration at 1 cm.
SEPARATION_MARGIN_M = 0.05
GEOMETRIC_TERMS = ("velocity", "acceleration", "foot_contact", "bone_length", "distance_map", "relative_orientation",
                   "floor")
_BONES = [(joint, parent) for joint, parent in enumerate(PARENTS) if parent >= 0]  # 21 (child, parent)


def _positions(motion: torch.Tensor) -> torch.Tensor:
    """motion: (B, T, 524) metres → joints (B, T, 2, 22, 3): dancer axis lead, follow."""
    B, T, _ = motion.shape
    dancers = motion.view(B, T, 2, DIMS_PER_DANCER)
    return dancers[..., POS].reshape(B, T, 2, N_JOINTS, 3)


def _partner_distances(joints: torch.Tensor) -> torch.Tensor:
    """joints (B, T, 2, 22, 3) → (B·T, 22, 22): distance (m) from each lead joint to each follow joint."""
    return torch.cdist(joints[:, :, 0].flatten(0, 1), joints[:, :, 1].flatten(0, 1))


def _facing(joints: torch.Tensor) -> torch.Tensor:
    """joints (..., 22, 3) → unit horizontal forward (..., 2) as (x, z): up × (right − left hip)."""
    across = joints[..., 2, :] - joints[..., 1, :]
    forward = torch.stack((across[..., 2], -across[..., 0]), dim=-1)  # (x, z) of (0,1,0) × across
    return forward / forward.norm(dim=-1, keepdim=True).clamp_min(1e-6)


def _relative_heading(joints: torch.Tensor) -> torch.Tensor:
    """joints (B, T, 2, 22, 3) → (B, T, 2): (cos φ/2, sin φ/2) of the follow's heading relative to
    the lead's, the Y-axis quaternion's (w, y) that InterGen's qbetween compares."""
    f0, f1 = _facing(joints[:, :, 0]), _facing(joints[:, :, 1])
    cos_phi = (f0 * f1).sum(-1)
    sin_phi = f0[..., 1] * f1[..., 0] - f0[..., 0] * f1[..., 1]  # y of (f0 × f1) in 3-D
    half = torch.stack((1 + cos_phi, sin_phi), dim=-1)
    return half / half.norm(dim=-1, keepdim=True).clamp_min(1e-6)


def diffusion_losses(
    pred_norm: torch.Tensor, target_norm: torch.Tensor, timestep: torch.Tensor, motion_mean: torch.Tensor,
    motion_std: torch.Tensor, weights: LossWeights, geometric_max_t: int, joint_affinity_max_t: int,
) -> dict[str, torch.Tensor]:
    """pred_norm, target_norm: (B, 150, 524) normalised x0; timestep: (B,); motion_mean, motion_std:
    (524,). The geometric terms count only rows with timestep ≤ geometric_max_t (InterGen's T_BAR:
    at high noise the best x0 is a blur, and bone or contact terms on it only add noise). The
    joint affinity and the separation count rows with timestep ≤ joint_affinity_max_t: the sampler decides whether
    the partners hold hands in its first steps (t > 850), where T_BAR would leave the hold untrained.
    Returns the weighted terms and their sum under "total" (all scalars)."""
    pred = pred_norm.float() * motion_std + motion_mean
    target = target_norm.float() * motion_std + motion_mean
    pred_contact = pred.view(*pred.shape[:2], 2, DIMS_PER_DANCER)[..., CONTACT]
    target_contact = target.view(*target.shape[:2], 2, DIMS_PER_DANCER)[..., CONTACT]
    terms = {
        "simple": ((pred_norm.float() - target_norm.float()) ** 2).mean(),
        # Contact labels in 0/1 units (denormalised), so rare contacts are not drowned by the std.
        "contact_label": ((pred_contact - target_contact) ** 2).mean(),
    }
    low_noise = timestep <= geometric_max_t
    if low_noise.any():
        terms.update(_geometric_terms(pred[low_noise], target[low_noise]))
    else:
        terms.update({name: pred.new_zeros(()) for name in GEOMETRIC_TERMS})
    hold_rows = timestep <= joint_affinity_max_t
    if hold_rows.any():
        terms["joint_affinity"] = _joint_affinity(pred[hold_rows], target[hold_rows])
        terms["separation"] = _separation(pred[hold_rows], target[hold_rows])
        terms["capsule_overlap"] = _capsule_overlap(pred[hold_rows], target[hold_rows])
    else:
        terms["joint_affinity"] = terms["separation"] = terms["capsule_overlap"] = pred.new_zeros(())
    weighted = {name: getattr(weights, name) * value for name, value in terms.items()}
    weighted["total"] = sum(weighted.values())
    return weighted


def _geometric_terms(pred: torch.Tensor, target: torch.Tensor) -> dict[str, torch.Tensor]:
    """pred, target: (B', 150, 524) denormalised → the unweighted terms of GEOMETRIC_TERMS."""
    p, g = _positions(pred), _positions(target)  # (B', T, 2, 22, 3)

    p_vel, g_vel = p[:, 1:] - p[:, :-1], g[:, 1:] - g[:, :-1]  # m/frame (InterGen's unit)
    p_acc = (p_vel[:, 1:] - p_vel[:, :-1]) * FPS**2  # m/s²: per-frame units would make it ~1e-6
    g_acc = (g_vel[:, 1:] - g_vel[:, :-1]) * FPS**2

    # Foot contact: predicted foot joints should not move on frames where the data says contact.
    target_contact = target.view(*target.shape[:2], 2, DIMS_PER_DANCER)[..., CONTACT]  # (B', T, 2, 4)
    in_contact = (target_contact[:, :-1] > 0.5).float()
    foot_speed_sq = (p_vel[..., CONTACT_JOINTS, :] ** 2).sum(-1)  # (B', T−1, 2, 4)
    foot_contact = (foot_speed_sq * in_contact).sum() / in_contact.sum().clamp_min(1)

    def bone_lengths(joints):
        return torch.stack([(joints[..., c, :] - joints[..., q, :]).norm(dim=-1) for c, q in _BONES], dim=-1)

    # Distance map between the dancers' joints, only where the prediction puts them within 1 m.
    p_dist, g_dist = _partner_distances(p), _partner_distances(g)
    near = (p_dist < DISTANCE_MAP_RADIUS).float()
    distance_map = (((p_dist - g_dist) ** 2) * near).sum() / near.sum().clamp_min(1)

    return {
        "velocity": ((p_vel - g_vel) ** 2).mean(),
        "acceleration": ((p_acc - g_acc) ** 2).mean(),
        "foot_contact": foot_contact,
        "bone_length": ((bone_lengths(p) - bone_lengths(g)) ** 2).mean(),
        "distance_map": distance_map,
        "relative_orientation": ((_relative_heading(p) - _relative_heading(g)) ** 2).mean(),
        # m²: how far a foot joint is below where the data has it, the data's floor being y = 0
        "floor": (torch.relu(g[..., CONTACT_JOINTS, 1].clamp_max(0) - p[..., CONTACT_JOINTS, 1]) ** 2).mean(),
    }


def _joint_affinity(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """pred, target: (B', 150, 524) denormalised → mean squared error (m²) of the lead–follow joint
    distances over the pairs the *data* has within JOINT_AFFINITY_RADIUS (held hands, mostly). The
    distance map is masked by the prediction, so hands predicted a metre apart get no pull from it;
    this term gives them one. InterGen pulls such pairs to distance 0; we pull them to the data's
    distance, so the term vanishes on the data itself."""
    p_dist, g_dist = _partner_distances(_positions(pred)), _partner_distances(_positions(target))
    touching = (g_dist < JOINT_AFFINITY_RADIUS).float()
    return (((p_dist - g_dist) ** 2) * touching).sum() / touching.sum().clamp_min(1)


def _joint_to_bone_distances(points: torch.Tensor, skeleton: torch.Tensor) -> torch.Tensor:
    """points (..., 22, 3), skeleton (..., 22, 3) → (..., 22, 21): distance (m) from each point to
    each bone segment (joint–parent) of the skeleton (metrics.py measures penetration the same way)."""
    children = torch.tensor([child for child, _ in _BONES])
    parents = torch.tensor([parent for _, parent in _BONES])
    start, bone = skeleton[..., parents, :], skeleton[..., children, :] - skeleton[..., parents, :]
    relative = points.unsqueeze(-2) - start.unsqueeze(-3)  # (..., 22, 21, 3)
    along = ((relative * bone.unsqueeze(-3)).sum(-1) / (bone**2).sum(-1).clamp_min(1e-12).unsqueeze(-2)).clamp(0, 1)
    return (relative - along.unsqueeze(-1) * bone.unsqueeze(-3)).norm(dim=-1)


def _separation(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """pred, target: (B', 150, 524) denormalised → mean squared shortfall (m²) of the joint-to-bone
    distances between the dancers (each dancer's joints against the other's bones) below
    min(SEPARATION_MARGIN_M, the data's distance), over the pairs the prediction puts within the
    margin. A joint may come as close to the partner's limb as the data has it (a hand on a
    shoulder), never closer: the term vanishes on the data. Without it, training that bought the
    motion's amplitude back also pushed the evaluation's cross-penetration from 0.2% to 2.3% of
    frames. Cost: about a quarter of a training step (22 × 21 point–segment distances per frame,
    both ways)."""
    p, g = _positions(pred), _positions(target)  # (B', T, 2, 22, 3)
    shortfall, near = [], []
    for dancer in (0, 1):
        d_pred = _joint_to_bone_distances(p[:, :, dancer], p[:, :, 1 - dancer])
        d_data = _joint_to_bone_distances(g[:, :, dancer], g[:, :, 1 - dancer])
        shortfall.append(torch.relu(d_data.clamp_max(SEPARATION_MARGIN_M) - d_pred) ** 2)
        near.append((d_pred < SEPARATION_MARGIN_M).float())
    return sum(s.sum() for s in shortfall) / sum(n.sum() for n in near).clamp_min(1)


def _segment_distances(p1: torch.Tensor, q1: torch.Tensor, p2: torch.Tensor, q2: torch.Tensor) -> torch.Tensor:
    """Closest distance (m) between segments p1–q1 and p2–q2, all (..., 3) broadcast together:
    the clamped closed form (Ericson, Real-Time Collision Detection §5.1.9), exact and cheaper than
    sampling points along the axes."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e = (d1 * d1).sum(-1).clamp_min(1e-9), (d2 * d2).sum(-1).clamp_min(1e-9)
    b, c, f = (d1 * d2).sum(-1), (d1 * r).sum(-1), (d2 * r).sum(-1)
    denom = a * e - b * b
    s = torch.where(denom > 1e-9, ((b * f - c * e) / denom.clamp_min(1e-9)).clamp(0, 1), torch.zeros_like(a))
    t = (b * s + f) / e
    s = torch.where(t < 0, (-c / a).clamp(0, 1), torch.where(t > 1, ((b - c) / a).clamp(0, 1), s))
    t = t.clamp(0, 1)
    return (p1 + s.unsqueeze(-1) * d1 - p2 - t.unsqueeze(-1) * d2).norm(dim=-1)


def capsule_depths(joints: torch.Tensor) -> torch.Tensor:
    """joints (B, T, 2, 22, 3) → (B, T, C, C): how deep (m, negative: apart) each lead capsule
    (constants.BODY_CAPSULES) reaches into each follow capsule: radii summed minus the distance
    between their axes."""
    a_idx = torch.tensor([a for a, _, _ in BODY_CAPSULES])
    b_idx = torch.tensor([b for _, b, _ in BODY_CAPSULES])
    radius = torch.tensor([r for _, _, r in BODY_CAPSULES], dtype=joints.dtype)
    start, end = joints[..., a_idx, :], joints[..., b_idx, :]  # (B, T, 2, C, 3)
    distance = _segment_distances(start[:, :, 0, :, None], end[:, :, 0, :, None],
                                  start[:, :, 1, None, :], end[:, :, 1, None, :])  # (B, T, C, C)
    return radius[:, None] + radius[None, :] - distance


def _capsule_overlap(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """pred, target: (B', 150, 524) denormalised → mean squared excess (m²) of the partners'
    capsule overlap over the data's (the data's overlap, or none, is allowed), over the capsule
    pairs the prediction has overlapping. Vanishes on the data."""
    depth_pred = capsule_depths(_positions(pred))
    depth_data = capsule_depths(_positions(target))
    excess = torch.relu(depth_pred - depth_data.clamp_min(0))
    overlapping = (depth_pred > 0).float()
    return (excess**2).sum() / overlapping.sum().clamp_min(1)
