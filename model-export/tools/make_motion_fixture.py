"""Writes the ground-truth motion fixture the Rust motion decoder is tested on.

    cd model-export && OMP_NUM_THREADS=1 .venv/bin/python tools/make_motion_fixture.py

From CMU salsa take 12 (the take with the real CMU skeletons), through the data pipeline's own
loader (`cmu_salsa.take_pair_motion`), into `tests/fixtures/motion/`:

- `take12_10s.npy`: the first 10 s, ``[300, 524]`` float32 pair frames (lead | follow, 30 fps);
- `skeleton.json`: both dancers' rest offsets of that take (docs/contracts.md §2);
- `take12_canonical_f150.npy`: frames 140…159 of the same motion canonicalised at frame 150 by
  `representation.canonicalize` (the Python reference of §3), ``[20, 524]`` float32;
- `take12_fk_encoded.npy`: the 10 s decoded (forward kinematics of the stored root, facing and
  6D rotations) and encoded again by `representation.encode`, ``[300, 524]`` float32: the Python
  reference the Rust 262-d encoder is pinned to, channel by channel (FK-consistent motion, so both
  encoders see the same positions and rotations).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "model-export" / "src"))

from duodance_train.cmu_salsa import take_pair_motion  # noqa: E402
from duodance_train.constants import FPS  # noqa: E402
from duodance_train.constants import DIMS_PER_DANCER  # noqa: E402
from duodance_train.representation import canonicalize, encode, heading, positions_of, rotations_of  # noqa: E402
from duodance_train.rotations import yaw_rotation  # noqa: E402
from duodance_train.skeleton import forward_kinematics, write_skeleton_json  # noqa: E402

TAKE = "12"
SECONDS = 10
CANONICAL_FRAME = 150
CANONICAL_SPAN = (140, 160)


def main() -> None:
    out = ROOT / "tests" / "fixtures" / "motion"
    out.mkdir(parents=True, exist_ok=True)
    pair, dancers = take_pair_motion(TAKE)
    clip = np.ascontiguousarray(pair[: SECONDS * FPS], dtype=np.float32)
    np.save(out / "take12_10s.npy", clip)
    write_skeleton_json(out / "skeleton.json", {role: d.offsets for role, d in dancers.items()})
    start, stop = CANONICAL_SPAN
    canonical = canonicalize(clip.astype(np.float64), CANONICAL_FRAME)[start:stop].astype(np.float32)
    np.save(out / "take12_canonical_f150.npy", canonical)
    reencoded = []
    for index, role in enumerate(("lead", "follow")):
        x = clip[:, index * DIMS_PER_DANCER:(index + 1) * DIMS_PER_DANCER].astype(np.float64)
        stored = positions_of(x)
        positions, bones = forward_kinematics(dancers[role].offsets, stored[:, 0], yaw_rotation(heading(stored)),
                                              rotations_of(x))
        reencoded.append(encode(positions, bones))
    np.save(out / "take12_fk_encoded.npy", np.concatenate(reencoded, axis=1))
    print(f"wrote {out}: {clip.shape} motion, skeleton, {canonical.shape} canonical reference, FK re-encoding")


if __name__ == "__main__":
    main()
