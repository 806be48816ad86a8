"""The calibration file: tare, scale, standing baseline and twist maxima, validated on load.

Stored as versioned JSON (docs/calibration.md), written atomically. Every validation error names
the file, the field and what is wrong with it.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
import statistics
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bridge.core.atomic import atomic_write_text
from bridge.core.errors import CalibrationError
from bridge.core.gait import GaitProfile, number_field, number_list, values_message
from bridge.core.i18n import N_, _
from bridge.core.layout import LAYOUTS, SLIPPERS, SensorLayout, unknown_layout
from bridge.core.plate import Plate

FORMAT_NAME = "slipper-bridge-calibration"
FORMAT_VERSION = 1

# HX711 output is 24-bit two's complement; it pins at these codes when the input is out of range.
HX711_MAX_CODE = 0x7FFFFF
HX711_MIN_CODE = -0x800000
SATURATION_MARGIN_CODES = 1024
# A cell carrying less than this share of the median standing load is taken as dead or unplugged.
DEAD_CELL_FRACTION = 0.05
# No cell can plausibly carry this many times the median cell load when standing.
SATURATED_CELL_FACTOR = 6.0
MIN_BODY_KG = 15.0
MAX_BODY_KG = 300.0
# Without a twist calibration, a full twist is taken as this share of the foot's standing load.
DEFAULT_TWIST_FRACTION = 0.20
# A twist maximum smaller than this share of the foot's standing load would make any noise a turn.
MIN_TWIST_FRACTION = 0.03
# Plausible kg per HX711 code: 1e-7 (a 1000 kg cell) to 1e-3 (a cell of a few hundred grams).
SCALE_RANGE = (1e-7, 1e-3)
# Nominal HX711 scale (gain 128, 5 V excitation, 1 mV/V 50 kg half-bridge pair), counts per kg.
NOMINAL_COUNTS_PER_KG = 21000.0


def _now_iso() -> str:
    return _dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat()


@dataclass(frozen=True)
class Calibration:
    """Per-user, per-device calibration. Loads are in kg after tare, one per cell of the
    device's sensor layout (``layout``: core/layout.py; the slippers' eight unless it says
    otherwise)."""

    standing_kg: tuple[float, ...]                 # NL_k, one per cell (k = 0..7 slippers)
    twist_right_kg: tuple[float, float]            # (dR, dL) at a full right twist, both > 0
    twist_left_kg: tuple[float, float]             # (dR, dL) at a full left twist, both < 0
    offset_counts: tuple[float, ...] | None = None         # tare: raw code with empty slippers
    scale_kg_per_count: tuple[float, ...] | None = None    # kg = (code - offset) * scale
    user_mass_kg: float | None = None
    created: str = field(default_factory=_now_iso)
    note: str = ""
    gait: GaitProfile | None = None
    layout: str = SLIPPERS.name

    def __post_init__(self) -> None:
        errors = validate_fields(self)
        if errors:
            raise CalibrationError(errors[0])

    # -- derived ---------------------------------------------------------------------------
    @property
    def sensor_layout(self) -> SensorLayout:
        return LAYOUTS[self.layout]

    @property
    def plate(self) -> Plate | None:
        """A board's plate as this user stands on it (the walk's ``board_stance``, else the
        layout's reading stance); None for a device whose cells are under the feet."""
        plate = self.sensor_layout.plate
        stance = self.gait.board_stance if self.gait is not None else None
        if plate is None or stance is None:
            return plate
        return Plate(stance, plate.warp)

    @property
    def foot_standing_kg(self) -> tuple[float, float]:
        """(right, left) total standing load."""
        right, left = self.sensor_layout.feet
        return (sum(self.standing_kg[k] for k in right), sum(self.standing_kg[k] for k in left))

    def counts_to_kg(self, counts: Sequence[float]) -> tuple[float, ...]:
        """Apply tare and scale to a frame's raw HX711 codes: the frame's loads in kg, the one
        conversion they go through (every stage after reads this tuple as it is)."""
        if self.offset_counts is None or self.scale_kg_per_count is None:
            raise CalibrationError(_(
                "this calibration has no tare: run 'slipper-bridge calibrate'"))
        return tuple([(c - o) * s for c, o, s in
                      zip(counts, self.offset_counts, self.scale_kg_per_count, strict=True)])

    @staticmethod
    def from_standing(standing_kg: Sequence[float], note: str = "",
                      layout: SensorLayout = SLIPPERS) -> Calibration:
        """A calibration from a standing baseline alone; twist maxima take the defaults."""
        nl = tuple(float(v) for v in standing_kg)
        right, left = layout.feet
        r = DEFAULT_TWIST_FRACTION * sum(nl[k] for k in right)
        lf = DEFAULT_TWIST_FRACTION * sum(nl[k] for k in left)
        return Calibration(standing_kg=nl, twist_right_kg=(r, lf), twist_left_kg=(-r, -lf),
                           note=note, layout=layout.name)

    # -- serialisation -------------------------------------------------------------------
    def to_json_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {
            "format": FORMAT_NAME,
            "version": FORMAT_VERSION,
            "created": self.created,
            # the slippers' calibrations say nothing: every file before issue 34 is theirs
            **({"layout": self.layout} if self.layout != SLIPPERS.name else {}),
            "standing_kg": list(self.standing_kg),
            "twist_right_kg": list(self.twist_right_kg),
            "twist_left_kg": list(self.twist_left_kg),
        }
        if self.offset_counts is not None:
            d["offset_counts"] = list(self.offset_counts)
        if self.scale_kg_per_count is not None:
            d["scale_kg_per_count"] = list(self.scale_kg_per_count)
        if self.user_mass_kg is not None:
            d["user_mass_kg"] = self.user_mass_kg
        if self.note:
            d["note"] = self.note
        if self.gait is not None:
            d["gait"] = self.gait.to_json_dict()
        return d

    @staticmethod
    def from_json_dict(d: Any) -> Calibration:
        if not isinstance(d, dict):
            raise CalibrationError(_("the file does not hold a JSON object"))
        if d.get("format") != FORMAT_NAME:
            raise CalibrationError("format: " + _("expected {expected}, found {found}").format(
                expected=repr(FORMAT_NAME), found=repr(d.get("format"))))
        version = d.get("version")
        if version != FORMAT_VERSION:
            raise CalibrationError("version: " + _(
                "this slipper-bridge reads version {expected}, found {found}").format(
                    expected=FORMAT_VERSION, found=repr(version)))
        known = {"format", "version", "created", "standing_kg", "twist_right_kg",
                 "twist_left_kg", "offset_counts", "scale_kg_per_count", "user_mass_kg", "note",
                 "gait", "layout"}
        unknown = sorted(set(d) - known)
        if unknown:
            raise CalibrationError(f"{unknown[0]}: " + _("unknown field"))
        for key in ("standing_kg", "twist_right_kg", "twist_left_kg"):
            if key not in d:
                raise CalibrationError(f"{key}: " + _("missing"))
        layout = d.get("layout", SLIPPERS.name)
        if layout not in LAYOUTS:
            raise CalibrationError("layout: " + unknown_layout(layout))
        n = LAYOUTS[layout].n
        return Calibration(
            standing_kg=number_list(d, "standing_kg", n),
            twist_right_kg=number_list(d, "twist_right_kg", 2),  # type: ignore[arg-type]
            twist_left_kg=number_list(d, "twist_left_kg", 2),  # type: ignore[arg-type]
            offset_counts=number_list(d, "offset_counts", n) if "offset_counts" in d else None,
            scale_kg_per_count=(number_list(d, "scale_kg_per_count", n)
                                if "scale_kg_per_count" in d else None),
            user_mass_kg=number_field(d, "user_mass_kg") if "user_mass_kg" in d else None,
            created=str(d.get("created", "")),
            note=str(d.get("note", "")),
            gait=GaitProfile.from_json_dict(d["gait"]) if "gait" in d else None,
            layout=layout,
        )


