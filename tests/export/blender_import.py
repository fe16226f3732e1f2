"""Imports DuoDance export files into real Blender (the `bpy` module) and checks what Blender sees.

Usage: python blender_import.py INDEX.json [--report OUT.json]

INDEX.json (written by the export crate's `write_samples` example next to the samples):
    {"fps": 30, "entries": [{"file": "duet.glb", "kind": "gltf" | "bvh" | "vrma", "frames": 300,
      "mesh": true, "characters": [{"role": "lead", "bones": ["lead_pelvis", ...]}, ...],
      "checks": [{"frame": 0, "bone": "lead_left_wrist", "position": [x, y, z]}, ...],
      "floor_frames": [0, 30], "tolerance_m": 0.002, "floor_tolerance_m": 0.01,
      "holds": [{"frame": 71, "lead_bone": "lead_left_wrist", "follow_bone": "follow_right_wrist",
                 "distance_m": 0.06}, ...], "hold_distance_m": 0.15}, ...,
     {"file": "mannequin-lead.vrm", "kind": "gltf", "static": true, "mesh": true,
      "characters": [{"role": "lead", "bones": ["hips", ...]}],
      "rest_checks": [{"bone": "hips", "position": [x, y, z]}, ...]}]}
`file` is relative to the index's directory; `frame` is 0-based in the file (time frame / fps);
`position` is metres in the file's own frame (glTF and our BVH: Y-up, floor at y = 0).

Every entry is imported into a fresh empty scene and checked; one `ok`/`FAIL` line per check, and
the exit status is 1 if any check failed.
- Animations (kinds `gltf`, `bvh`): the import itself; one armature per character with exactly
  the expected bone names; the animation's frame rate and frame range; the world position of the
  check bones; for entries with a mesh, the lowest skinned vertex against the floor; and, for the
  files of both dancers, each listed hand hold: the two posed wrists within `hold_distance_m` of
  each other and as far apart as the JSON document has them (within `tolerance_m`). A file of
  both dancers that lists no hold fails: the hold check must not pass for want of holds.
- VRM models (kind `gltf`, `static`: the `.vrm` mannequins): one armature with exactly the VRM
  humanoid bone names, no animation (no action in the file), the rest positions of the listed
  joints (bone heads at rest), and the skinned body's lowest vertex with the armature in its rest
  position on the floor, within `floor_tolerance_m` up or down.
- VRM animations (kind `vrma`): a node per humanoid bone, named by it, under the character's
  root node, and no armature; the keys cover every frame at 30 fps; the world position of the
  check bones' nodes.

Conventions of Blender 4.5's importers, verified on the samples of `write_samples`:
- Axes: both importers turn Y-up into Blender's Z-up, file (x, y, z) -> Blender (x, -z, y), and
  bake the rotation into the bones (the armature objects keep an identity matrix). So a Blender
  world point (bx, by, bz) is (bx, bz, -by) in the file; metres stay metres (scale 1).
- Frames, glTF: keyframe times are seconds and the importer multiplies them by the scene's fps
  *at import time*, with no offset: file frame f lands on Blender frame f (0-based). glTF does
  not store a frame rate and the factory scene runs at 24 fps (300 keys would span 0..239.2), so
  the scene is set to the index's fps before the import.
- Frames, BVH: the importer puts file frame 0 on Blender frame 1 (`frame_start`), so file frame f
  is Blender frame f + 1; `update_scene_fps` sets the scene's fps from `Frame Time`.
- In both cases the keys cover exactly `frames` whole frames (last - first + 1 == frames): no
  +-1 slack is needed, and none is allowed, so a dropped or extra frame fails.
- Bones: glTF gives one armature per character node (`lead`, `follow`) with bones named like the
  joint nodes (`lead_pelvis`, ...); BVH gives one armature named after the file, one bone per
  joint named like the joint (`pelvis`, ...), `End Site`s become bone tails, not bones. A bone's
  head is its joint; BVH's root bone rests at the origin (OFFSET 0) and its location channel
  carries the world pelvis, so the posed head is the world pelvis, as in glTF.
- The glTF importer also adds an `Icosphere` mesh per armature (the bones' display shape, in a
  hidden collection), so a character's body is found through its Armature modifier.
- VRM: the glTF importer reads a file by its content, so it takes `.vrm` and `.vrma` as they
  are, named so (no copy to `.glb` is needed), and ignores the `VRMC_vrm` and
  `VRMC_vrm_animation` extensions. A `.vrm` mannequin becomes an armature named after the dancer
  with the humanoid bone names, its skinned body and no action. A `.vrma` has no skin, so it
  becomes empties, one per node, named like the nodes (`lead`, `hips`, ...); each humanoid
  empty has its own slot of the file's action, with a key per frame like the glTF armatures, and
  its world location is the joint.
"""

