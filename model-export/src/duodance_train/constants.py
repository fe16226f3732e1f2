"""The audio–motion contract as named constants (docs/contracts.md). Nothing else hard-codes them."""

# Audio features (computed by the Rust `duodance features` CLI; repeated here for checks).
SAMPLE_RATE = 15_360  # Hz
HOP_LENGTH = 512  # samples
N_FFT = 2048  # samples
FPS = 30  # feature and motion frames per second (SAMPLE_RATE / HOP_LENGTH)
assert SAMPLE_RATE // HOP_LENGTH == FPS

FEATURE_DIMS = {"baseline": 35, "mel": 80, "rhythm": 8}

# Motion.
N_JOINTS = 22
JOINT_NAMES = [
    "pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee", "spine2",
    "left_ankle", "right_ankle", "spine3", "left_foot", "right_foot", "neck", "left_collar",
    "right_collar", "head", "left_shoulder", "right_shoulder", "left_elbow", "right_elbow",
    "left_wrist", "right_wrist",
]
PARENTS = [-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19]
CONTACT_JOINTS = [7, 10, 8, 11]  # left ankle, left foot, right ankle, right foot
# Body volumes for partner overlap, (joint, joint, radius m): pelvis–spine3 13 cm, spine3–head
# 10 cm, thighs 7.5 cm, shins 5.5 cm, upper arms 5 cm; forearms left out so holding hands is not
# passing through. The Rust measure (server/crates/motion/src/contact_metrics.rs `CAPSULES`) uses
# the same list; tests/test_model_training.py pins the two together.
BODY_CAPSULES = [(0, 9, 0.13), (9, 15, 0.10), (1, 4, 0.075), (2, 5, 0.075), (4, 7, 0.055), (5, 8, 0.055),
                 (16, 18, 0.05), (17, 19, 0.05)]
DIMS_PER_DANCER = 262  # 66 positions + 66 velocities + 126 rot6d + 4 contacts
PAIR_DIMS = 2 * DIMS_PER_DANCER  # lead | follow
POS = slice(0, 66)
VEL = slice(66, 132)
ROT = slice(132, 258)
CONTACT = slice(258, 262)

# Windows (5 s, EDGE-style stitching with 2.5 s overlap).
WINDOW_FRAMES = 150
OVERLAP_FRAMES = 75

CMU_ACKNOWLEDGMENT = (
    "The data used in this project was obtained from mocap.cs.cmu.edu. "
    "The database was created with funding from NSF EIA-0196217."
)


def feature_dims(feature_set: str) -> int:
    """Dims of a composed feature set such as ``mel+rhythm``."""
    return sum(FEATURE_DIMS[name] for name in feature_set.split("+"))


def frame_count(n_samples: int) -> int:
    """Frames of a clip of ``n_samples`` at SAMPLE_RATE (centred STFT frames)."""
    return 1 + n_samples // HOP_LENGTH
