"""Estimator parameters: the paper's gains and the choices the paper leaves open.

The paper's gains multiply raw load differences in kg, so a gain that suits a 50 kg user is twice
too weak for a 100 kg user. The defaults are therefore derived from the calibrated standing load:
``defaults_for(standing_kg)`` sets every COG gain to ``metres / c`` where ``c`` is the mean standing
load of one cell (about body mass / 8). The resulting COG values read in metres for any user.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from bridge.estimator.contact import ContactParams

Triple = tuple[float, float, float]

# A moderate lean on one foot (centre of pressure 1/4 of the way to the edge) gives a load
# difference of about one cell's standing load; these are the COG readings, in metres, per such
# difference.
COG_XZ_M_PER_CELL = 0.05
COG_Y_M_PER_CELL = 0.10
MA_WINDOW_FRAMES = 100      # eq. 7: moving average over the last 100 frames
THETA_MAX_DEG = 90.0        # eq. 16
DEFAULT_HEIGHT_M = 1.70
WAIST_HEIGHT_RATIO = 0.53   # hip joint height / body height (anthropometric mean)
HEAD_ROOT_RATIO = 0.87      # head-bone root (top of the neck) height / body height
STANCE_WIDTH_M = 0.20       # distance between the feet at rest
# one cell's standing load of a 70 kg user: what settings are checked against before anyone
# stood on the slippers (a recording's sidecar, the config at start-up)
NOMINAL_CELL_KG = 8.75


@dataclass(frozen=True, slots=True)
class EstimatorParams:
    """Gains and geometry of the paper's rig control. Gains of COGs are in metres per kg."""

    all_gain: Triple = (0.0, 0.0, 0.0)    # AllG, eqs 1-3
    foot_gain: Triple = (0.0, 0.0, 0.0)   # G, eqs 4-6 (both feet)
    waist_gain: Triple = (1.0, 1.0, 1.0)  # WG, eq 7 (dimensionless)
    foot_step_gain: Triple = (10.0, 1.0, 10.0)  # FG, eqs 8-11 (dimensionless)
    ma_window_frames: int = MA_WINDOW_FRAMES
    theta_max_deg: float = THETA_MAX_DEG
    waist_height_m: float = DEFAULT_HEIGHT_M * WAIST_HEIGHT_RATIO
    stance_width_m: float = STANCE_WIDTH_M
    max_foot_lift_m: float = 0.25
    contact: ContactParams = field(default_factory=ContactParams)

    def __post_init__(self) -> None:
        for name in ("all_gain", "foot_gain", "waist_gain", "foot_step_gain"):
            v = getattr(self, name)
            if len(v) != 3 or not all(math.isfinite(x) for x in v):
                raise ValueError(f"{name} must be three finite numbers")
        if self.ma_window_frames < 1:
            raise ValueError("ma_window_frames must be at least 1")
        if not 0 < self.theta_max_deg <= 180:
            raise ValueError("theta_max_deg must be in (0, 180]")

    @staticmethod
    def defaults_for(standing_kg: Sequence[float], height_m: float = DEFAULT_HEIGHT_M,
                     cog_xz_m_per_cell: float = COG_XZ_M_PER_CELL,
                     cog_y_m_per_cell: float = COG_Y_M_PER_CELL,
                     **overrides: Any) -> EstimatorParams:
        """Default parameters scaled to this user's calibrated standing loads (NL); the COG
        gains are given per one cell's standing load (the config's [estimator] keys)."""
        c = sum(standing_kg) / len(standing_kg)
        if not c > 0:
            raise ValueError("standing loads must be positive to derive gains")
        gxz, gy = cog_xz_m_per_cell / c, cog_y_m_per_cell / c
        base = EstimatorParams(
            all_gain=(gxz, gy, gxz),
            foot_gain=(gxz, gy, gxz),
            waist_height_m=height_m * WAIST_HEIGHT_RATIO,
        )
        return replace(base, **overrides) if overrides else base
