"""An ASF/AMC reader (the original CMU skeletons of trial 12) and its forward kinematics.

Acclaim semantics as used by the CMU database:
- ASF bone: ``direction`` (unit, world frame at rest), ``length`` (units), ``axis a b c XYZ``
  (degrees) defining the bone's local frame ``C = Rz(c) Ry(b) Rx(a)``, and ``dof`` among rx ry rz.
- AMC frame: per bone the dof values (degrees); the motion rotation is ``M = Rz(rz) Ry(ry) Rx(rx)``
  and the bone's global rotation is ``G = G_parent · C · M · C⁻¹``. The root's ``order``
  (``TX TY TZ RX RY RZ``) gives its position and rotation, its ``axis`` the Euler order.
- A bone's end point is ``p_parent_end + length · G · direction``; the root is a point.
- Units: ``:units length L`` means 1 unit = 1/L inch, angles in degrees (``:DEGREES``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .rotations import euler_to_matrix


class AsfAmcError(ValueError):
    """The ASF or AMC text is malformed; the message says where."""


@dataclass
class AsfSkeleton:
    names: list[str]  # "root" first, then bones in an order where parents precede children
    parents: list[int]  # -1 for the root
    directions: np.ndarray  # [B, 3] unit vectors
    lengths: np.ndarray  # [B] units
    axes: np.ndarray  # [B, 3, 3] C matrices
    dofs: list[list[str]]  # e.g. ["rx", "ry", "rz"]; root: its "order"
    metres_per_unit: float
    root_axis_order: str

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError as exc:
            raise AsfAmcError(f"bone {name!r} not in the skeleton") from exc


def _tokens_by_section(text: str) -> dict[str, list[list[str]]]:
    sections: dict[str, list[list[str]]] = {}
    current = None
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        if line.startswith(":"):
            parts = line.split()
            current = parts[0][1:]
            sections.setdefault(current, [])
            if len(parts) > 1:
                sections[current].append(parts[1:])
        elif current is not None:
            sections[current].append(line.split())
    return sections


def read_asf(path: str | Path) -> AsfSkeleton:
    path = Path(path)
    try:
        sections = _tokens_by_section(path.read_text())
    except (OSError, UnicodeDecodeError) as exc:
        raise AsfAmcError(f"{path}: cannot read: {exc}") from exc
    for required in ("units", "root", "bonedata", "hierarchy"):
        if required not in sections:
            raise AsfAmcError(f"{path}: no :{required} section")
    units = {row[0]: row[1] for row in sections["units"] if len(row) >= 2}
    try:
        metres_per_unit = 0.0254 / float(units.get("length", "1"))
    except ValueError as exc:
        raise AsfAmcError(f"{path}: bad units length") from exc
    root = {row[0]: row[1:] for row in sections["root"]}
    bones: dict[str, dict] = {}
    current: dict | None = None
    for row in sections["bonedata"]:
        key = row[0]
        if key == "begin":
            current = {"dof": []}
        elif key == "end":
            if current is None or "name" not in current:
                raise AsfAmcError(f"{path}: bone without a name")
            bones[current["name"]] = current
            current = None
        elif current is not None:
            try:
                if key == "name":
                    current["name"] = row[1]
                elif key == "direction":
                    current["direction"] = np.array([float(v) for v in row[1:4]])
                elif key == "length":
                    current["length"] = float(row[1])
                elif key == "axis":
                    current["axis"] = euler_to_matrix([float(v) for v in row[1:4]][::-1], row[4][::-1])
                elif key == "dof":
                    current["dof"] = [d.lower() for d in row[1:]]
            except (IndexError, ValueError) as exc:
                raise AsfAmcError(f"{path}: bad {key} line {row}") from exc
    children: dict[str, list[str]] = {}
    for row in sections["hierarchy"]:
        if row[0] in ("begin", "end"):
            continue
        children.setdefault(row[0], []).extend(row[1:])
    names, parents = ["root"], [-1]
    queue = ["root"]
    while queue:
        parent = queue.pop(0)
        for child in children.get(parent, []):
            if child not in bones:
                raise AsfAmcError(f"{path}: hierarchy names unknown bone {child!r}")
            names.append(child)
            parents.append(names.index(parent))
            queue.append(child)
    missing = [n for n in names[1:] if not {"direction", "length", "axis"} <= bones[n].keys()]
    if missing:
        raise AsfAmcError(f"{path}: bones without direction/length/axis: {missing}")
    axis_order = root.get("axis", ["XYZ"])[0]
    root_axis = euler_to_matrix([float(v) for v in root.get("orientation", ["0", "0", "0"])][::-1], axis_order[::-1])
    return AsfSkeleton(
        names=names,
        parents=parents,
        directions=np.array([np.zeros(3)] + [bones[n]["direction"] for n in names[1:]]),
        lengths=np.array([0.0] + [bones[n]["length"] for n in names[1:]]),
        axes=np.array([root_axis] + [bones[n]["axis"] for n in names[1:]]),
        dofs=[[d.lower() for d in root.get("order", [])]] + [bones[n]["dof"] for n in names[1:]],
        metres_per_unit=metres_per_unit,
        root_axis_order=axis_order,
    )


def read_amc(path: str | Path, skeleton: AsfSkeleton) -> np.ndarray:
    """Global bone end positions ``[F, B, 3]`` in metres (B = ``len(skeleton.names)``)."""
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise AsfAmcError(f"{path}: cannot read: {exc}") from exc
    frames: list[dict[str, list[float]]] = []
    for number, line in enumerate(lines, 1):
        line = line.strip()
        if not line or line.startswith(("#", ":")):
            continue
        parts = line.split()
        if len(parts) == 1 and parts[0].isdigit():
            frames.append({})
        elif frames:
            try:
                frames[-1][parts[0]] = [float(v) for v in parts[1:]]
            except ValueError as exc:
                raise AsfAmcError(f"{path}:{number}: non-numeric values") from exc
        else:
            raise AsfAmcError(f"{path}:{number}: data before the first frame number")
    if not frames:
        raise AsfAmcError(f"{path}: no frames")
    return forward_kinematics(skeleton, frames, source=str(path))


def _motion_angles(dofs: list[str], values: list[float]) -> np.ndarray:
    angles = np.zeros(3)
    for dof, value in zip(dofs, values):
        if dof in ("rx", "ry", "rz"):
            angles["xyz".index(dof[1])] = value
    return angles


def forward_kinematics(skeleton: AsfSkeleton, frames: list[dict[str, list[float]]], source: str) -> np.ndarray:
    count, bones = len(frames), len(skeleton.names)
    angles = np.zeros((count, bones, 3))
    root_position = np.zeros((count, 3))
    for f, frame in enumerate(frames):
        for b, name in enumerate(skeleton.names):
            values = frame.get(name)
            if values is None:
                if skeleton.dofs[b] and b > 0:
                    raise AsfAmcError(f"{source}: frame {f + 1} lacks bone {name!r}")
                continue
            if len(values) != len(skeleton.dofs[b]):
                raise AsfAmcError(f"{source}: frame {f + 1} bone {name!r} has {len(values)} values, dof {skeleton.dofs[b]}")
            angles[f, b] = _motion_angles(skeleton.dofs[b], values)
            if b == 0:
                for dof, value in zip(skeleton.dofs[0], values):
                    if dof in ("tx", "ty", "tz"):
                        root_position[f, "xyz".index(dof[1])] = value
    # Bones: M = Rz Ry Rx (fixed-axis x, then y, then z); the root likewise in its own axis order.
    motion = euler_to_matrix(angles[..., ::-1], "ZYX")
    root_order = skeleton.root_axis_order[::-1]
    motion[:, 0] = euler_to_matrix(angles[:, 0, ["XYZ".index(a) for a in root_order]], root_order)
    axes, axes_inv = skeleton.axes, np.swapaxes(skeleton.axes, -1, -2)
    rotations = np.zeros((count, bones, 3, 3))
    positions = np.zeros((count, bones, 3))
    for b, parent in enumerate(skeleton.parents):
        local = axes[b] @ motion[:, b] @ axes_inv[b]
        if parent < 0:
            rotations[:, b] = local
            positions[:, b] = root_position
        else:
            rotations[:, b] = rotations[:, parent] @ local
            positions[:, b] = positions[:, parent] + skeleton.lengths[b] * (rotations[:, b] @ skeleton.directions[b])
    return positions * skeleton.metres_per_unit