import argparse
import json
import math
import sys
from pathlib import Path

import bpy
from bpy_extras import anim_utils
from mathutils import Vector

# Blender frame of file frame 0, per kind (see the module docstring).
FIRST_BLENDER_FRAME = {"gltf": 0, "vrma": 0, "bvh": 1}
DEFAULT_TOLERANCE_M = 0.002
DEFAULT_FLOOR_TOLERANCE_M = 0.01
# duodance_motion::contact_metrics::HAND_HOLD_DISTANCE_M.
DEFAULT_HOLD_DISTANCE_M = 0.15
# Keyframes count as "on a whole frame" within this many frames (glTF times are float32 seconds).
FRAME_EPSILON = 1e-3
ZIP_SIGNATURE = b"PK\x03\x04"


class ImportFailed(Exception):
    """The file could not be imported; the message says why."""


class Results:
    """Prints one line per check and keeps them for the report."""

    def __init__(self):
        self.checks = []

    def record(self, file, name, ok, detail):
        print(f"{'ok  ' if ok else 'FAIL'} {file}: {name}: {detail}", flush=True)
        self.checks.append({"file": file, "check": name, "ok": ok, "detail": detail})

    @property
    def failed(self):
        return sum(not c["ok"] for c in self.checks)


def to_file_frame(blender_point):
    """Blender world point (Z-up) -> the file's Y-up frame, metres."""
    return Vector((blender_point.x, blender_point.z, -blender_point.y))


def fmt(point):
    return "(" + ", ".join(f"{c:+.4f}" for c in point) + ")"


def import_file(path, kind, fps):
    """Empties the scene and imports `path`; raises ImportFailed with a readable reason."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    if not path.is_file():
        raise ImportFailed(f"{path} does not exist")
    try:
        if kind in ("gltf", "vrma"):
            # glTF keys are seconds, turned into frames with the scene's fps at import time
            # (Blender's fps is a whole number; the importer multiplies by fps * fps_base, so
            # fps_base must stay 1).
            scene.render.fps = round(fps)
            scene.render.fps_base = 1.0
            result = bpy.ops.import_scene.gltf(filepath=str(path))
        elif kind == "bvh":
            with path.open("rb") as file:
                if file.read(4) == ZIP_SIGNATURE:
                    raise ImportFailed("is a zip archive (PK signature), not BVH text: unzip it first")
            result = bpy.ops.import_anim.bvh(filepath=str(path), update_scene_fps=True)
        else:
            raise ImportFailed(f"unknown kind {kind!r} (expected 'gltf', 'vrma' or 'bvh')")
    except RuntimeError as error:
        # bpy.ops turns an importer's exception into RuntimeError("Error: Python: Traceback ...
        # ExceptionType: message\nLocation: .../bpy/ops.py:109"): keep the exception's line.
        lines = [line.strip() for line in str(error).splitlines()
                 if line.strip() and not line.startswith("Location:")]
        raise ImportFailed(f"importer raised: {lines[-1] if lines else error}") from None
    if result != {"FINISHED"}:
        raise ImportFailed(f"importer returned {sorted(result)}")


def match_armatures(characters, armatures):
    """Pairs each character with the unused armature sharing the most bone names with it."""
    unused = list(armatures)
    pairs = []
    for character in characters:
        expected = set(character["bones"])
        best = max(unused, key=lambda arm: len(expected & set(arm.data.bones.keys())), default=None)
        if best is not None:
            unused.remove(best)
        pairs.append((character, best))
    return pairs


def key_frames(obj):
    """Blender frames of all keyframes of the object's own action slot (Blender 4.4+ actions
    hold one slot per animated object: the glTF's `dance` action drives both dancers)."""
    animation = obj.animation_data
    if animation is None or animation.action is None:
        return []
    channelbag = anim_utils.action_get_channelbag_for_slot(animation.action, animation.action_slot)
    if channelbag is None:
        return []
    return [key.co.x for curve in channelbag.fcurves for key in curve.keyframe_points]


