"""The head and hand rig composition (paper 3.2, 3.3); what the estimator produces each frame
is ``core.frames.RigFrame``."""

from __future__ import annotations

from bridge.core.geometry import Pose


def compose_rig(transform: Pose, measured: Pose | None,
                anchor: Pose | None = None) -> Pose | None:
    """Head or hand rig (paper 3.2, 3.3): the waist rig's transform composed with a measured pose.

    ``transform`` carries the waist rig from its rest pose to where it is now
    (``waist * waist_rest^-1``). ``measured`` is in the room frame; ``anchor`` is where the
    slippers' origin stands in the room (identity until the user recentres). The measured pose is
    expressed relative to the anchor, carried along, and put back into room axes:
    ``anchor * transform * anchor^-1 * P``. A missing or non-finite measured pose gives ``None``
    so a sink can fall back.
    """
    if measured is None or not measured.is_finite():
        return None
    if anchor is None:
        return transform.compose(measured)
    return anchor.compose(transform).compose(anchor.inverse()).compose(measured)
