"""The InterHuman-format loader, on a small synthetic directory written in that format."""

from pathlib import Path

import numpy as np
import pytest

from duodance_train import representation as rep
from duodance_train.constants import DIMS_PER_DANCER, N_JOINTS, PAIR_DIMS
from duodance_train.interhuman import (
    MIN_COLUMNS, Z_UP_TO_Y_UP, InterHumanError, load_interhuman,
)
from duodance_train.rotations import euler_to_matrix
from duodance_train.skeleton import forward_kinematics, load_skeleton_offsets

SKELETON = Path(__file__).resolve().parents[1] / "data" / "skeleton.json"


def _person(frames: int, seed: int, shift: np.ndarray, scale: float) -> np.ndarray:
    """Y-up positions of a swaying figure built by our FK (bone lengths constant by construction)."""
    rng = np.random.default_rng(seed)
    offsets = load_skeleton_offsets(SKELETON)["lead"] * scale
    t = np.arange(frames) / 30
    amplitude = rng.uniform(5, 30, (N_JOINTS - 1, 3))
    phase = rng.uniform(0, 2 * np.pi, (N_JOINTS - 1, 3))
    angles = amplitude * np.sin(2 * np.pi * 0.7 * t[:, None, None] + phase)
    local = euler_to_matrix(angles, "ZXY")
    root = np.stack([0.3 * np.sin(t), np.full(frames, offsets[0, 1]), 0.2 * t], axis=1) + shift
    positions, _ = forward_kinematics(offsets, root, euler_to_matrix(np.zeros((frames, 3)), "ZXY"), local)
    return positions


def _write(root: Path, name: str, people: list[np.ndarray]) -> None:
    for person, positions in zip(("person1", "person2"), people):
        frames = len(positions)
        data = np.zeros((frames, MIN_COLUMNS), dtype=np.float32)
        data[:, :66] = (positions @ Z_UP_TO_Y_UP).reshape(frames, -1)  # back to Z-up (M is orthogonal)
        data[:, 186:] = np.random.default_rng(0).normal(size=(frames, 126))  # SMPL 6D: ignored
        (root / "motions_processed" / person).mkdir(parents=True, exist_ok=True)
        np.save(root / "motions_processed" / person / f"{name}.npy", data)
    (root / "annots").mkdir(exist_ok=True)
    (root / "annots" / f"{name}.txt").write_text("two people dance a salsa\nthey turn\n")


@pytest.fixture()
def interhuman_dir(tmp_path):
    a = _person(90, 1, np.array([0.0, 0.0, 0.0]), 1.0)
    b = _person(90, 2, np.array([0.2, 0.0, 0.8]), 0.93)
    _write(tmp_path, "1001", [a, b])
    _write(tmp_path, "1002", [a[:60], b[:60]])
    _write(tmp_path, "1003", [a[:10], b[:10]])  # ignored: too short for InterGen anyway
    (tmp_path / "train.txt").write_text("1001\n1002\n1003\n")
    (tmp_path / "test.txt").write_text("1003\n")
    (tmp_path / "ignore_list.txt").write_text("1003\n")
    return tmp_path, a, b


def test_clips_load_in_one_world_frame(interhuman_dir):
    root, a, b = interhuman_dir
    clips = load_interhuman(root, "train", skeleton=SKELETON)
    assert [c.name for c in clips] == ["1001", "1002"]
    clip = clips[0]
    assert clip.motion.shape == (90, PAIR_DIMS) and clip.motion.dtype == np.float32
    assert clip.texts == ["two people dance a salsa", "they turn"]
    floor = min(a[..., 1].min(), b[..., 1].min())
    lead, follow = rep.positions_of(clip.motion[:, :DIMS_PER_DANCER]), rep.positions_of(clip.motion[:, DIMS_PER_DANCER:])
    np.testing.assert_allclose(lead, a - [0, floor, 0], atol=1e-5)
    np.testing.assert_allclose(follow, b - [0, floor, 0], atol=1e-5)  # the offset between persons is kept
    assert min(lead[..., 1].min(), follow[..., 1].min()) == pytest.approx(0.0, abs=1e-6)


def test_rotations_from_position_ik_reproduce_the_positions(interhuman_dir):
    root, _, _ = interhuman_dir
    clip = load_interhuman(root, "train", skeleton=SKELETON)[0]
    for offset, role in ((0, "lead"), (DIMS_PER_DANCER, "follow")):
        x = clip.motion[:, offset:offset + DIMS_PER_DANCER]
        rebuilt = rep.fk_positions(x, clip.offsets[role])
        assert np.linalg.norm(rebuilt - rep.positions_of(x), axis=-1).max() < 1e-3


def test_bad_layouts_are_typed_errors(interhuman_dir):
    root, _, _ = interhuman_dir
    assert load_interhuman(root, "test", skeleton=SKELETON) == []  # its only clip is on the ignore list
    (root / "ignore_list.txt").write_text("")
    with pytest.raises(InterHumanError, match="fewer than 15"):
        load_interhuman(root, "test", skeleton=SKELETON)
    with pytest.raises(InterHumanError):
        load_interhuman(root, "val", skeleton=SKELETON)  # no val.txt
    with pytest.raises(InterHumanError):
        load_interhuman(root, "everything", skeleton=SKELETON)
    broken = root / "motions_processed" / "person2" / "1002.npy"
    np.save(broken, np.zeros((60, 100), dtype=np.float32))
    with pytest.raises(InterHumanError):
        load_interhuman(root, "train", skeleton=SKELETON)
