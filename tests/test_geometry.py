"""The internal frame's conventions: yaw positive turns right, composition and inverses."""

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from bridge.core.geometry import Pose, quat_normalize, quat_rotate, rotate_xz, wrap_deg, yaw_quat


def close(a, b, tol=1e-9):
    return all(abs(x - y) < tol for x, y in zip(a, b, strict=True))


def test_positive_yaw_turns_forward_to_the_right():
    # Seen from above with +z forward and +x right, a right (clockwise) turn of 90 deg
    # points the user along +x: Unity's Quaternion.Euler(0, 90, 0) * Vector3.forward.
    assert close(rotate_xz(90.0, 0.0, 1.0), (1.0, 0.0))
    assert close(quat_rotate(yaw_quat(90.0), (0.0, 0.0, 1.0)), (1.0, 0.0, 0.0))
    assert close(quat_rotate(yaw_quat(-90.0), (0.0, 0.0, 1.0)), (-1.0, 0.0, 0.0))


def test_yaw_of_pose_reads_back():
    for yaw in (-170.0, -45.0, 0.0, 30.0, 179.0):
        assert Pose.from_yaw(0, 0, 0, yaw).yaw_deg == pytest.approx(yaw)


finite = st.floats(-10, 10, allow_nan=False)


@given(finite, finite, finite, st.floats(-180, 180), finite, finite, finite, st.floats(-180, 180))
def test_compose_then_inverse_is_identity(x, y, z, yaw, a, b, c, yaw2):
    p = Pose.from_yaw(x, y, z, yaw)
    q = Pose.from_yaw(a, b, c, yaw2)
    back = p.inverse().compose(p.compose(q))
    assert close(back.position, q.position, 1e-6)
    assert abs(wrap_deg(back.yaw_deg - q.yaw_deg)) < 1e-6


def test_compose_moves_child_into_parent_frame():
    parent = Pose.from_yaw(1.0, 0.0, 2.0, 90.0)
    child = Pose((0.0, 1.5, 1.0))  # one metre in front of the parent, 1.5 m up
    out = parent.compose(child)
    assert close(out.position, (2.0, 1.5, 2.0))
    assert out.yaw_deg == pytest.approx(90.0)


def test_zero_quaternion_is_rejected():
    with pytest.raises(ValueError, match="zero"):
        quat_normalize((0.0, 0.0, 0.0, 0.0))
    assert not Pose((0.0, math.nan, 0.0)).is_finite()
