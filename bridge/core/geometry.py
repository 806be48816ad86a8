"""Plain pose maths in the internal frame (see docs/frames.md).

Internal frame: Unity's. x right, y up, z forward, metres, left-handed. Yaw is a rotation about +y
in degrees, positive = turning right (clockwise seen from above). Quaternions are (x, y, z, w).

With these conventions the ordinary quaternion formulas apply unchanged: a yaw of +90 deg maps
forward (0, 0, 1) to right (1, 0, 0), which is exactly Unity's ``Quaternion.Euler(0, 90, 0)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]

IDENTITY_QUAT: Quat = (0.0, 0.0, 0.0, 1.0)


def rotate_xz(yaw_deg: float, x: float, z: float) -> tuple[float, float]:
    """Rotate a ground-plane vector by ``yaw_deg`` (positive turns +z towards +x)."""
    a = math.radians(yaw_deg)
    c, s = math.cos(a), math.sin(a)
    return (x * c + z * s, -x * s + z * c)


def yaw_quat(yaw_deg: float) -> Quat:
    """Quaternion of a pure yaw (rotation about +y)."""
    h = math.radians(yaw_deg) / 2.0
    return (0.0, math.sin(h), 0.0, math.cos(h))


def quat_mul(a: Quat, b: Quat) -> Quat:
    """Hamilton product a*b: apply b first, then a."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def quat_conj(q: Quat) -> Quat:
    return (-q[0], -q[1], -q[2], q[3])


def quat_normalize(q: Quat) -> Quat:
    n = math.sqrt(q[0] ** 2 + q[1] ** 2 + q[2] ** 2 + q[3] ** 2)
    if not math.isfinite(n) or n < 1e-12:
        raise ValueError("quaternion has zero or non-finite length")
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


def quat_rotate(q: Quat, v: Vec3) -> Vec3:
    """Rotate vector v by unit quaternion q."""
    x, y, z, w = q
    # t = 2 * cross(q.xyz, v); v' = v + w t + cross(q.xyz, t)
    tx = 2.0 * (y * v[2] - z * v[1])
    ty = 2.0 * (z * v[0] - x * v[2])
    tz = 2.0 * (x * v[1] - y * v[0])
    return (
        v[0] + w * tx + (y * tz - z * ty),
        v[1] + w * ty + (z * tx - x * tz),
        v[2] + w * tz + (x * ty - y * tx),
    )


def quat_yaw_deg(q: Quat) -> float:
    """Heading of q: the yaw of its rotated forward axis projected on the ground."""
    fx, _, fz = quat_rotate(q, (0.0, 0.0, 1.0))
    return math.degrees(math.atan2(fx, fz))


def wrap_deg(a: float) -> float:
    """Wrap an angle to [-180, 180)."""
    return (a + 180.0) % 360.0 - 180.0


@dataclass(frozen=True, slots=True)
class Pose:
    """A rigid pose: ``position`` in metres and ``rotation`` as a unit quaternion (x, y, z, w)."""

    position: Vec3 = (0.0, 0.0, 0.0)
    rotation: Quat = IDENTITY_QUAT

    @staticmethod
    def from_yaw(x: float, y: float, z: float, yaw_deg: float) -> Pose:
        h = math.radians(yaw_deg) / 2.0     # yaw_quat(yaw_deg), written out
        return Pose((x, y, z), (0.0, math.sin(h), 0.0, math.cos(h)))

    @property
    def yaw_deg(self) -> float:
        return quat_yaw_deg(self.rotation)

    def compose(self, other: Pose) -> Pose:
        """``self * other``: ``other`` given in this pose's frame, returned in the parent frame.

        ``quat_rotate(self.rotation, other.position)`` and ``quat_mul(self.rotation,
        other.rotation)`` written out, operation for operation (the estimator composes four
        poses a frame, and the calls cost more than the arithmetic)."""
        x, y, z, w = self.rotation
        vx, vy, vz = other.position
        bx, by, bz, bw = other.rotation
        px, py, pz = self.position
        tx = 2.0 * (y * vz - z * vy)
        ty = 2.0 * (z * vx - x * vz)
        tz = 2.0 * (x * vy - y * vx)
        return Pose(
            (px + (vx + w * tx + (y * tz - z * ty)),
             py + (vy + w * ty + (z * tx - x * tz)),
             pz + (vz + w * tz + (x * ty - y * tx))),
            (w * bx + x * bw + y * bz - z * by,
             w * by - x * bz + y * bw + z * bx,
             w * bz + x * by - y * bx + z * bw,
             w * bw - x * bx - y * by - z * bz),
        )

    def inverse(self) -> Pose:
        qi = quat_conj(self.rotation)
        p = quat_rotate(qi, self.position)
        return Pose((-p[0], -p[1], -p[2]), qi)

    def is_finite(self) -> bool:
        x, y, z = self.position
        qx, qy, qz, qw = self.rotation
        isf = math.isfinite
        return (isf(x) and isf(y) and isf(z) and isf(qx) and isf(qy) and isf(qz)
                and isf(qw))