def check_timing(results, file, kind, fps, frames, objects, role):
    """The keys of `objects` (an armature, or a VRM animation's humanoid empties) together."""
    first = FIRST_BLENDER_FRAME[kind]
    keys = [key for obj in objects for key in key_frames(obj)]
    if not keys:
        results.record(file, f"{role} animation", False, "no keyframes on the " + (
            "armature" if len(objects) == 1 else f"{len(objects)} nodes"))
        return
    start, end = min(keys), max(keys)
    covered = end - start + 1
    off_frame = [k for k in keys if abs(k - round(k)) > FRAME_EPSILON]
    ok = abs(start - first) <= FRAME_EPSILON and abs(covered - frames) <= FRAME_EPSILON and not off_frame
    detail = (f"keys on Blender frames {start:g}..{end:g} = {covered:g} frames at {fps:g} fps "
              f"(expected {first}..{first + frames - 1} = {frames})")
    if off_frame:
        detail += f"; {len(off_frame)} keys between frames, e.g. {off_frame[0]:.4f}"
    results.record(file, f"{role} animation covers {frames} frames", ok, detail)


def posed_joint(bone_owner, bone):
    """The posed world position of joint `bone` in the file's frame, or None: the head of the
    pose bone of an armature, or the world location of a VRM animation's empty."""
    owner = bone_owner.get(bone)
    if owner is None:
        return None
    if owner.type == "EMPTY":
        return to_file_frame(owner.matrix_world.translation)
    if bone not in owner.pose.bones:
        return None
    # pose_bone.head: the posed joint in armature space, metres.
    return to_file_frame(owner.matrix_world @ owner.pose.bones[bone].head)


def check_positions(results, file, kind, checks, bone_owner, tolerance_m):
    scene = bpy.context.scene
    for check in checks:
        frame, bone, expected = check["frame"], check["bone"], Vector(check["position"])
        name = f"frame {frame} {bone}"
        scene.frame_set(frame + FIRST_BLENDER_FRAME[kind])
        actual = posed_joint(bone_owner, bone)
        if actual is None:
            results.record(file, name, False, "no such bone in the imported armatures")
            continue
        error_m = (actual - expected).length
        results.record(file, name, error_m <= tolerance_m,
                       f"at {fmt(actual)} m, expected {fmt(expected)}, off {error_m * 1000:.3f} mm "
                       f"(tolerance {tolerance_m * 1000:g} mm)")


def check_holds(results, file, kind, holds, bone_owner, hold_distance_m, tolerance_m):
    """Each listed hold: the two posed wrists within the hold distance, and as far apart as the
    JSON document has them (within the position tolerance)."""
    scene = bpy.context.scene
    for hold in holds:
        frame, lead, follow, expected = hold["frame"], hold["lead_bone"], hold["follow_bone"], hold["distance_m"]
        name = f"frame {frame} hand hold {lead} - {follow}"
        scene.frame_set(frame + FIRST_BLENDER_FRAME[kind])
        a, b = posed_joint(bone_owner, lead), posed_joint(bone_owner, follow)
        if a is None or b is None:
            results.record(file, name, False, "no such bones in the imported armatures")
            continue
        distance = (a - b).length
        ok = distance <= hold_distance_m and abs(distance - expected) <= tolerance_m
        results.record(file, name, ok,
                       f"wrists {distance * 1000:.1f} mm apart, JSON {expected * 1000:.1f} mm "
                       f"(hold within {hold_distance_m * 1000:.0f} mm, tolerance {tolerance_m * 1000:g} mm)")


