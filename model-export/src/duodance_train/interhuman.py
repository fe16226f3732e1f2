"""InterHuman-format data (the thesis dataset) into DuoDance's 524-d pair motion.

The format, as InterGen's loader (tr3e/InterGen ``datasets/interhuman.py``, ``utils/preprocess.py``)
reads it::

    ROOT/motions_processed/person1/NAME.npy   [T, ≥ 312] float: 62 joints × 3 positions (metres,
    ROOT/motions_processed/person2/NAME.npy     Z-up), then 21 × 6 SMPL local rotations (6D)
    ROOT/annots/NAME.txt                      one text description per line
    ROOT/train.txt, val.txt, test.txt         clip names, one per line
    ROOT/ignore_list.txt                      clip names to skip (optional)

at 30 fps; only the first 22 joints (SMPL body, our order) are used. Conversion:

- Z-up → Y-up with InterGen's matrix: ``(x, y, z) → (x, z, −y)``;
- both persons share one floor (the lowest joint of either over the clip goes to y = 0), so they
  stay in one world frame (InterGen floors each person separately because it re-places them);
- person1 fills the lead slot, person2 the follow slot (InterHuman has no roles; use the
  dancer-swap augmentation);
- rotations: InterHuman's 6D are SMPL per-joint rotations relative to a root orientation it does
  not store, so they cannot be turned into our bone rotations; we re-derive them from the positions
  by swing-only inverse kinematics (:func:`position_ik`, the HumanML3D approach), which FK
  reproduces exactly. Rest offsets per person = median bone length × the rest direction of the
  CMU-derived skeleton (both are T-poses facing +Z), returned with each clip so a model trained on
  InterHuman can write its own ``skeleton.json``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .constants import N_JOINTS, PARENTS
from .representation import encode
from .rotations import rotation_between
from .skeleton import load_skeleton_offsets

POSITION_COLUMNS = 22 * 3
MIN_COLUMNS = 62 * 3 + 21 * 6  # InterGen reads the rotations at [186:312]
MIN_FRAMES = 15  # InterGen's min_gt_length
Z_UP_TO_Y_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
DEFAULT_SKELETON = Path(__file__).resolve().parents[2] / "data" / "skeleton.json"
SPLITS = ("train", "val", "test")


class InterHumanError(ValueError):
    """A file of the InterHuman layout is missing or has the wrong shape."""


@dataclass
class InterHumanClip:
    name: str
    motion: np.ndarray  # [T, 524] float32, person1 | person2, world frame, 30 fps
    offsets: dict[str, np.ndarray]  # {"lead": [22, 3], "follow": [22, 3]} (person1, person2)
    texts: list[str] = field(default_factory=list)


def read_person(path: Path) -> np.ndarray:
    """Positions ``[T, 22, 3]`` in Y-up metres (floor not yet moved)."""
    try:
        data = np.load(path)
    except (OSError, ValueError) as exc:
        raise InterHumanError(f"{path}: cannot read: {exc}") from exc
    if data.ndim != 2 or data.shape[1] < MIN_COLUMNS or not np.isfinite(data[:, :POSITION_COLUMNS]).all():
        raise InterHumanError(f"{path}: expected finite [T, ≥ {MIN_COLUMNS}], got {data.shape}")
    positions = data[:, :POSITION_COLUMNS].reshape(-1, N_JOINTS, 3).astype(np.float64)
    return positions @ Z_UP_TO_Y_UP.T


def estimate_offsets(positions: np.ndarray, rest_directions: np.ndarray) -> np.ndarray:
    """Rest offsets ``[22, 3]``: median bone length along each rest direction; ``[0]`` = median pelvis height."""
    parents = np.asarray(PARENTS[1:])
    lengths = np.median(np.linalg.norm(positions[:, 1:] - positions[:, parents], axis=-1), axis=0)
    directions = rest_directions[1:] / np.linalg.norm(rest_directions[1:], axis=-1, keepdims=True)
    offsets = np.zeros((N_JOINTS, 3))
    offsets[1:] = directions * lengths[:, None]
    offsets[0, 1] = np.median(positions[:, 0, 1])
    return offsets


def position_ik(positions: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Bone rotations ``[T, 22, 3, 3]`` turning each rest offset onto the observed bone (no twist).

    ``G_0`` is the identity (the representation replaces it by the facing).
    """
    parents = np.asarray(PARENTS[1:])
    frames = positions.shape[0]
    bones = np.zeros((frames, N_JOINTS, 3, 3))
    bones[:, 0] = np.eye(3)
    bones[:, 1:] = rotation_between(np.broadcast_to(offsets[1:], (frames, N_JOINTS - 1, 3)),
                                    positions[:, 1:] - positions[:, parents])
    return bones


def load_clip(root: Path, name: str, rest_directions: np.ndarray) -> InterHumanClip:
    root = Path(root)
    people = [read_person(root / "motions_processed" / person / f"{name}.npy") for person in ("person1", "person2")]
    if people[0].shape != people[1].shape:
        raise InterHumanError(f"{name}: persons have {people[0].shape[0]} and {people[1].shape[0]} frames")
    if people[0].shape[0] < MIN_FRAMES:
        raise InterHumanError(f"{name}: {people[0].shape[0]} frames, fewer than {MIN_FRAMES}")
    floor = min(p[..., 1].min() for p in people)
    for p in people:
        p[..., 1] -= floor
    offsets = {role: estimate_offsets(p, rest_directions) for role, p in zip(("lead", "follow"), people)}
    motion = np.concatenate([encode(p, position_ik(p, offsets[role]))
                             for role, p in zip(("lead", "follow"), people)], axis=1)
    annot = root / "annots" / f"{name}.txt"
    texts = [line.strip() for line in annot.read_text().splitlines() if line.strip()] if annot.exists() else []
    return InterHumanClip(name, motion, offsets, texts)


def _names(path: Path) -> list[str]:
    return [line.strip() for line in path.read_text().splitlines() if line.strip()] if path.exists() else []


def load_interhuman(root: str | Path, split: str = "train", skeleton: Path = DEFAULT_SKELETON) -> list[InterHumanClip]:
    """Every clip of ``split`` (train/val/test) not in ``ignore_list.txt``; unreadable clips raise."""
    root = Path(root)
    if split not in SPLITS:
        raise InterHumanError(f"split must be one of {SPLITS}, got {split!r}")
    listing = root / f"{split}.txt"
    if not listing.exists():
        raise InterHumanError(f"{listing} is missing (not an InterHuman directory?)")
    ignored = set(_names(root / "ignore_list.txt"))
    rest_directions = load_skeleton_offsets(skeleton)["lead"]
    return [load_clip(root, name, rest_directions) for name in _names(listing) if name not in ignored]
