"""The calibration's walk (``GaitProfile``): how the user steps in place without turning,
learned by the improved estimator's own learner, and the JSON field readers the calibration
file shares with it."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from bridge.core.errors import CalibrationError
from bridge.core.i18n import _, ngettext

GAIT_BINS = 4       # rows per foot of a version-1 profile (issue 8's stance slices)
GAIT_CHANNELS = 3   # version 1: d/F, u, v; version 2: x_toe, x_heel, v (half-foot units)


def gait_rows(signals: int) -> int:
    """Rows per foot of a gait profile of this version."""
    return GAIT_BINS if signals == 1 else 1


@dataclass(frozen=True)
class GaitProfile:
    """The user's own stepping in place without turning (the calibration's last, optional
    step), learned with the improved estimator's own learner.

    ``signals`` 2 (issue 16): per foot one row, how the toe pair's and the heel pair's sideways
    centres and the foot's fore-aft centre sit over an ordinary stance, relative to how the
    foot stood (its walking neutral). ``signals`` 1 (issue 8, still read, no longer used): 4
    stance slices of (d/F, u, v). docs/algorithm.md gives the meaning."""

    stance_s: tuple[float, float]
    pattern: tuple[tuple[tuple[float, ...], ...], tuple[tuple[float, ...], ...]]
    steps: tuple[int, int]
    twist_noise: float = 0.005    # rms of d/F around the pattern while stepping (gait noise)
    # what the pattern's first two channels are: 1, eq. 12's d/F and the centre of pressure u
    # (before issue 16); 2, the pair-read twist and sideways lean (estimator/stance.py)
    signals: int = 2
    # a balance board's: where the user's feet stand on it, as a share of its cells' half span
    # (core/plate.py), from the walk's single supports; None for the slippers
    board_stance: float | None = None

    def errors(self) -> list[str]:
        errs = []
        bs = self.board_stance
        if bs is not None and not (math.isfinite(bs) and 0.2 <= bs <= 1.0):
            errs.append("gait.board_stance: " + _(
                "{value} is not a plausible place of the feet on a board (0.2-1 of its "
                "width)").format(value=bs))
        if not (math.isfinite(self.twist_noise) and 0 <= self.twist_noise <= 0.2):
            errs.append("gait.twist_noise: " + _(
                "{value} is not a plausible twist noise (0-0.2)").format(value=self.twist_noise))
        for i, foot in enumerate(("right", "left")):
            if not (math.isfinite(self.stance_s[i]) and 0.25 <= self.stance_s[i] <= 1.5):
                errs.append(f"gait.stance_s[{i}]: " + (
                    _("{value} s is not a plausible stance of the right foot (0.25-1.5 s)")
                    if i == 0 else
                    _("{value} s is not a plausible stance of the left foot (0.25-1.5 s)")
                ).format(value=self.stance_s[i]))
            if not self.steps[i] >= 1:
                errs.append(f"gait.steps[{i}]: " + _("needs at least one step"))
            rows = self.pattern[i]
            n = gait_rows(self.signals)
            if len(rows) != n or any(len(r) != GAIT_CHANNELS for r in rows):
                errs.append(f"gait.pattern_{foot}: " + ngettext(
                    "expected {n} row of {channels} numbers",
                    "expected {n} rows of {channels} numbers", n).format(
                        n=n, channels=GAIT_CHANNELS))
                continue
            for b, r in enumerate(rows):
                first = 0.5 if self.signals == 1 else 1.5   # d/F, or a pair's x_toe
                if not all(math.isfinite(x) for x in r) or abs(r[0]) > first or max(
                        abs(r[1]), abs(r[2])) > 1.5:
                    errs.append(f"gait.pattern_{foot}[{b}]: " + _(
                        "{value} is not a plausible twist fraction and centre of "
                        "pressure").format(value=list(r)))
        return errs

    def to_json_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"stance_s": list(self.stance_s), "steps": list(self.steps),
                             "twist_noise": self.twist_noise, "signals": self.signals,
                             "pattern_right": [list(r) for r in self.pattern[0]],
                             "pattern_left": [list(r) for r in self.pattern[1]]}
        if self.board_stance is not None:
            d["board_stance"] = self.board_stance
        return d

    @staticmethod
    def from_json_dict(d: Any) -> GaitProfile:
        if not isinstance(d, dict):
            raise CalibrationError("gait: " + _("expected an object"))
        unknown = sorted(set(d) - {"stance_s", "steps", "pattern_right", "pattern_left",
                                   "twist_noise", "signals", "board_stance"})
        if unknown:
            raise CalibrationError(f"gait.{unknown[0]}: " + _("unknown field"))
        for key in ("stance_s", "steps", "pattern_right", "pattern_left"):
            if key not in d:
                raise CalibrationError(f"gait.{key}: " + _("missing"))
        signals = number_field(d, "signals") if "signals" in d else 1
        if signals not in (1, 2):
            raise CalibrationError("gait.signals: " + _("{value} is not 1 or 2").format(
                value=signals))
        n = gait_rows(int(signals))
        pattern = []
        for key in ("pattern_right", "pattern_left"):
            rows = d[key]
            if not isinstance(rows, list) or len(rows) != n:
                raise CalibrationError(f"gait.{key}: " + ngettext(
                    "expected {n} row", "expected {n} rows", n).format(n=n))
            pattern.append(tuple(number_list({key: r}, key, GAIT_CHANNELS) for r in rows))
        steps = number_list(d, "steps", 2)
        if any(x != int(x) for x in steps):
            raise CalibrationError("gait.steps: " + _("expected whole numbers"))
        noise = number_field(d, "twist_noise") if "twist_noise" in d else 0.005
        stance = number_field(d, "board_stance") if "board_stance" in d else None
        return GaitProfile(stance_s=number_list(d, "stance_s", 2),  # type: ignore[arg-type]
                           pattern=(pattern[0], pattern[1]),
                           steps=(int(steps[0]), int(steps[1])), twist_noise=noise,
                           signals=int(signals), board_stance=stance)


def number_field(d: dict[str, Any], key: str) -> float:
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise CalibrationError(f"{key}: " + _("{value} is not a number").format(value=repr(v)))
    return float(v)


def number_list(d: dict[str, Any], key: str, n: int) -> tuple[float, ...]:
    v = d[key]
    if not isinstance(v, list):
        raise CalibrationError(f"{key}: " + ngettext(
            "expected a list of {n} number", "expected a list of {n} numbers", n).format(n=n))
    if len(v) != n:
        raise CalibrationError(f"{key}: " + values_message(len(v), n))
    out = []
    for i, x in enumerate(v):
        if isinstance(x, bool) or not isinstance(x, int | float):
            raise CalibrationError(f"{key}[{i}]: " + _("{value} is not a number").format(
                value=repr(x)))
        out.append(float(x))
    return tuple(out)


def values_message(have: int, want: int) -> str:
    """'has N values, expected M', with the plural of N."""
    return ngettext("has {have} value, expected {want}", "has {have} values, expected {want}",
                    have).format(have=have, want=want)
