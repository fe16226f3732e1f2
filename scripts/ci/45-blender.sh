#!/usr/bin/env bash
# CI step: real Blender (4.5 LTS, the `bpy` wheel from PyPI) imports the export samples that
# 40-export.sh wrote to target/ci-artifacts/export/, as listed in its index.json, and
# tests/export/blender_import.py checks each file in a fresh empty scene:
#   1. the glTF importer takes every .gltf/.glb (both dancers or one, each rig, in place, with a
#      root bone, cleaned), each dancer's .vrma and .vrm (read by content, as they are named), the
#      BVH importer every .bvh (a zip passed off as BVH fails by name);
#   2. one armature per character, whose bone names are exactly the rig's (docs/rigs.md); for a
#      .vrma, which has no skin, one empty per VRM humanoid bone, named by it, and no armature;
#   3. the animation covers every frame at 30 fps (BVH: the scene's fps comes from the file);
#   4. the posed world positions of the check bones (wrists, ankles, head, ...) match the
#      expected joint positions within 2 mm, after Blender's Y-up to Z-up conversion;
#   5. the skinned body's lowest vertex, evaluated through the Armature modifier, is not below
#      the floor by more than 1 cm on the listed frames (those of the dance the contact clean-up
#      has been through);
#   6. hand holds, in every file of both dancers: on up to 8 frames where the JSON document has a
#      lead wrist within the hand-hold distance (15 cm) of a follow wrist, the posed wrists are
#      within it too, and within 2 mm of the JSON distance (a file without such frames fails,
#      and so does write_samples);
#   7. each .vrm mannequin is a static model (no animation) with the VRM humanoid bone names,
#      joint rest positions within 2 mm of the dancer's skeleton in the VRM T-pose, and its
#      skinned body's lowest vertex at rest on the floor within 1 cm.
# Artifacts: target/ci-artifacts/blender-report.json (every check's result).
# Idempotent: makes target/blender-venv with Debian's Python 3.11 (bpy 4.5 wheels are cp311 only)
# and installs tests/export/blender-requirements.txt only when the venv lacks that exact file.
set -euo pipefail
cd "$(dirname "$0")/../.."
REQUIREMENTS=tests/export/blender-requirements.txt
VENV=target/blender-venv
SAMPLES=target/ci-artifacts/export
REPORT=target/ci-artifacts/blender-report.json

if [ ! -x "$VENV/bin/python" ]; then
  timeout 120 /usr/bin/python3.11 -m venv "$VENV"
fi
# The copy of the requirements in the venv records what was installed; a changed pin reinstalls.
if ! cmp -s "$REQUIREMENTS" "$VENV/installed-requirements.txt"; then
  timeout 900 "$VENV/bin/pip" install --quiet --disable-pip-version-check -r "$REQUIREMENTS"
  cp "$REQUIREMENTS" "$VENV/installed-requirements.txt"
fi
# bpy links to the X11 and GL client libraries even without a display; the machine image has
# them, a bare Debian may not.
if ! timeout 60 "$VENV/bin/python" -c 'import bpy' 2>/dev/null; then
  timeout 300 apt-get update -qq
  DEBIAN_FRONTEND=noninteractive timeout 600 apt-get install -y -qq --no-install-recommends \
    libx11-6 libxi6 libxxf86vm1 libxfixes3 libxrender1 libxkbcommon0 libsm6 libgl1
fi

if [ ! -f "$SAMPLES/index.json" ]; then
  echo "FAIL $SAMPLES/index.json is missing: 40-export.sh's write_samples writes it" >&2
  exit 1
fi
timeout 600 "$VENV/bin/python" tests/export/blender_import.py "$SAMPLES/index.json" --report "$REPORT"
