"""The 22-joint SMPL-order skeleton, its forward kinematics, the DAZ → SMPL retarget and skeleton.json.

**FK convention** (what ``server/crates/motion`` implements; docs/contracts.md §2). Each joint
``j ≥ 1`` carries the rotation of the *bone that ends at it* (parent(j) → j), as in HumanML3D /
InterGen's inverse kinematics::

    G_0 = R_y(θ)                            # root rotation = facing, derived from positions (§3)
    G_j = G_parent(j) @ L_j                 # j = 1 … 21 in index order (parents come first)
    p_0 = root translation (pelvis position)
    p_j = p_parent(j) + G_j @ offsets[j]

``L_j`` is what the 262-d representation stores as 6D (rows 0–1 of ``L_j``). Matrices act on column
vectors. Because every bone has its own rotation, branching joints (pelvis → hips and spine1;
spine3 → neck and collars) reproduce all children exactly although the root rotation is yaw only.
To get the usual per-joint rotations (glTF/BVH: a joint's rotation turns its children's offsets),
take for joint ``p`` the bone rotation ``G_c`` of its child ``c`` (:data:`SKINNING_CHILD`: the one
continuing the chain; in the CMU data all children of one joint carry the same rotation) and the
parent's rotation for leaves (head, wrists, toes), i.e. identity relative to the parent.

**Retarget from the DAZ figure** of the CMU BVHs: SMPL joint j sits at the DAZ joint
:data:`DAZ_JOINT_OF` [j], except two points fixed on DAZ segments: spine3 (DAZ lacks it) at
:data:`SPINE3_FRACTION` of the chest → neck bone, and the pelvis at the CMU root, i.e. the DAZ hip
moved by ``−d`` in the hip's frame, ``d`` being the README's per-subject fit of
``P_bvh = s·P_cmu + R_root·d``. The CMU root sits ~10 cm above the hip joints like SMPL's pelvis
(the DAZ hip is 3 cm below them), and it is the root of the README's distance checks (its lateral
3 mm of ``d`` is dropped to keep the skeleton symmetric). Each SMPL joint's bone rotation is the DAZ
global rotation of the segment carrying the bone, so FK reproduces the DAZ positions exactly (float
error): the DAZ buttock joints between hip and thighs have constant zero rotation in every file.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .bvh import BvhMotion
from .constants import CONTACT_JOINTS, FPS, JOINT_NAMES, N_JOINTS, PARENTS

# Position source of each SMPL joint in the DAZ hierarchy ("spine3" is virtual, see module doc).
DAZ_JOINT_OF = [
    "hip", "lThigh", "rThigh", "abdomen", "lShin", "rShin", "chest", "lFoot", "rFoot",
    "spine3", "lFoot_end", "rFoot_end", "neck", "lCollar", "rCollar", "head", "lShldr", "rShldr",
    "lForeArm", "rForeArm", "lHand", "rHand",
]
SPINE3 = JOINT_NAMES.index("spine3")
SPINE3_FRACTION = 0.35  # spine3 = chest + 0.35 · (neck − chest), rigid on the chest
# Child whose bone rotation becomes a joint's own rotation in per-joint (glTF/BVH) form; -1 = leaf.
SKINNING_CHILD = [3, 4, 5, 6, 7, 8, 9, 10, 11, 12, -1, -1, 15, 16, 17, -1, 18, 19, 20, 21, -1, -1]
# Left/right partner of every joint (mirroring); centre joints map to themselves.
MIRROR_JOINTS = [0, 2, 1, 3, 5, 4, 6, 8, 7, 9, 11, 10, 12, 14, 13, 15, 17, 16, 19, 18, 21, 20]


def forward_kinematics(
    offsets: np.ndarray, root_position: np.ndarray, root_rotation: np.ndarray, local_rotations: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The FK of the module docstring.

    offsets: ``[22, 3]`` m; root_position: ``[F, 3]`` m; root_rotation: ``[F, 3, 3]``;
    local_rotations: ``[F, 21, 3, 3]`` (joints 1…21). Returns positions ``[F, 22, 3]`` and bone
    rotations ``G`` ``[F, 22, 3, 3]``.
    """
    frames = root_position.shape[0]
    positions = np.zeros((frames, N_JOINTS, 3))
    bone_rotations = np.zeros((frames, N_JOINTS, 3, 3))
    positions[:, 0] = root_position
    bone_rotations[:, 0] = root_rotation
    for j in range(1, N_JOINTS):
        parent = PARENTS[j]
        bone_rotations[:, j] = bone_rotations[:, parent] @ local_rotations[:, j - 1]
        positions[:, j] = positions[:, parent] + bone_rotations[:, j] @ offsets[j]
    return positions, bone_rotations


def per_joint_rotations(bone_rotations: np.ndarray) -> np.ndarray:
    """Global per-joint rotations ``[F, 22, 3, 3]`` (glTF/BVH sense) from bone rotations ``[F, 22, 3, 3]``.

    Joint p takes the bone rotation of :data:`SKINNING_CHILD` [p]; a leaf takes its parent's.
    Standard FK ``p_j = p_parent + R_parent @ offsets[j]`` with these reproduces the positions
    wherever all children of a joint share one bone rotation (the CMU data).
    """
    out = np.empty_like(bone_rotations)
    for joint, child in enumerate(SKINNING_CHILD):
        out[:, joint] = bone_rotations[:, child] if child >= 0 else out[:, PARENTS[joint]]
    return out


