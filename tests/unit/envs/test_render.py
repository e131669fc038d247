"""geoms_outside: which geoms a depth render may leave out without moving a point of the box."""

import numpy as np

from mp1bench.envs.render import geoms_outside, import_mujoco

XML = """
<mujoco>
  <worldbody>
    <camera name="cam" pos="{cam}" xyaxes="1 0 0 0 1 0"/>
    <geom name="floor" type="plane" size="0 0 1" pos="0 0 -2"/>
    <geom name="wall" type="plane" size="1 1 1" pos="0 0 -2" euler="90 0 0"/>
    <geom name="below" type="box" size="0.5 0.5 0.5" pos="0 0 -5"/>
    <geom name="above" type="sphere" size="0.5" pos="0 0 5"/>
    <geom name="straddle" type="box" size="0.5 0.5 0.5" pos="0 0 -1.2"/>
    <geom name="inside" type="capsule" size="0.1 0.3" pos="0.2 0 0"/>
    <geom name="tilted" type="box" size="0.2 0.2 1" pos="0 0 2.5" euler="0 90 0"/>
  </worldbody>
</mujoco>
"""


def outside(cam: str) -> set[str]:
    mujoco = import_mujoco()
    model = mujoco.MjModel.from_xml_string(XML.format(cam=cam))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    lo, hi = np.full(3, -1.0), np.full(3, 1.0)
    return {model.geom(int(g)).name for g in geoms_outside(model, data, 0, lo, hi)}


def test_camera_inside_the_box_drops_what_lies_wholly_beyond_a_face():
    # the floor counts by its height; the vertical plane and anything reaching into the box
    # stay; the tilted box (rotated, so its world extent is 1 in z: 1.5 to 3.5) goes
    assert outside("0 0 0") == {"floor", "below", "above", "tilted"}


def test_a_face_the_camera_is_beyond_drops_nothing_on_that_side():
    # the camera above the box: a geom above it may hide points in the box, one below not
    assert outside("0 0 3") == {"floor", "below"}
    assert outside("0 0 -3") == {"above", "tilted"}
