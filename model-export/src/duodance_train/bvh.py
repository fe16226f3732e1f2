"""A BVH reader and its forward kinematics (generic; the CMU-specific facts live in cmu_salsa.py).

BVH semantics used here (the de-facto standard, e.g. Blender's importer):
- ``OFFSET`` is the joint's rest position relative to its parent, in the parent's frame, in file units.
- Channels are applied in the order listed as intrinsic rotations: ``Zrotation Xrotation Yrotation``
  gives ``L = Rz @ Rx @ Ry`` (degrees). The root's position channels replace nothing: the root sits
  at ``OFFSET + (Xposition, Yposition, Zposition)``.
- FK: ``G_j = G_parent @ L_j``; ``p_j = p_parent + G_parent @ offset_j``.
- ``End Site`` blocks become joints without channels (named ``<parent>_end``) so that a tip such
  as the toe has a position.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .rotations import euler_to_matrix


class BvhError(ValueError):
    """The file is not a BVH this reader understands; the message says where."""


@dataclass
class BvhMotion:
    """One BVH file. Shapes: ``J`` joints (End Sites included), ``F`` frames."""

    names: list[str]
    parents: list[int]  # -1 for the root; every parent precedes its children
    offsets: np.ndarray  # [J, 3] file units
    channels: list[list[str]]  # per joint, e.g. ["Zrotation", "Xrotation", "Yrotation"]
    values: np.ndarray  # [F, sum(len(channels))] as stored (degrees and file units)
    frame_time_s: float  # as written in the header (may be wrong; the caller decides)

    @property
    def frame_count(self) -> int:
        return self.values.shape[0]

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError as exc:
            raise BvhError(f"joint {name!r} not in the hierarchy") from exc

    def channel_slices(self) -> list[slice]:
        """Column range of each joint's channels in :attr:`values`."""
        slices, start = [], 0
        for chans in self.channels:
            slices.append(slice(start, start + len(chans)))
            start += len(chans)
        return slices

    def local_rotations(self, values: np.ndarray | None = None) -> np.ndarray:
        """Per-joint local rotations ``[F, J, 3, 3]`` from the channel values ``[F, C]``."""
        values = self.values if values is None else values
        frames = values.shape[0]
        rot = np.broadcast_to(np.eye(3), (frames, len(self.names), 3, 3)).copy()
        for j, (chans, cols) in enumerate(zip(self.channels, self.channel_slices())):
            rot_chans = [(k, c[0].upper()) for k, c in enumerate(chans) if c.endswith("rotation")]
            if not rot_chans:
                continue
            angles = values[:, cols][:, [k for k, _ in rot_chans]]
            rot[:, j] = euler_to_matrix(angles, "".join(axis for _, axis in rot_chans))
        return rot

    def root_translation(self, values: np.ndarray | None = None) -> np.ndarray:
        """Root position channels ``[F, 3]`` (file units), zeros where a channel is absent."""
        values = self.values if values is None else values
        out = np.zeros((values.shape[0], 3))
        cols = self.channel_slices()[0]
        for k, chan in enumerate(self.channels[0]):
            if chan.endswith("position"):
                out[:, "XYZ".index(chan[0].upper())] = values[:, cols.start + k]
        return out

    def forward_kinematics(self, values: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Global positions ``[F, J, 3]`` (file units) and global rotations ``[F, J, 3, 3]``."""
        local = self.local_rotations(values)
        frames = local.shape[0]
        positions = np.zeros((frames, len(self.names), 3))
        rotations = np.zeros_like(local)
        for j, parent in enumerate(self.parents):
            if parent < 0:
                positions[:, j] = self.offsets[j] + self.root_translation(values)
                rotations[:, j] = local[:, j]
            else:
                positions[:, j] = positions[:, parent] + rotations[:, parent] @ self.offsets[j]
                rotations[:, j] = rotations[:, parent] @ local[:, j]
        return positions, rotations

    def rest_positions(self) -> np.ndarray:
        """Global joint positions ``[J, 3]`` with every rotation identity (the file's rest pose)."""
        rest = np.zeros((len(self.names), 3))
        for j, parent in enumerate(self.parents):
            rest[j] = self.offsets[j] + (rest[parent] if parent >= 0 else 0.0)
        return rest


def read_bvh(path: str | Path) -> BvhMotion:
    """Parse a BVH file; raises :class:`BvhError` with the line number on malformed input."""
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise BvhError(f"{path}: cannot read: {exc}") from exc
    return parse_bvh(text, source=str(path))


def parse_bvh(text: str, source: str = "<string>") -> BvhMotion:
    lines = [line.strip() for line in text.splitlines()]
    names: list[str] = []
    parents: list[int] = []
    offsets: list[list[float]] = []
    channels: list[list[str]] = []
    stack: list[int] = []
    pending: int | None = None  # joint whose "{" we expect next
    i = 0

    def fail(msg: str) -> BvhError:
        return BvhError(f"{source}:{i + 1}: {msg}")

    if not lines or lines[0] != "HIERARCHY":
        raise BvhError(f"{source}: does not start with HIERARCHY")
    i = 1
    while i < len(lines):
        tokens = lines[i].split()
        if not tokens:
            i += 1
            continue
        head = tokens[0]
        if head in ("ROOT", "JOINT") or (head == "End" and tokens[1:2] == ["Site"]):
            if head == "ROOT" and names:
                raise fail("a second ROOT is not supported")
            if head != "ROOT" and not stack:
                raise fail(f"{head} outside any joint")
            name = f"{names[stack[-1]]}_end" if head == "End" else " ".join(tokens[1:])
            names.append(name)
            parents.append(stack[-1] if stack else -1)
            offsets.append([0.0, 0.0, 0.0])
            channels.append([])
            pending = len(names) - 1
        elif head == "{":
            if pending is None:
                raise fail("'{' without a joint")
            stack.append(pending)
            pending = None
        elif head == "}":
            if not stack:
                raise fail("unbalanced '}'")
            stack.pop()
        elif head == "OFFSET":
            if not stack or len(tokens) != 4:
                raise fail("OFFSET needs 3 numbers inside a joint")
            try:
                offsets[stack[-1]] = [float(t) for t in tokens[1:]]
            except ValueError as exc:
                raise fail(f"bad OFFSET: {exc}") from exc
        elif head == "CHANNELS":
            if not stack:
                raise fail("CHANNELS outside a joint")
            try:
                count = int(tokens[1])
            except (IndexError, ValueError) as exc:
                raise fail("CHANNELS needs a count") from exc
            chans = tokens[2:]
            if len(chans) != count or not all(c[0] in "XYZxyz" for c in chans):
                raise fail(f"CHANNELS declares {count} but lists {chans}")
            channels[stack[-1]] = chans
        elif head == "MOTION":
            break
        else:
            raise fail(f"unexpected {head!r} in HIERARCHY")
        i += 1
    if stack or not names:
        raise BvhError(f"{source}: hierarchy is empty or not closed")
    if i >= len(lines):
        raise BvhError(f"{source}: no MOTION section")

    try:
        frames = int(lines[i + 1].split(":")[1])
        frame_time = float(lines[i + 2].split(":")[1])
    except (IndexError, ValueError) as exc:
        raise BvhError(f"{source}:{i + 2}: expected 'Frames:' and 'Frame Time:'") from exc
    width = sum(len(c) for c in channels)
    rows = [line for line in lines[i + 3:] if line]
    if len(rows) != frames:
        raise BvhError(f"{source}: header says {frames} frames, file has {len(rows)}")
    first_row = i + 3
    for k, row in enumerate(rows):
        if len(row.split()) != width:
            raise BvhError(f"{source}: motion row {k + 1} has {len(row.split())} values, the channels need {width}")
    try:
        values = np.array([[float(v) for v in row.split()] for row in rows], dtype=np.float64)
    except ValueError as exc:
        raise BvhError(f"{source}:{first_row + 1}…: non-numeric motion data: {exc}") from exc
    if frames == 0 or frame_time <= 0:
        raise BvhError(f"{source}: no frames or a non-positive frame time")
    return BvhMotion(names, parents, np.array(offsets), channels, values, frame_time)