# (right foot?, a right twist?) -> the whole sentence for a twist read with the wrong sign
_WRONG_SIGN = {
    (True, True): N_("{kg:.3f} kg has the wrong sign for the right foot (a right twist "
                    "must read positive); were the slippers swapped or the twists "
                    "reversed?"),
    (False, True): N_("{kg:.3f} kg has the wrong sign for the left foot (a right twist "
                     "must read positive); were the slippers swapped or the twists "
                     "reversed?"),
    (True, False): N_("{kg:.3f} kg has the wrong sign for the right foot (a left twist "
                     "must read negative); were the slippers swapped or the twists "
                     "reversed?"),
    (False, False): N_("{kg:.3f} kg has the wrong sign for the left foot (a left twist "
                      "must read negative); were the slippers swapped or the twists "
                      "reversed?"),
}


def validate_fields(c: Calibration) -> list[str]:
    """Every problem with a calibration, each as 'field: problem' (empty list = valid)."""
    errs: list[str] = []
    layout = LAYOUTS.get(c.layout)
    if layout is None:
        return ["layout: " + unknown_layout(c.layout)]
    n_cells = layout.n

    def vec(name: str, v: Sequence[float] | None, n: int) -> bool:
        if v is None:
            return False
        if len(v) != n:
            errs.append(f"{name}: " + values_message(len(v), n))
            return False
        for i, x in enumerate(v):
            if not math.isfinite(x):
                errs.append(f"{name}[{i}]: " + _("{value} is not a finite number").format(
                    value=x))
                return False
        return True

    if vec("standing_kg", c.standing_kg, n_cells):
        nl = c.standing_kg
        total = sum(nl)
        # A dead cell is judged against the mean (several dead cells drag the median down), a
        # saturated one against the median (which one runaway cell cannot drag up).
        mean = total / n_cells
        typical = statistics.median(nl)
        if not MIN_BODY_KG <= total <= MAX_BODY_KG:
            errs.append("standing_kg: " + _(
                "the cells add up to {kg:.1f} kg, outside the plausible {lo:.0f}-{hi:.0f} kg; "
                "was the user standing on both slippers, and is the scale right?").format(
                    kg=total, lo=MIN_BODY_KG, hi=MAX_BODY_KG))
        else:
            for k, x in enumerate(nl):
                if x < DEAD_CELL_FRACTION * mean:
                    errs.append(f"standing_kg[{k}]: " + _(
                        "{cell} reads {kg:.2f} kg while the mean cell reads {mean:.1f} kg; the "
                        "cell looks dead or unplugged").format(cell=layout.label(k), kg=x,
                                                               mean=mean))
                elif x > SATURATED_CELL_FACTOR * typical:
                    errs.append(f"standing_kg[{k}]: " + _(
                        "{cell} reads {kg:.1f} kg, over {factor:.0f}x a typical cell "
                        "({typical:.1f} kg); the cell looks saturated or miswired").format(
                            cell=layout.label(k), kg=x, factor=SATURATED_CELL_FACTOR,
                            typical=typical))
    feet = None
    if not errs:
        feet = tuple(sum(c.standing_kg[k] for k in f) for f in layout.feet)
    for name, v, sign in (("twist_right_kg", c.twist_right_kg, 1.0),
                          ("twist_left_kg", c.twist_left_kg, -1.0)):
        if vec(name, v, 2):
            for i, x in enumerate(v):
                if not x * sign > 0:
                    errs.append(f"{name}[{i}]: " + _(_WRONG_SIGN[(i == 0, sign > 0)]).format(
                        kg=x))
                elif feet is not None and abs(x) < MIN_TWIST_FRACTION * feet[i]:
                    errs.append(f"{name}[{i}]: " + (
                        _("{kg:.3f} kg is under {share:.0%} of the right foot's standing load "
                          "({standing:.1f} kg); every bit of noise would turn the avatar: "
                          "calibrate the twists again") if i == 0 else
                        _("{kg:.3f} kg is under {share:.0%} of the left foot's standing load "
                          "({standing:.1f} kg); every bit of noise would turn the avatar: "
                          "calibrate the twists again")).format(
                            kg=abs(x), share=MIN_TWIST_FRACTION, standing=feet[i]))
    if vec("offset_counts", c.offset_counts, n_cells):
        for k, x in enumerate(c.offset_counts or ()):
            if (x >= HX711_MAX_CODE - SATURATION_MARGIN_CODES
                    or x <= HX711_MIN_CODE + SATURATION_MARGIN_CODES):
                errs.append(f"offset_counts[{k}]: " + _(
                    "{cell} sits at the HX711 limit ({code:.0f}); the amplifier is saturated "
                    "(check the cell's wiring)").format(cell=layout.label(k), code=x))
    if vec("scale_kg_per_count", c.scale_kg_per_count, n_cells):
        lo, hi = SCALE_RANGE
        for k, x in enumerate(c.scale_kg_per_count or ()):
            if not lo <= abs(x) <= hi:
                errs.append(f"scale_kg_per_count[{k}]: " + _(
                    "{value:g} kg per code is outside the plausible {lo:g}..{hi:g} (its sign "
                    "may be negative for a cell wired the other way round)").format(
                        value=x, lo=lo, hi=hi))
    if (c.offset_counts is None) != (c.scale_kg_per_count is None):
        errs.append("offset_counts: " + _(
            "tare needs both offset_counts and scale_kg_per_count"))
    if c.user_mass_kg is not None and not (
            math.isfinite(c.user_mass_kg) and MIN_BODY_KG <= c.user_mass_kg <= MAX_BODY_KG):
        errs.append("user_mass_kg: " + _("{value} is not a plausible body mass").format(
            value=c.user_mass_kg))
    if c.gait is not None:
        errs += c.gait.errors()
    return errs


