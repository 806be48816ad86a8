"""Centres of gravity from load differences: the paper's eqs (1)-(6).

All functions take the foot model's 8 loads in kg after tare (core/layout.py), the calibrated
standing loads ``nl`` (NL_k) and a gain triple (x, y, z) in metres per kg. They return (x, y, z)
in the internal frame: +x right, +y up, +z forward.
"""

from __future__ import annotations

from collections.abc import Sequence

Gain = tuple[float, float, float]
Cog = tuple[float, float, float]


def all_cog(loads: Sequence[float], nl: Sequence[float], gain: Gain) -> Cog:
    """Whole-body centre of gravity, eqs (1)-(3).

    (1) AllCOG_x = AllG_x * (mean(L0..L3) - mean(L4..L7))      right foot minus left foot
    (2) AllCOG_y = -AllG_y * mean_k(L_k - NL_k)                 more load than standing = lower
    (3) AllCOG_z = AllG_z * (mean(L0,L3,L4,L7) - mean(L1,L2,L5,L6))   toes minus heels
    """
    l0, l1, l2, l3, l4, l5, l6, l7 = loads
    n0, n1, n2, n3, n4, n5, n6, n7 = nl
    x = gain[0] * ((l0 + l1 + l2 + l3) - (l4 + l5 + l6 + l7)) / 4.0
    y = -gain[1] * sum((l0 - n0, l1 - n1, l2 - n2, l3 - n3, l4 - n4, l5 - n5, l6 - n6,
                        l7 - n7)) / 8.0
    z = gain[2] * ((l0 + l3 + l4 + l7) - (l1 + l2 + l5 + l6)) / 4.0
    return (x, y, z)


def foot_cog(cells: Sequence[float], nl_cells: Sequence[float], gain: Gain) -> Cog:
    """One foot's centre of gravity, eqs (4)-(6) (right foot; the left uses L4..L7 the same way).

    ``cells`` are that foot's four loads in the order toe-right, heel-right, heel-left, toe-left.
    (4) RCOG_x = G_x * ((L0+L1)/2 - (L2+L3)/2)                  right edge minus left edge
    (5) RCOG_y = -G_y * mean_{k=0..3}(L_k - NL_k)               an unloaded foot reads as lifted
    (6) RCOG_z = G_z * ((L0+L3)/2 - (L1+L2)/2)                  toes minus heels
    """
    tr, hr, hl, tl = cells
    x = gain[0] * ((tr + hr) - (hl + tl)) / 2.0
    y = -gain[1] * ((tr - nl_cells[0]) + (hr - nl_cells[1]) + (hl - nl_cells[2])
                    + (tl - nl_cells[3])) / 4.0
    z = gain[2] * ((tr + tl) - (hr + hl)) / 2.0
    return (x, y, z)


def twist(cells: Sequence[float]) -> float:
    """Diagonal load difference of one foot, eqs (12)-(13), in kg.

    dR = (L0+L2)/2 - (L1+L3)/2: toe-right and heel-left minus heel-right and toe-left. A twist to
    the right (clockwise seen from above) presses the toe outwards-right and the heel left, so
    dR > 0 means "turning right".
    """
    tr, hr, hl, tl = cells
    return ((tr + hl) - (hr + tl)) / 2.0
