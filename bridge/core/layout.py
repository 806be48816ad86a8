"""A sensor layout: which load cells a device has, which foot each is under and where.

The slippers (``SLIPPERS``), in the paper's numbering:
    Right slipper: L0 toe-right, L1 heel-right, L2 heel-left, L3 toe-left.
    Left slipper:  L4 toe-right, L5 heel-right, L6 heel-left, L7 toe-left.
A balance board (``BOARD``): TL, TR, BL, BR, the toes and heels of the user's left and right
foot.

Every part of the bridge that handles cells one by one asks the layout of the source it
reads: how many cells a frame has, their names (a recording's columns, the calibration's
entries), which foot each belongs to, where under it each sits, what mirroring the body does
to them. Nothing outside this module counts cells or slices a frame by hand.

A cell sits at one ``end`` of its foot (toes +1, heel -1) and on one ``side`` of it (the
foot's right edge +1, its left edge -1, or 0 for a cell across the whole width). "Right" and
"left" are always the user's, +x and -x of the internal frame.

The estimator reads the *foot model*: four corners under each foot, right foot first, in
the paper's order (toe-right, heel-right, heel-left, toe-left), which is the slippers' own
layout. ``SensorLayout.to_feet`` gives a frame's loads in that model: the slippers' loads as
they are; a layout with fewer cells under a foot spreads each cell's load evenly over the
corners it covers, so a foot's total, its toe-heel balance and its side balance are what the
device measured, and what it cannot measure (a twist within a foot without a cell at each
corner) reads as zero. ``corners`` says whether a layout measures every corner itself. A
layout whose cells carry a plate both feet stand on (a balance board) reads its feet through
the plate's physics instead (``plate``, core/plate.py): cells at a board's corners are not
under the feet.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from bridge.core.i18n import N_, _
from bridge.core.plate import Plate

RIGHT, LEFT = 0, 1          # a cell's foot: the user's right or left
TOES, HEEL = 1, -1          # a cell's end of its foot
# the foot model's corners of one foot, in order, as (end, side)
FOOT_CORNERS: tuple[tuple[int, int], ...] = ((TOES, 1), (HEEL, 1), (HEEL, -1), (TOES, -1))
MODEL_CELLS = 2 * len(FOOT_CORNERS)
# the foot model's loads of each foot, as slices of a frame in it
MODEL_RIGHT = slice(0, len(FOOT_CORNERS))
MODEL_LEFT = slice(len(FOOT_CORNERS), MODEL_CELLS)


@dataclass(frozen=True)
class Cell:
    """One load cell: its ``name`` (a recording's column, e.g. "L0" or "TL"), its place in
    words (``label``, marked for translation), its foot, its end and its side."""

    name: str
    label: str
    foot: int
    end: int
    side: int

    def covers(self, end: int, side: int) -> bool:
        """This cell carries the foot-model corner at ``end`` and ``side``."""
        return self.end == end and (self.side == 0 or self.side == side)


@dataclass(frozen=True)
class SensorLayout:
    """The cells of one kind of device, in the order its frames give them."""

    name: str                  # "slippers", "board": a recording's and a calibration's word
    title: str                 # what it is, in words (marked for translation)
    cells: tuple[Cell, ...]
    # the plate both feet stand on, for a board (its cells are not under the feet)
    plate: Plate | None = None
    n: int = field(init=False)
    names: tuple[str, ...] = field(init=False)
    # the cells under each foot, right foot first, each in the layout's order
    feet: tuple[tuple[int, ...], tuple[int, ...]] = field(init=False)
    # mirroring the body left <-> right: cell k reads what cell mirror[k] read
    mirror: tuple[int, ...] = field(init=False)
    # every foot has a cell of its own at each corner (the foot model as it is)
    corners: bool = field(init=False)
    # for each foot-model corner: the layout's cell under it and the share of its load
    _spread: tuple[tuple[int, float], ...] = field(init=False, repr=False)
    # for each cell: the foot-model corners it covers
    _gather: tuple[tuple[int, ...], ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        cells = self.cells
        put = object.__setattr__          # a frozen dataclass's derived fields
        put(self, "n", len(cells))
        put(self, "names", tuple(c.name for c in cells))
        if len(set(self.names)) != len(cells):
            raise ValueError(f"{self.name}: two cells of one name")
        feet = tuple(tuple(k for k, c in enumerate(cells) if c.foot == f) for f in (RIGHT, LEFT))
        put(self, "feet", feet)
        mirror = []
        for c in cells:
            twin = [k for k, o in enumerate(cells)
                    if o.foot != c.foot and o.end == c.end and o.side == -c.side]
            if len(twin) != 1:
                raise ValueError(f"{self.name}: {c.name} has no mirror image")
            mirror.append(twin[0])
        put(self, "mirror", tuple(mirror))
        spread = []
        for f in (RIGHT, LEFT):
            for end, side in FOOT_CORNERS:
                under = [k for k in feet[f] if cells[k].covers(end, side)]
                if len(under) != 1:
                    raise ValueError(f"{self.name}: no single cell under a corner of a foot")
                k = under[0]
                spread.append((k, 1.0 if cells[k].side else 0.5))
        put(self, "_spread", tuple(spread))
        put(self, "_gather", tuple(tuple(i for i, (j, _s) in enumerate(spread) if j == k)
                                   for k in range(len(cells))))
        put(self, "corners", all(share == 1.0 for _k, share in spread)
            and [k for k, _s in spread] == list(range(MODEL_CELLS)))

    def label(self, k: int) -> str:
        """Cell ``k``'s place, in the user's language ("right toe-right")."""
        return _(self.cells[k].label)

    def describe(self, mask: int) -> str:
        """``L5, L6 (left heel-right, left heel-left)`` for the set bits of ``mask``."""
        ks = [k for k in range(self.n) if mask & (1 << k)]
        return (", ".join(self.names[k] for k in ks)
                + f" ({', '.join(self.label(k) for k in ks)})")

    def foot_of(self, k: int) -> int:
        return self.cells[k].foot

    def mirrored(self, loads: Sequence[float]) -> list[float]:
        """Loads as they would read if the user's body were mirrored left <-> right."""
        return [loads[self.mirror[k]] for k in range(self.n)]

    def from_feet(self, model: Sequence[float]) -> tuple[float, ...]:
        """What this device reads under feet whose foot-model loads are ``model``: each
        cell carries the corners it covers (a simulated user on another device)."""
        return tuple([sum([model[i] for i in corners]) for corners in self._gather])

    def to_feet(self, loads: Sequence[float]) -> Sequence[float]:
        """A frame's loads in the foot model (see the module's docstring): the same sequence
        for a layout that is the model, else eight loads read through its plate or spread
        from its cells."""
        if self.corners:
            return loads
        if self.plate is not None:
            return self.plate.to_feet(loads)
        return tuple([loads[k] * share for k, share in self._spread])


SLIPPERS = SensorLayout(
    "slippers", N_("two slippers, four load cells under each"),
    (Cell("L0", N_("right toe-right"), RIGHT, TOES, 1),
     Cell("L1", N_("right heel-right"), RIGHT, HEEL, 1),
     Cell("L2", N_("right heel-left"), RIGHT, HEEL, -1),
     Cell("L3", N_("right toe-left"), RIGHT, TOES, -1),
     Cell("L4", N_("left toe-right"), LEFT, TOES, 1),
     Cell("L5", N_("left heel-right"), LEFT, HEEL, 1),
     Cell("L6", N_("left heel-left"), LEFT, HEEL, -1),
     Cell("L7", N_("left toe-left"), LEFT, TOES, -1)))

# A Wii Balance Board stood on with a foot on each half: its four corner cells are the toes and
# the heel of each foot (T = toes, B = heels, L/R = the user's left and right), in the order of
# a board recording's columns. No cell tells one edge of a foot from the other.
BOARD = SensorLayout(
    "board", N_("a balance board, a foot on each half"),
    (Cell("TL", N_("left toes"), LEFT, TOES, 0),
     Cell("TR", N_("right toes"), RIGHT, TOES, 0),
     Cell("BL", N_("left heel"), LEFT, HEEL, 0),
     Cell("BR", N_("right heel"), RIGHT, HEEL, 0)),
    plate=Plate())

LAYOUTS: dict[str, SensorLayout] = {SLIPPERS.name: SLIPPERS, BOARD.name: BOARD}


def unknown_layout(name: object) -> str:
    """What to say of a layout name that is none of ``LAYOUTS`` (a file's, a source's)."""
    return _("unknown sensor layout {name}; known: {known}").format(
        name=repr(name), known=", ".join(LAYOUTS))