def save_calibration(cal: Calibration, path: str | os.PathLike[str]) -> Path:
    """Write ``cal`` atomically as JSON; returns the path written."""
    p = Path(path)
    atomic_write_text(p, json.dumps(cal.to_json_dict(), indent=2) + "\n")
    return p


def load_calibration(path: str | os.PathLike[str], named: str = "") -> Calibration:
    """Read and validate a calibration file; errors name the file and the field. ``named``:
    where the user named the file (``--calibration``, ``source.calibration``), for the error
    when it is not there."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        if named:
            raise CalibrationError(f"{p}: " + _(
                "no such file (named by {where}); check the path, or run 'slipper-bridge "
                "calibrate' to make one").format(where=named)) from None
        raise CalibrationError(f"{p}: " + _(
            "no calibration file; run 'slipper-bridge calibrate' or pass --calibration")
        ) from None
    except OSError as e:
        raise CalibrationError(f"{p}: " + _("cannot read ({reason})").format(
            reason=e.strerror)) from None
    except UnicodeDecodeError:
        raise CalibrationError(f"{p}: " + _("not a text file; calibrate again")) from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise CalibrationError(f"{p}: " + _(
            "not valid JSON (line {line}: {reason}); the file may be truncated: calibrate "
            "again").format(line=e.lineno, reason=e.msg)) from None
    try:
        return Calibration.from_json_dict(data)
    except CalibrationError as e:
        raise CalibrationError(f"{p}: {e}") from None
