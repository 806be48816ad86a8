"""OpenVR's right-handed frame (+y up, -z forward) to the internal Unity frame, with known
matrices, round trips and handedness."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from bridge.core.geometry import Pose, quat_rotate, quat_to_matrix, quat_to_unity_euler
from bridge.protocols.openvr_frame import openvr_to_unity, unity_to_openvr


def m34(rot: np.ndarray, t=(0.0, 0.0, 0.0)) -> list[list[float]]:
    return [[*rot[i], t[i]] for i in range(3)]


def about(axis: str, deg: float) -> np.ndarray:
    """A right-handed rotation matrix, as OpenVR would report it."""
    return Rotation.from_euler(axis, deg, degrees=True).as_matrix()


def test_identity_and_position():
    p = openvr_to_unity(m34(np.eye(3), (0.3, 1.6, -0.5)))
    # OpenVR's -z is forward: half a metre in front of the origin is +z in Unity
    assert p.position == pytest.approx((0.3, 1.6, 0.5))
    assert p.rotation == pytest.approx((0, 0, 0, 1))


def test_a_90_degree_yaw():
    # right-handed +90 deg about +y turns OpenVR's forward (-z) towards -x: the user turned left
    p = openvr_to_unity(m34(about("y", 90)))
    assert quat_to_unity_euler(p.rotation) == pytest.approx((0.0, -90.0, 0.0), abs=1e-9)
    assert quat_rotate(p.rotation, (0, 0, 1)) == pytest.approx((-1, 0, 0), abs=1e-9)


def test_a_pitched_head():
    # right-handed -30 deg about +x tips OpenVR's forward (-z) down: looking at the floor
    p = openvr_to_unity(m34(about("x", -30)))
    x, y, z = quat_to_unity_euler(p.rotation)
    assert (x, y, z) == pytest.approx((30.0, 0.0, 0.0), abs=1e-9)   # Unity: +x pitches down
    assert quat_rotate(p.rotation, (0, 0, 1))[1] < -0.45


def test_a_roll():
    # right-handed -20 deg about +z tilts the head's up towards +x: the right ear goes down
    p = openvr_to_unity(m34(about("z", -20)))
    assert quat_to_unity_euler(p.rotation) == pytest.approx((0.0, 0.0, -20.0), abs=1e-9)
    assert quat_rotate(p.rotation, (0, 1, 0))[0] > 0.3


def test_round_trips_and_handedness():
    rots = Rotation.random(500, random_state=11)
    rng = np.random.default_rng(2)
    for r in rots:
        t = rng.uniform(-2, 2, 3)
        m = m34(r.as_matrix(), t)
        p = openvr_to_unity(m)
        back = unity_to_openvr(p)
        assert np.allclose(back, m, atol=1e-9)
        ru = np.array(quat_to_matrix(p.rotation))
        assert np.linalg.det(ru) == pytest.approx(1.0)          # still a proper rotation
        # every point of the device maps the same way as its position: mirror z
        local = rng.uniform(-1, 1, 3)
        ovr_point = r.as_matrix() @ local + t
        unity_point = np.array(p.compose(Pose(tuple(local * [1, 1, -1]))).position)
        assert np.allclose(unity_point, ovr_point * [1, 1, -1], atol=1e-9)


def test_turning_right_is_right_in_both():
    # a user turning right (clockwise seen from above) in OpenVR: forward -z moves towards +x
    r = about("y", -40)
    fwd = r @ np.array([0, 0, -1])
    assert fwd[0] > 0
    yaw = quat_to_unity_euler(openvr_to_unity(m34(r)).rotation)[1]
    assert yaw == pytest.approx(40.0) and math.copysign(1, yaw) == 1
