"""The sensor map: which of the 8 load cells sits where (the paper's numbering).

Right slipper: L0 toe-right, L1 heel-right, L2 heel-left, L3 toe-left.
Left slipper:  L4 toe-right, L5 heel-right, L6 heel-left, L7 toe-left.
"Right"/"left" inside a slipper are the wearer's right and left (+x / -x in the internal frame).
"""

from __future__ import annotations

from bridge.core.i18n import N_, _

N_CELLS = 8
CELL_NAMES: tuple[str, ...] = tuple(f"L{k}" for k in range(N_CELLS))
CELL_LABELS: tuple[str, ...] = (
    N_("right toe-right"), N_("right heel-right"), N_("right heel-left"), N_("right toe-left"),
    N_("left toe-right"), N_("left heel-right"), N_("left heel-left"), N_("left toe-left"),
)
RIGHT_FOOT = (0, 1, 2, 3)
LEFT_FOOT = (4, 5, 6, 7)

# Mirroring the body left<->right maps each cell onto its mirror image: the right slipper's
# toe-right (L0) becomes the left slipper's toe-left (L7), and so on.
MIRROR: tuple[int, ...] = (7, 6, 5, 4, 3, 2, 1, 0)


def mirror_loads(loads: list[float] | tuple[float, ...]) -> list[float]:
    """Loads as they would read if the user's body were mirrored left<->right."""
    return [loads[MIRROR[k]] for k in range(N_CELLS)]


def cell_label(k: int) -> str:
    """Cell ``k``'s place, in the user's language ("right toe-right")."""
    return _(CELL_LABELS[k])


def cell_names(mask: int) -> str:
    """``L5, L6 (left heel-right, left heel-left)`` for the set bits of ``mask``."""
    ks = [k for k in range(N_CELLS) if mask & (1 << k)]
    return ", ".join(f"L{k}" for k in ks) + f" ({', '.join(cell_label(k) for k in ks)})"
