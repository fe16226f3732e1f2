"""BVH and ASF/AMC readers on tiny hand-written files whose FK is known by hand."""

import numpy as np
import pytest

from duodance_train.asfamc import AsfAmcError, read_amc, read_asf
from duodance_train.bvh import BvhError, parse_bvh

TWO_BONES = """HIERARCHY
ROOT hip
{
  OFFSET 0 1 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT knee
  {
    OFFSET 0 -0.5 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 -0.5 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.008333
0 0 0 0 0 0 0 0 0
1 0 0 0 90 0 90 0 0
"""


def test_bvh_fk_by_hand():
    bvh = parse_bvh(TWO_BONES)
    assert bvh.names == ["hip", "knee", "knee_end"] and bvh.parents == [-1, 0, 1]
    positions, _ = bvh.forward_kinematics()
    np.testing.assert_allclose(positions[0], [[0, 1, 0], [0, 0.5, 0], [0, 0, 0]], atol=1e-12)
    # Frame 1: root moved +1 in x and turned 90° about Y (no effect on the vertical thigh); the knee
    # bends 90° about Z, turning the shin (0, −0.5, 0) to (+0.5, 0, 0), which the root's yaw turns
    # to (0, 0, −0.5).
    np.testing.assert_allclose(positions[1], [[1, 1, 0], [1, 0.5, 0], [1, 0.5, -0.5]], atol=1e-12)
    np.testing.assert_allclose(bvh.rest_positions(), positions[0], atol=1e-12)


@pytest.mark.parametrize("broken, message", [
    ("HIERARCHY\nROOT a\n{\n  OFFSET 0 0\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n0\n", "OFFSET"),
    (TWO_BONES.replace("Frames: 2", "Frames: 3"), "header says 3"),
    (TWO_BONES.replace("1 0 0 0 90 0 90 0 0", "1 0 0 0 90 0 90 0"), "row 2 has 8 values"),
    (TWO_BONES.replace("1 0 0 0 90 0 90 0 0", "1 0 0 0 90 0 90 0 x"), "non-numeric"),
    (TWO_BONES.replace("CHANNELS 3 Zrotation", "CHANNELS 4 Zrotation"), "declares 4"),
    ("not a bvh", "HIERARCHY"),
    (TWO_BONES.split("MOTION")[0], "no MOTION"),
])
def test_malformed_bvh_is_a_typed_error(broken, message):
    with pytest.raises(BvhError, match=message):
        parse_bvh(broken)


ASF = """:version 1.10
:name test
:units
  mass 1.0
  length 0.45
  angle deg
:root
   order TX TY TZ RX RY RZ
   axis XYZ
   position 0 0 0
   orientation 0 0 0
:bonedata
  begin
     id 1
     name femur
     direction 0 -1 0
     length 10
     axis 0 0 0 XYZ
    dof rx
  end
  begin
     id 2
     name tibia
     direction 0 -1 0
     length 10
     axis 0 0 90 XYZ
    dof rx
  end
:hierarchy
  begin
    root femur
    femur tibia
  end
"""
AMC = """:FULLY-SPECIFIED
:DEGREES
1
root 0 20 0 0 0 0
femur 0
tibia 0
2
root 0 20 0 0 90 0
femur 90
tibia 90
"""


def test_asf_amc_fk_by_hand(tmp_path):
    (tmp_path / "t.asf").write_text(ASF)
    (tmp_path / "t.amc").write_text(AMC)
    skeleton = read_asf(tmp_path / "t.asf")
    positions = read_amc(tmp_path / "t.amc", skeleton) / skeleton.metres_per_unit  # back to units
    np.testing.assert_allclose(positions[0], [[0, 20, 0], [0, 10, 0], [0, 0, 0]], atol=1e-9)
    # Frame 2: femur rx +90° turns (0, −10, 0) to (0, 0, −10), the root's yaw of 90° turns that to
    # (−10, 0, 0). The tibia keeps its length whatever its axis does.
    femur_end = positions[1, 1]
    np.testing.assert_allclose(femur_end, [-10, 20, 0], atol=1e-9)
    assert np.linalg.norm(positions[1, 2] - femur_end) == pytest.approx(10, abs=1e-9)
    assert skeleton.metres_per_unit == pytest.approx(0.0254 / 0.45)


def test_amc_errors(tmp_path):
    (tmp_path / "t.asf").write_text(ASF)
    skeleton = read_asf(tmp_path / "t.asf")
    (tmp_path / "bad.amc").write_text(":DEGREES\n1\nroot 0 0 0 0 0 0\nfemur 1 2\ntibia 0\n")
    with pytest.raises(AsfAmcError, match="femur"):
        read_amc(tmp_path / "bad.amc", skeleton)
    (tmp_path / "empty.amc").write_text(":DEGREES\n")
    with pytest.raises(AsfAmcError, match="no frames"):
        read_amc(tmp_path / "empty.amc", skeleton)
    (tmp_path / "broken.asf").write_text(ASF.replace(":hierarchy", ":nothing"))
    with pytest.raises(AsfAmcError, match="hierarchy"):
        read_asf(tmp_path / "broken.asf")