def daz_segment_of(joint: int) -> str:
    """DAZ joint whose global rotation turns the bone parent(joint) → joint."""
    parent = PARENTS[joint]
    return "chest" if parent == SPINE3 or joint == SPINE3 else DAZ_JOINT_OF[parent]


def _daz_positions(
    bvh: BvhMotion, daz_positions: np.ndarray, daz_rotations: np.ndarray, pelvis_offset_units: np.ndarray
) -> np.ndarray:
    """SMPL-joint positions ``[F, 22, 3]`` from DAZ FK results (file units).

    pelvis_offset_units: ``[3]`` pelvis position relative to the DAZ hip in the hip's frame.
    """
    chest, neck, hip = bvh.index("chest"), bvh.index("neck"), bvh.index("hip")
    out = np.zeros(daz_positions.shape[:-2] + (N_JOINTS, 3))
    for j, name in enumerate(DAZ_JOINT_OF):
        if j == 0:
            out[..., j, :] = daz_positions[..., hip, :] + daz_rotations[..., hip, :, :] @ pelvis_offset_units
        elif j == SPINE3:
            out[..., j, :] = daz_positions[..., chest, :] + SPINE3_FRACTION * (
                daz_rotations[..., chest, :, :] @ bvh.offsets[neck]
            )
        else:
            out[..., j, :] = daz_positions[..., bvh.index(name), :]
    return out


def rest_offsets_from_daz(bvh: BvhMotion, metres_per_unit: float, pelvis_offset_units: np.ndarray) -> np.ndarray:
    """Rest offsets ``[22, 3]`` (metres) of the retargeted skeleton, from the BVH rest pose.

    ``offsets[0]`` is the pelvis rest position above the floor origin (the DAZ figure stands on
    y = 0 in its rest pose); the others are differences of rest positions, which at rest are also
    expressed in the parent's frame since all rest rotations are identity.
    """
    rest = bvh.rest_positions()
    identity = np.broadcast_to(np.eye(3), (len(bvh.names), 3, 3))
    smpl_rest = _daz_positions(bvh, rest, identity, pelvis_offset_units) * metres_per_unit
    offsets = smpl_rest.copy()
    for j in range(1, N_JOINTS):
        offsets[j] = smpl_rest[j] - smpl_rest[PARENTS[j]]
    lowest_foot = smpl_rest[CONTACT_JOINTS, 1].min()
    offsets[0] = smpl_rest[0] - np.array([0.0, lowest_foot, 0.0])
    return offsets


def retarget_daz(
    bvh: BvhMotion, values: np.ndarray, metres_per_unit: float, pelvis_offset_units: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Positions ``[F, 22, 3]`` (metres) and bone rotations ``G`` ``[F, 22, 3, 3]`` of the SMPL joints.

    ``G[:, 0]`` is the DAZ hip's own global rotation (the representation replaces it by the facing).
    """
    daz_positions, daz_rotations = bvh.forward_kinematics(values)
    positions = _daz_positions(bvh, daz_positions, daz_rotations, pelvis_offset_units) * metres_per_unit
    segments = ["hip"] + [daz_segment_of(j) for j in range(1, N_JOINTS)]
    rotations = daz_rotations[:, [bvh.index(s) for s in segments]]
    return positions, rotations


def skeleton_document(offsets_by_role: dict[str, np.ndarray]) -> dict:
    """The ``skeleton.json`` object of docs/contracts.md §2."""
    return {
        "joints": list(JOINT_NAMES),
        "parents": list(PARENTS),
        "fps": FPS,
        "dancers": {
            role: {"offsets": np.round(offsets_by_role[role], 6).tolist()} for role in ("lead", "follow")
        },
        "contact_joints": list(CONTACT_JOINTS),
        "fk_convention": "bone rotations: G_0 = R_y(facing); G_j = G_parent @ L_j; "
        "p_j = p_parent + G_j @ offsets[j] (model-export/src/duodance_train/skeleton.py)",
    }


def write_skeleton_json(path: Path, offsets_by_role: dict[str, np.ndarray]) -> None:
    """Write ``skeleton.json``: one key per line, one offset row per line (diff-friendly)."""
    doc = skeleton_document(offsets_by_role)
    lines = []
    for key, value in doc.items():
        if key == "dancers":
            roles = []
            for role, dancer in value.items():
                rows = ",\n      ".join(json.dumps(row) for row in dancer["offsets"])
                roles.append(f'    "{role}": {{"offsets": [\n      {rows}]}}')
            lines.append('  "dancers": {\n' + ",\n".join(roles) + "}")
        else:
            lines.append(f"  {json.dumps(key)}: {json.dumps(value)}")
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text("{\n" + ",\n".join(lines) + "\n}\n")


def load_skeleton_offsets(path: Path) -> dict[str, np.ndarray]:
    """``{"lead": [22, 3], "follow": [22, 3]}`` from a ``skeleton.json``."""
    doc = json.loads(Path(path).read_text())
    if doc.get("joints") != JOINT_NAMES or doc.get("parents") != PARENTS:
        raise ValueError(f"{path}: joints or parents differ from docs/contracts.md §2")
    return {role: np.asarray(doc["dancers"][role]["offsets"], dtype=np.float64) for role in ("lead", "follow")}
