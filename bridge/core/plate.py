"""A balance board is one plate on four load cells: what its cells read under two feet
(``Plate.from_feet``, the simulated user) and what the feet did, read back from its cells
(``Plate.to_feet``, the foot model the estimator reads; core/layout.py).

Two feet on a board are not four cells under two feet. The cells are the plate's only
supports, so force and moment balance fix three numbers whatever the plate is made of: the
total load F and the centre of pressure (x right, z forward, in units of the cells' half
spans, so a cell sits at x, z = +-1). A fourth, the warp w = (TL - TR - BL + BR) / F, is the
share of how the load is spread beyond its centre that the plate passes on: a rigid plate on
four equal cells passes none (its loads are planar in x and z), a soft one passes all of it
(each foot's load on the cells of its own half). A real board is somewhere between, and which
share it passes (``warp``) is a property of its shell that no document gives; the simulation
takes a share and the estimator is written to work at any.

What follows for the feet:

- **Which foot carries what**, from x: the feet stand at x = +-``stance`` (where the feet are,
  as a share of the cells' half span), so a foot's share is 1/2 + x / (2 stance), clamped.
  On a rigid board a lifted foot's cells still carry a quarter of the weight (the standing
  foot is nearer the middle than the cells are); read as cells under feet, that foot would
  never leave the ground. Past the clamp, the rest of x is the loaded foot's own sideways
  balance.
- **Each foot's fore-aft balance.** In single support the centre of pressure is the
  loaded foot's, exactly, on any board. With both feet down the moment z F is shared by the
  feet's shares, and the warp, where the plate passes some, says how it differs between them
  (taken in full in an even stance, fading to nothing towards single support, where it is
  the foot's own roll-over).

The constants are the geometry: the Wii Balance Board's cells are 433 mm apart side to side
and 238 mm front to back (Bartlett, Ting and Bingham, "Accuracy of force and center of
pressure measures of the Wii Balance Board", Gait & Posture 2014); the foot model's cells are
the slippers' (docs/hardware.md): the toe pair 150 mm ahead of the heel pair, each pair 60 mm
wide. A user standing hip-wide has the feet's centres some 24 cm apart, ``stance`` 0.55;
the estimator reads with 0.40 (``READ_STANCE``, feet 17 cm apart), so that any stance as wide
or wider lifts a foot cleanly (a wider one only reads a step's share as full sooner): read
with the user's own 0.45, a walk straight turned 10 deg/min and stepping in place crept
0.5 m in 20 s, the lifted foot's cells still carrying a share at the clamp's edge.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

HALF_SPAN_X_M = 0.433 / 2.0     # the board's cells, side to side
HALF_SPAN_Z_M = 0.238 / 2.0     # ... and front to back
FOOT_HALF_WIDTH_M = 0.060 / 2.0     # the foot model's cells (the slippers')
FOOT_HALF_LENGTH_M = 0.150 / 2.0
K_X = FOOT_HALF_WIDTH_M / HALF_SPAN_X_M     # a foot's side unit in the board's x
K_Z = FOOT_HALF_LENGTH_M / HALF_SPAN_Z_M    # a foot's fore-aft unit in the board's z

USER_STANCE = 0.55      # the feet's centres 24 cm apart, on the cells' 43.3 cm
SIM_WARP = 0.5          # the simulated board's (no document gives a real one's)
READ_STANCE = 0.40      # what the estimator assumes (see the docstring)


# (x, z) of each cell, in the order TL, TR, BL, BR
CORNERS = ((-1.0, 1.0), (1.0, 1.0), (-1.0, -1.0), (1.0, -1.0))


def _three_supports(lifted: int, f: float, x: float, z: float
                    ) -> tuple[float, float, float, float]:
    """The cells' loads when corner ``lifted`` would carry less than nothing: a load cell
    cannot pull, so the plate rests on the other three, whose loads the total and the centre
    of pressure then fix (a centre of pressure beyond that triangle leaves a second corner at
    nothing)."""
    others = [k for k in range(4) if k != lifted]
    # the three supports' loads a, b, c: a + b + c = f, sum(load * x_k) = f x, ... z
    (x1, z1), (x2, z2), (x3, z3) = (CORNERS[k] for k in others)
    det = x1 * (z2 - z3) - x2 * (z1 - z3) + x3 * (z1 - z2)
    fx, fz = f * x, f * z
    a = (f * (x2 * z3 - x3 * z2) - fx * (z3 - z2) + fz * (x3 - x2)) / det
    b = (f * (x3 * z1 - x1 * z3) - fx * (z1 - z3) + fz * (x1 - x3)) / det
    c = f - a - b
    out = [0.0, 0.0, 0.0, 0.0]
    for k, load in zip(others, (a, b, c), strict=True):
        out[k] = load if load > 0.0 else 0.0
    return (out[0], out[1], out[2], out[3])


def feet_x(stance: float, f_r: float, f_l: float, side: float) -> float:
    """The board's sideways centre of pressure x read back from the foot model
    (``Plate.to_feet`` keeps it): the feet's loads ``f_r`` and ``f_l`` at +-``stance``, plus
    their own side balance ``side`` (right edges minus left, kg, summed over both feet). 0
    with nothing on the board."""
    f = f_r + f_l
    if f <= 1e-6:
        return 0.0
    return (stance * (f_r - f_l) + K_X * side) / f


@dataclass(frozen=True, slots=True)
class Plate:
    """A board's plate: where the feet stand on it (``stance``, a share of the cells' half
    span) and the share of the warp it passes (``warp``, 0 rigid .. 1 soft)."""

    stance: float = READ_STANCE
    warp: float = 1.0

    def __post_init__(self) -> None:
        if not (0.2 <= self.stance <= 1.0 and 0.0 <= self.warp <= 1.0):
            raise ValueError("a plate's stance is 0.2-1 of the cells' half span and its "
                             "warp 0-1")

    def from_feet(self, model: Sequence[float]) -> tuple[float, float, float, float]:
        """(TL, TR, BL, BR) under feet whose foot-model loads are ``model`` (the right foot's
        toe-right, heel-right, heel-left, toe-left, then the left's)."""
        rtr, rhr, rhl, rtl, ltr, lhr, lhl, ltl = model
        f_r = rtr + rhr + rhl + rtl
        f_l = ltr + lhr + lhl + ltl
        f = f_r + f_l
        if f <= 1e-9:
            q = f / 4.0
            return (q, q, q, q)
        m_r = rtr + rtl - rhr - rhl          # toes minus heel
        m_l = ltr + ltl - lhr - lhl
        s = (rtr + rhr - rhl - rtl) + (ltr + lhr - lhl - ltl)   # right edges minus left
        x = (self.stance * (f_r - f_l) + K_X * s) / f
        z = K_Z * (m_r + m_l) / f
        w = self.warp * K_Z * (m_l - m_r) / f
        q = f / 4.0
        cells = (q * (1.0 - x + z + w), q * (1.0 + x + z - w),
                 q * (1.0 - x - z - w), q * (1.0 + x - z + w))
        low = min(range(4), key=cells.__getitem__)
        if cells[low] >= 0.0:
            return cells
        return _three_supports(low, f, x, z)

    def to_feet(self, loads: Sequence[float]) -> tuple[float, ...]:
        """The foot model's eight loads read from a board's (TL, TR, BL, BR), with a soft
        plate's warp assumed (``warp`` 1: a stiffer board's reads smaller, and the twist's
        calibration scales it)."""
        tl, tr, bl, br = loads
        f = tl + tr + bl + br
        if f <= 1e-6:
            q = f / 8.0
            return (q,) * 8
        x = (tr + br - tl - bl) / f
        m = (tr + tl - br - bl) / K_Z               # the feet's fore-aft moment, kg
        d = (tl - tr - bl + br) / (self.warp * K_Z)  # left minus right moment, kg
        s_r = 0.5 + x / (2.0 * self.stance)
        s_r = 0.0 if s_r < 0.0 else 1.0 if s_r > 1.0 else s_r
        s_l = 1.0 - s_r
        # past the clamp, the rest of x is the loaded foot's own sideways balance
        side = (x - self.stance * (s_r - s_l)) * f / K_X
        taper = 2.0 * s_r * s_l
        out: list[float] = []
        for share, sign in ((s_r, -1.0), (s_l, 1.0)):
            load = share * f
            mom = share * m + sign * taper * d
            sd = share * side
            out += [(load + mom + sd) / 4.0, (load - mom + sd) / 4.0,
                    (load - mom - sd) / 4.0, (load + mom - sd) / 4.0]
        return tuple(out)