def lowest_vertex_height(meshes):
    """Lowest world height (file y = Blender z, metres) of the skinned, evaluated meshes."""
    depsgraph = bpy.context.evaluated_depsgraph_get()
    lowest = math.inf
    for mesh_object in meshes:
        evaluated = mesh_object.evaluated_get(depsgraph)
        mesh = evaluated.to_mesh()
        lowest = min([lowest] + [(evaluated.matrix_world @ v.co).z for v in mesh.vertices])
        evaluated.to_mesh_clear()
    return lowest


def skinned_meshes(armature):
    return [obj for obj in bpy.context.scene.objects if obj.type == "MESH"
            and any(m.type == "ARMATURE" and m.object == armature for m in obj.modifiers)]


def check_floor(results, file, kind, floor_frames, armature, role, floor_tolerance_m):
    meshes = skinned_meshes(armature)
    if not meshes:
        results.record(file, f"{role} mesh", False, f"no mesh with an Armature modifier on {armature.name!r}")
        return
    for frame in floor_frames:
        bpy.context.scene.frame_set(frame + FIRST_BLENDER_FRAME[kind])
        lowest = lowest_vertex_height(meshes)
        results.record(file, f"frame {frame} {role} above the floor", lowest >= -floor_tolerance_m,
                       f"lowest vertex y = {lowest:+.4f} m (floor 0, tolerance {floor_tolerance_m:g} m)")


def check_static_model(results, file, entry, armature, role):
    """A model without animation (the VRM mannequin): its rest pose. The joints' rest positions
    (bone heads in the armature's rest, not posed) and the skinned body's lowest vertex with the
    armature in its rest position, which must be on the floor (within the floor tolerance, up or
    down)."""
    actions = sorted(action.name for action in bpy.data.actions)
    animated = sorted(obj.name for obj in bpy.context.scene.objects
                      if obj.animation_data is not None and obj.animation_data.action is not None)
    results.record(file, "no animation (a static model)", not actions and not animated,
                   f"{len(actions)} actions {actions}, animated objects {animated}")
    tolerance_m = entry.get("tolerance_m", DEFAULT_TOLERANCE_M)
    for check in entry.get("rest_checks", []):
        bone, expected = check["bone"], Vector(check["position"])
        name = f"rest {bone}"
        if bone not in armature.data.bones:
            results.record(file, name, False, f"no such bone in {armature.name!r}")
            continue
        # bone.head_local: the joint at rest in armature space, metres.
        actual = to_file_frame(armature.matrix_world @ armature.data.bones[bone].head_local)
        error_m = (actual - expected).length
        results.record(file, name, error_m <= tolerance_m,
                       f"at {fmt(actual)} m, expected {fmt(expected)}, off {error_m * 1000:.3f} mm "
                       f"(tolerance {tolerance_m * 1000:g} mm)")
    if not entry.get("mesh"):
        return
    meshes = skinned_meshes(armature)
    if not meshes:
        results.record(file, f"{role} mesh", False, f"no mesh with an Armature modifier on {armature.name!r}")
        return
    floor_tolerance_m = entry.get("floor_tolerance_m", DEFAULT_FLOOR_TOLERANCE_M)
    armature.data.pose_position = "REST"
    lowest = lowest_vertex_height(meshes)
    armature.data.pose_position = "POSE"
    results.record(file, f"rest {role} on the floor", abs(lowest) <= floor_tolerance_m,
                   f"lowest vertex y = {lowest:+.4f} m (floor 0, tolerance +-{floor_tolerance_m:g} m)")


def check_vrma(results, file, entry, fps):
    """A VRM animation: Blender's glTF importer makes an empty per node (the file has no skin, so
    no armature): the character node (`lead`, a scene root) and, below it, one empty per humanoid
    bone, named by it and carrying its keys."""
    scene = bpy.context.scene
    armatures = [obj.name for obj in scene.objects if obj.type == "ARMATURE"]
    bone_owner = {}
    for character in entry["characters"]:
        role = character["role"]
        top = scene.objects.get(role)
        if top is None or top.type != "EMPTY" or top.parent is not None:
            results.record(file, f"{role} node", False, f"no root empty named {role!r}; armatures {armatures}")
            continue
        nodes = [obj for obj in top.children_recursive if obj.type == "EMPTY"]
        expected, actual = set(character["bones"]), {obj.name for obj in nodes}
        missing, extra = sorted(expected - actual), sorted(actual - expected)
        results.record(file, f"{role} humanoid nodes", not missing and not extra and not armatures,
                       f"empty {role!r} with {len(actual)} empties below, {len(armatures)} armatures"
                       + (f", missing {missing}" if missing else "") + (f", extra {extra}" if extra else ""))
        bone_owner.update((obj.name, obj) for obj in nodes)
        check_timing(results, file, "vrma", fps, entry["frames"], nodes, role)
    check_positions(results, file, "vrma", entry.get("checks", []), bone_owner,
                    entry.get("tolerance_m", DEFAULT_TOLERANCE_M))


