"""What a dance looks like in Blender: imports a GLB the service wrote (skinned box bodies) with
Blender's own glTF importer and measures, frame by frame on the deformed meshes,
- frames where a body's lowest vertex is more than 2 cm below the floor (Blender's z = 0), and
  more than 1 cm;
- frames where a vertex of one body is more than 5 mm inside the other (nearest face of the
  other body's deformed mesh, against its outward normal), counted twice: over the whole bodies,
  and without the forearm and hand boxes (bound to elbows and wrists), since hands that hold or
  an arm around the partner touch by design (the capsules of ``contact_metrics`` leave them out
  the same way).

Runs under the ``bpy`` wheel (Blender 4.5 as a Python 3.11 module), not the training venv:

    python3.11 -m venv /tmp/bpy && /tmp/bpy/bin/pip install "bpy==4.5.*"
    /tmp/bpy/bin/python model-export/tools/blender_contact.py DANCE.glb [MORE.glb …]

Prints one JSON line per file.
"""

import json
import sys

import bpy
from mathutils.bvhtree import BVHTree

FLOOR_TOLERANCES_M = (0.02, 0.01)
INSIDE_TOLERANCE_M = 0.005
FPS = 30
# Vertex groups (joint names) of the boxes a hold touches with: forearm (bound to the elbow), hand.
HOLDING_GROUPS = ("_elbow", "_wrist")


def holding_vertices(body) -> list[bool]:
    """Per vertex of ``body``'s mesh, whether it belongs to a forearm or hand box."""
    names = {g.index: g.name for g in body.vertex_groups}
    return [bool(v.groups) and names[max(v.groups, key=lambda g: g.weight).group].endswith(HOLDING_GROUPS)
            for v in body.data.vertices]


def measure(path: str) -> dict:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps = FPS
    bpy.ops.import_scene.gltf(filepath=path)
    # Skinned meshes only (the importer adds icosphere bone shapes too).
    bodies = sorted((o for o in scene.objects if o.type == "MESH" and o.find_armature()), key=lambda o: o.name)
    if len(bodies) != 2:
        raise SystemExit(f"{path}: expected two body meshes, found {[o.name for o in bodies]}")
    ends = [a.frame_range[1] for a in bpy.data.actions]
    last = int(round(max(ends))) if ends else 0
    holding = [holding_vertices(b) for b in bodies]
    polygons = [[tuple(p.vertices) for p in b.data.polygons] for b in bodies]
    under = {tolerance: [0, 0] for tolerance in FLOOR_TOLERANCES_M}
    lowest = [float("inf"), float("inf")]
    inside_frames = [0, 0]  # whole bodies, without forearms and hands
    for frame in range(0, last + 1):
        scene.frame_set(frame)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        worlds, trees = [], []
        for body in bodies:
            evaluated = body.evaluated_get(depsgraph)
            mesh = evaluated.to_mesh()
            matrix = evaluated.matrix_world
            points = [matrix @ v.co for v in mesh.vertices]
            worlds.append(points)
            trees.append(BVHTree.FromPolygons(points, polygons[len(trees)]))
            evaluated.to_mesh_clear()
        for k, points in enumerate(worlds):
            low = min(p.z for p in points)
            lowest[k] = min(lowest[k], low)
            for tolerance, counts in under.items():
                counts[k] += low < -tolerance
        depth_here = [0.0, 0.0]
        for k, points in enumerate(worlds):
            other = trees[1 - k]
            for vertex, p in enumerate(points):
                location, normal, face, _ = other.find_nearest(p)
                if location is None:
                    continue
                depth = -(p - location).dot(normal)
                depth_here[0] = max(depth_here[0], depth)
                if not holding[k][vertex] and not holding[1 - k][polygons[1 - k][face][0]]:
                    depth_here[1] = max(depth_here[1], depth)
        for kind in (0, 1):
            inside_frames[kind] += depth_here[kind] > INSIDE_TOLERANCE_M
    frames = last + 1
    return {
        "file": path,
        "frames": frames,
        "bodies": [b.name for b in bodies],
        **{f"frames_under_floor_{round(t * 100)}cm": counts for t, counts in under.items()},
        "lowest_vertex_m": [round(v, 4) for v in lowest],
        "interpenetrating_share": round(inside_frames[0] / max(frames, 1), 4),
        "interpenetrating_share_without_forearms_and_hands": round(inside_frames[1] / max(frames, 1), 4),
    }


if __name__ == "__main__":
    for glb in sys.argv[1:]:
        print(json.dumps(measure(glb)), flush=True)
