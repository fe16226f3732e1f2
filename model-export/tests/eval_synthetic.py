"""Synthetic couples with known rhythm for the evaluation tests (shared by test_eval_*.py)."""

import numpy as np

from duodance_train.constants import FPS, N_JOINTS

# An approximate standing pose (metres, Y-up, facing +Z, left at +X), SMPL joint order.
STANDING_POSE = np.array([
    [0.00, 0.95, 0.00], [0.09, 0.88, 0.00], [-0.09, 0.88, 0.00], [0.00, 1.05, 0.00],
    [0.10, 0.50, 0.02], [-0.10, 0.50, 0.02], [0.00, 1.18, 0.00], [0.10, 0.08, -0.02],
    [-0.10, 0.08, -0.02], [0.00, 1.30, 0.00], [0.10, 0.02, 0.12], [-0.10, 0.02, 0.12],
    [0.00, 1.50, 0.00], [0.08, 1.42, 0.00], [-0.08, 1.42, 0.00], [0.00, 1.65, 0.02],
    [0.19, 1.42, 0.00], [-0.19, 1.42, 0.00], [0.28, 1.18, 0.00], [-0.28, 1.18, 0.00],
    [0.33, 0.95, 0.05], [-0.33, 0.95, 0.05],
])
assert STANDING_POSE.shape == (N_JOINTS, 3)

LEFT_LEG = [4, 7, 10]  # knee, ankle, foot move with the left step
RIGHT_LEG = [5, 8, 11]


def facing_pair(frames: int, distance: float = 0.7) -> np.ndarray:
    """A static couple: lead at the origin facing +Z, follow `distance` m ahead facing −Z.

    → [2, frames, 22, 3]."""
    lead = np.broadcast_to(STANDING_POSE, (frames, N_JOINTS, 3)).copy()
    follow = STANDING_POSE * np.array([-1.0, 1.0, -1.0]) + np.array([0.0, 0.0, distance])
    follow = np.broadcast_to(follow, (frames, N_JOINTS, 3)).copy()
    return np.stack([lead, follow])


def stepping_couple(bpm: float, frames: int = 150, step_m: float = 0.25,
                    swing_beats: float = 0.6, phase_frames: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """A couple whose feet alternate steps so that each step ends exactly on a beat.

    Beat b is at frame ``phase_frames + b·1800/bpm``; the left foot lands on even beats, the right
    on odd ones; each step slides the leg ``step_m`` metres (forward, then back on that foot's next
    step) along a raised-cosine path lasting ``swing_beats`` beats, so the foot is at rest exactly
    when its beat arrives. Returns (couple [2, frames, 22, 3], beat frames [B])."""
    period = 60.0 * FPS / bpm
    beats = np.arange(phase_frames, frames, period)
    couple = facing_pair(frames)
    t = np.arange(frames, dtype=np.float64)
    swing = swing_beats * period
    offsets = {"left": np.zeros(frames), "right": np.zeros(frames)}
    for index, beat in enumerate(beats):
        foot = "left" if index % 2 == 0 else "right"
        forward = (index // 2) % 2 == 0  # each foot alternates forward and back
        start, end = (0.0, step_m) if forward else (step_m, 0.0)
        progress = np.clip((t - (beat - swing)) / swing, 0.0, 1.0)
        path = start + (end - start) * 0.5 * (1.0 - np.cos(np.pi * progress))
        offsets[foot] = np.where(t > beat - swing, path, offsets[foot])
    for dancer, direction in ((0, 1.0), (1, -1.0)):
        couple[dancer][:, LEFT_LEG, 2] += direction * offsets["left"][:, None]
        couple[dancer][:, RIGHT_LEG, 2] += direction * offsets["right"][:, None]
    return couple, beats


def as_pair_motion(couple: np.ndarray) -> np.ndarray:
    """[2, T, 22, 3] positions → [T, 524] with positions and velocities filled (the parts the
    evaluation reads); rotations stay zero and contacts 0."""
    from duodance_train.constants import DIMS_PER_DANCER, PAIR_DIMS, POS, VEL

    frames = couple.shape[1]
    motion = np.zeros((frames, PAIR_DIMS))
    for dancer in range(2):
        base = dancer * DIMS_PER_DANCER
        velocity = np.diff(couple[dancer], axis=0, append=couple[dancer][-1:] * 2 - couple[dancer][-2:-1])
        motion[:, base + POS.start:base + POS.stop] = couple[dancer].reshape(frames, -1)
        motion[:, base + VEL.start:base + VEL.stop] = velocity.reshape(frames, -1)
    return motion