def check_entry(results, base, entry, fps):
    file, kind = entry["file"], entry["kind"]
    try:
        import_file(base / file, kind, fps)
    except ImportFailed as error:
        results.record(file, f"import as {kind}", False, str(error))
        return
    results.record(file, f"import as {kind}", True, "imported")
    if kind == "vrma":
        check_vrma(results, file, entry, fps)
        return

    scene = bpy.context.scene
    if kind == "bvh":
        # glTF has no frame rate to check: it is the index's, set before the import.
        ok = scene.render.fps == fps and abs(scene.render.fps_base - 1.0) < 1e-6
        results.record(file, "scene fps from the file", ok,
                       f"{scene.render.fps} fps, fps_base {scene.render.fps_base:g} (expected {fps:g}, 1)")

    characters = entry["characters"]
    armatures = [obj for obj in scene.objects if obj.type == "ARMATURE"]
    results.record(file, "one armature per character", len(armatures) == len(characters),
                   f"{len(armatures)} armatures {sorted(a.name for a in armatures)}, {len(characters)} characters")

    bone_owner = {}
    for character, armature in match_armatures(characters, armatures):
        role = character["role"]
        if armature is None:
            results.record(file, f"{role} bones", False, "no armature left for this character")
            continue
        expected, actual = set(character["bones"]), set(armature.data.bones.keys())
        missing, extra = sorted(expected - actual), sorted(actual - expected)
        results.record(file, f"{role} bones", not missing and not extra,
                       f"armature {armature.name!r}: {len(actual)} bones"
                       + (f", missing {missing}" if missing else "") + (f", extra {extra}" if extra else ""))
        bone_owner.update((bone, armature) for bone in character["bones"])
        if entry.get("static"):
            check_static_model(results, file, entry, armature, role)
            continue
        check_timing(results, file, kind, fps, entry["frames"], [armature], role)
        if entry.get("mesh"):
            check_floor(results, file, kind, entry.get("floor_frames", []), armature, role,
                        entry.get("floor_tolerance_m", DEFAULT_FLOOR_TOLERANCE_M))

    tolerance_m = entry.get("tolerance_m", DEFAULT_TOLERANCE_M)
    check_positions(results, file, kind, entry.get("checks", []), bone_owner, tolerance_m)
    if len(characters) > 1 and not entry.get("holds"):
        results.record(file, "hand holds listed", False, "a file of both dancers lists no hand-hold frame")
    check_holds(results, file, kind, entry.get("holds", []), bone_owner,
                entry.get("hold_distance_m", DEFAULT_HOLD_DISTANCE_M), tolerance_m)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("index", type=Path, help="index.json written next to the samples")
    parser.add_argument("--report", type=Path, help="write every check's result here as JSON")
    args = parser.parse_args()

    index = json.loads(args.index.read_text())
    print(f"Blender {bpy.app.version_string}, {len(index['entries'])} files from {args.index}", flush=True)
    results = Results()
    for entry in index["entries"]:
        check_entry(results, args.index.parent, entry, index["fps"])

    passed = len(results.checks) - results.failed
    print(f"{passed} passed, {results.failed} failed")
    if args.report:
        args.report.write_text(json.dumps({
            "blender": bpy.app.version_string, "index": str(args.index),
            "passed": passed, "failed": results.failed, "checks": results.checks,
        }, indent=1))
    return 1 if results.failed else 0


if __name__ == "__main__":
    sys.exit(main())
