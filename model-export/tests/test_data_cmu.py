"""The CMU loaders reproduce the README's measured facts (../shared/data/cmu-salsa/README.md)."""

from pathlib import Path

import numpy as np
import pytest

from duodance_train import cmu_salsa
from duodance_train.asfamc import read_amc, read_asf
from duodance_train.cmu_salsa import TAKES, find_glitch_segments, load_dancer, take_pair_motion
from duodance_train.kinematic_beats import beat_grid

DATA = cmu_salsa.DEFAULT_DATA_DIR
pytestmark = pytest.mark.skipif(not DATA.exists(), reason="../shared/data/cmu-salsa not present")


@pytest.fixture(scope="module")
def all_takes():
    return {take: take_pair_motion(take, DATA) for take in TAKES}


def test_scales_match_the_readme():
    assert cmu_salsa.METRES_PER_UNIT["lead"] == pytest.approx(1.274, abs=1e-3)
    assert cmu_salsa.METRES_PER_UNIT["follow"] == pytest.approx(1.192, abs=1e-3)


def test_frame_counts_are_30fps_halves_of_the_readme_table(all_takes):
    readme_frames_60fps = {"01": 2242, "04": 1871, "10": 1197, "12": 1690, "15": 2140}
    for take, frames in readme_frames_60fps.items():
        pair, _ = all_takes[take]
        assert pair.shape == ((frames - cmu_salsa.DROP_FRAMES + 1) // 2, 524)


def test_median_root_distance_per_take_is_a_couple(all_takes):
    for take, (pair, dancers) in all_takes.items():
        lead, follow = dancers["lead"].positions[:, 0], dancers["follow"].positions[:, 0]
        distance = np.linalg.norm((lead - follow)[:, [0, 2]], axis=1)
        assert 0.61 <= np.median(distance) <= 0.85, take
        assert 0.77 <= np.mean((distance > 0.3) & (distance < 1.5)) <= 0.96, take


def test_bone_lengths_are_constant_within_1cm(all_takes):
    from duodance_train.constants import PARENTS

    parents = np.array(PARENTS[1:])
    for take, (_, dancers) in all_takes.items():
        for role, dancer in dancers.items():
            bones = np.linalg.norm(dancer.positions[:, 1:] - dancer.positions[:, parents], axis=-1)
            spread = bones.max(axis=0) - bones.min(axis=0)
            assert spread.max() < 0.01, (take, role, spread.max())
            rest = np.linalg.norm(dancer.offsets[1:], axis=-1)
            assert np.abs(bones - rest).max() < 0.01, (take, role)


def test_glitch_bursts_are_the_readme_ones(all_takes):
    # README ranges are file frame indices; ours start after the 3 dropped frames.
    readme = {"04": (265, 350), "09": (382, 395), "10": (306, 365), "11": (214, 218), "13": (620, 634),
              "15": (731, 1872)}
    for take, (_, dancers) in all_takes.items():
        assert dancers["follow"].repaired_60fps == [], take
        repaired = dancers["lead"].repaired_60fps
        if take not in readme:
            assert repaired == [], take
            continue
        first, last = readme[take]
        assert repaired, take
        for start, stop in repaired:
            assert first - cmu_salsa.DROP_FRAMES <= start and stop <= last - cmu_salsa.DROP_FRAMES + 1, take


def test_repair_removes_the_foot_jumps():
    lead = load_dancer(DATA, "lead", "10")
    positions, _ = lead.bvh.forward_kinematics(lead.values)
    feet = positions[:, [lead.bvh.index(n) for n in cmu_salsa.GLITCH_JOINTS]] * lead.metres_per_unit
    assert find_glitch_segments(feet) == []


def test_hands_are_held_in_take_12_on_the_amc_skeletons():
    closest = cmu_salsa.amc_closest_hands(DATA)
    assert np.mean(closest < cmu_salsa.HAND_HOLD_M) >= 0.5
    assert np.median(closest) == pytest.approx(0.14, abs=0.01)  # README: median 0.14 m
    shifted = cmu_salsa.amc_closest_hands(DATA, follow_shift_frames=2 * cmu_salsa.CAPTURE_FPS)
    assert np.mean(shifted < cmu_salsa.HAND_HOLD_M) < 0.15  # 2 s apart: no longer holding hands


def test_amc_motion_is_60fps():
    asf = read_asf(DATA / "asfamc" / "60.asf")
    lead = read_amc(DATA / "asfamc" / "60_12.amc", asf)
    ankle_speed = np.linalg.norm(np.diff(lead[:, asf.index("lfoot")], axis=0), axis=1) * cmu_salsa.CAPTURE_FPS
    assert 3.0 < np.percentile(ankle_speed, 99) < 4.2  # README: p99 3.1–4.1 m/s at 60 fps


def test_missing_take_is_a_typed_error(tmp_path: Path):
    with pytest.raises(cmu_salsa.CmuSalsaError):
        cmu_salsa.load_take("08", DATA)
    with pytest.raises(ValueError):
        cmu_salsa.load_take("01", tmp_path)


# Kinematic tempo per take measured by the prototype (../shared/notes/tempo-prototype.md).
PROTOTYPE_BPM = {"01": (163, 163), "02": (168, 172), "03": (164, 164), "04": (164, 164), "05": (164, 164),
                 "06": (164, 164), "07": (176, 178), "09": (188, 188), "10": (180, 182), "11": (181, 185),
                 "13": (164, 164), "14": (167, 170), "15": (164, 164)}


def test_take_tempos_match_the_prototype_and_show_a_pause(all_takes):
    # Take 12 is left out: its dancers disagree by 10% (lead 184.5, follow 167 bpm), see the card.
    for take, (low, high) in PROTOTYPE_BPM.items():
        dancers = all_takes[take][1]
        grid = beat_grid(dancers["lead"].positions, dancers["follow"].positions)
        assert 0.985 * low <= grid.tempo_bpm <= 1.015 * high, take
        assert grid.pause_contrast < 1.0, take  # weak (0.63–0.94) but present in every take
        intervals = np.diff(grid.beat_frames)
        assert np.all((intervals >= 8) & (intervals <= 13)), take
