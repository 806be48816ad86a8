"""OpenVR's frame -> the internal (Unity) frame, in one function (docs/frames.md).

OpenVR is right-handed with +x right, +y up and **-z forward** (the user looks down -z); Unity,
and so slipper-bridge, is left-handed with +z forward. Mirroring the z axis maps one onto the
other: S = diag(1, 1, -1). A position p becomes S p (z negated); a rotation R becomes S R S,
which is again a proper rotation (the two reflections cancel), so handedness is preserved:
a yaw that turns the user to the right in the room is a right turn in both frames.
"""

from __future__ import annotations

from collections.abc import Sequence

from bridge.core.geometry import Pose, quat_from_matrix, quat_to_matrix

ROTATION_TOLERANCE = 0.05


def openvr_to_unity(m34: Sequence[Sequence[float]]) -> Pose:
    """A pose from OpenVR's 3x4 ``mDeviceToAbsoluteTracking`` rows [R | t]."""
    r = [[float(m34[i][j]) for j in range(3)] for i in range(3)]
    t = (float(m34[0][3]), float(m34[1][3]), float(m34[2][3]))
    # S R S: negate the entries that mix z with x or y (row 2 and column 2, not [2][2])
    ru = ((r[0][0], r[0][1], -r[0][2]),
          (r[1][0], r[1][1], -r[1][2]),
          (-r[2][0], -r[2][1], r[2][2]))
    det = (ru[0][0] * (ru[1][1] * ru[2][2] - ru[1][2] * ru[2][1])
           - ru[0][1] * (ru[1][0] * ru[2][2] - ru[1][2] * ru[2][0])
           + ru[0][2] * (ru[1][0] * ru[2][1] - ru[1][1] * ru[2][0]))
    if not abs(det - 1.0) < ROTATION_TOLERANCE:     # NaN fails too
        # a driver that lost tracking can hand out zeros (or garbage) and still say "valid"
        raise ValueError(f"not a rotation matrix (determinant {det:.3g})")
    return Pose((t[0], t[1], -t[2]), quat_from_matrix(ru))


def unity_to_openvr(pose: Pose) -> list[list[float]]:
    """The inverse: a 3x4 OpenVR matrix for a pose in the internal frame (for tests and the
    driver shim)."""
    ru = quat_to_matrix(pose.rotation)
    r = ((ru[0][0], ru[0][1], -ru[0][2]),
         (ru[1][0], ru[1][1], -ru[1][2]),
         (-ru[2][0], -ru[2][1], ru[2][2]))
    x, y, z = pose.position
    return [[r[0][0], r[0][1], r[0][2], x],
            [r[1][0], r[1][1], r[1][2], y],
            [r[2][0], r[2][1], r[2][2], -z]]