MAX_POSE_M = 1e4        # a tracked device this far from the origin is not a pose
MIN_ROTATION_NORM2 = 1e-12  # a rotation shorter than this (squared length) has no direction


def within(p: Pose, max_abs_m: float, min_quat_norm2: float) -> bool:
    """Every coordinate under ``max_abs_m`` and a rotation with a direction: finite, squared
    length above ``min_quat_norm2``. Every comparison with a NaN is False, and an infinite
    value fails its bound."""
    x, y, z = p.position
    qx, qy, qz, qw = p.rotation
    n2 = qx * qx + qy * qy + qz * qz + qw * qw
    return (abs(x) < max_abs_m and abs(y) < max_abs_m and abs(z) < max_abs_m
            and min_quat_norm2 < n2 < math.inf)


def checked_pose(p: Pose) -> Pose | None:
    """``p`` with a unit rotation, or None when it is no pose at all: a non-finite or absurd
    position, a rotation of zero or non-finite length. Cheap when ``p`` is fine."""
    if not within(p, MAX_POSE_M, MIN_ROTATION_NORM2):
        return None
    qx, qy, qz, qw = p.rotation
    n2 = qx * qx + qy * qy + qz * qz + qw * qw
    if abs(n2 - 1.0) < 1e-9:
        return p
    n = math.sqrt(n2)
    return Pose(p.position, (qx / n, qy / n, qz / n, qw / n))


def quat_to_matrix(q: Quat) -> tuple[tuple[float, float, float], ...]:
    """Rotation matrix (rows) of a unit quaternion."""
    x, y, z, w = q
    return (
        (1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
        (2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
        (2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)),
    )


def quat_to_unity_euler(q: Quat) -> Vec3:
    """Unity Euler angles (x, y, z) in degrees, the convention VRChat's OSC trackers read.

    Unity applies an Euler rotation z first, then x, then y: R = Ry(y) * Rx(x) * Rz(z). From
    that product: R[1][2] = -sin x, R[0][2] / R[2][2] = tan y, R[1][0] / R[1][1] = tan z. At
    x = +-90 deg (gimbal lock) z is set to 0 and y takes the whole remaining yaw.
    """
    # quat_to_matrix(quat_normalize(q)) written out for the five entries it reads, to the
    # last bit: VRChat's sink turns three rotations a tick into Euler angles, and the calls and
    # the nine-entry matrix cost more than the arithmetic (0.8 us a call, 1.8 before)
    x, y, z, w = q
    n = math.sqrt(x ** 2 + y ** 2 + z ** 2 + w ** 2)
    if not math.isfinite(n) or n < 1e-12:
        raise ValueError("quaternion has zero or non-finite length")
    x, y, z, w = x / n, y / n, z / n, w / n
    sx = -2.0 * (y * z - x * w)                       # -R[1][2]
    deg = math.degrees
    if sx >= 1.0 - 1e-9 or sx <= -1.0 + 1e-9:
        # -R[2][0], R[0][0]
        return (math.copysign(90.0, sx),
                deg(math.atan2(-2.0 * (x * z - y * w), 1.0 - 2.0 * (y * y + z * z))), 0.0)
    return (deg(math.asin(sx)),
            deg(math.atan2(2.0 * (x * z + y * w), 1.0 - 2.0 * (x * x + y * y))),   # R02, R22
            deg(math.atan2(2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z))))   # R10, R11


def unity_euler_to_quat(x_deg: float, y_deg: float, z_deg: float) -> Quat:
    """Inverse of ``quat_to_unity_euler``: q = qy * qx * qz."""
    hx, hy, hz = (math.radians(a) / 2.0 for a in (x_deg, y_deg, z_deg))
    qx = (math.sin(hx), 0.0, 0.0, math.cos(hx))
    qy = (0.0, math.sin(hy), 0.0, math.cos(hy))
    qz = (0.0, 0.0, math.sin(hz), math.cos(hz))
    return quat_mul(qy, quat_mul(qx, qz))


def quat_from_matrix(m: Sequence[Sequence[float]]) -> Quat:
    """Unit quaternion (x, y, z, w) of a 3x3 rotation matrix (rows), by Shepperd's method."""
    m00, m01, m02 = m[0][0], m[0][1], m[0][2]
    m10, m11, m12 = m[1][0], m[1][1], m[1][2]
    m20, m21, m22 = m[2][0], m[2][1], m[2][2]
    tr = m00 + m11 + m22
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        q = ((m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s, 0.25 * s)
    elif m00 > m11 and m00 > m22:
        s = math.sqrt(1.0 + m00 - m11 - m22) * 2
        q = (0.25 * s, (m01 + m10) / s, (m02 + m20) / s, (m21 - m12) / s)
    elif m11 > m22:
        s = math.sqrt(1.0 + m11 - m00 - m22) * 2
        q = ((m01 + m10) / s, 0.25 * s, (m12 + m21) / s, (m02 - m20) / s)
    else:
        s = math.sqrt(1.0 + m22 - m00 - m11) * 2
        q = ((m02 + m20) / s, (m12 + m21) / s, 0.25 * s, (m10 - m01) / s)
    return quat_normalize(q)
