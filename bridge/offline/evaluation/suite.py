"""``slipper-bridge evaluate``: the estimator modes measured on one suite (issue 8's targets).

Each simulated case is a script of activities with known intent times, run with the simulator's
realism options (roll-over, heel wobble, asymmetry) so it is not easier than real slippers; the
PhysioNet gaitpdb records (real straight walking) are added when present. Per case and mode:

- start lag: from the intent's start to the first 10 cm of travel the way the user leans (s);
- stop overrun: how far the travel (feet midpoint) moves after the intent ended (m);
- creep: how far the waist still moves once the user stands still, or how far stepping in
  place without leaning travels (m);
- false turn: heading change where the user does not turn (deg/min, or deg over the case);
- turn: heading change over a deliberate turn (deg) and the time to its first 10 deg (s);
- contact agreement with the reference (a foot's total above 5 % of body weight) and the
  step-count error (ours - reference, both feet).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bridge.calibration.capture import CalibrationCapture
from bridge.core.calibration import Calibration
from bridge.core.frames import RigFrame
from bridge.core.i18n import _
from bridge.core.layout import BOARD, MODEL_LEFT, MODEL_RIGHT, SLIPPERS
from bridge.core.plate import Plate
from bridge.offline.replay import estimate_rows
from bridge.sources.sim import LEAD_IN_S, SimSource
from bridge.sources.sim_model import Realism

START_TRAVEL_M = 0.10
TURN_FIRST_DEG = 10.0
STILL_KG = 1.0
REFERENCE_FRACTION = 0.05
REALISTIC = Realism(rollover=1.0, asymmetry=0.3)


@dataclass(frozen=True)
class Case:
    name: str
    script: tuple[tuple[str, float], ...]
    realism: Realism
    intent: tuple[float, float] | None = None    # (start, end) of walking intent, s
    direction: tuple[float, float] = (0.0, 1.0)  # of the intended travel (x right, z forward)
    turn: tuple[float, float] | None = None      # (start, end) of a deliberate turn, s
    straight: tuple[float, float] | None = None  # where any heading change is false, s
    in_place: bool = False                       # stepping without leaning: any travel is creep


DIRECTIONS = {"walk_forward": (0.0, 1.0), "walk_backward": (0.0, -1.0),
              "walk_left": (-1.0, 0.0), "walk_right": (1.0, 0.0)}


def _case(name: str, activity: str, seconds: float, realism: Realism, kind: str,
          after_s: float = 4.0) -> Case:
    t0, t1 = LEAD_IN_S, LEAD_IN_S + seconds
    script = (("stand", LEAD_IN_S), (activity, seconds), ("stand", after_s))
    return Case(name, script, realism, in_place=kind == "in place",
                intent=(t0, t1) if kind == "walk" else None,
                direction=DIRECTIONS.get(activity, (0.0, 1.0)),
                turn=(t0, t1) if kind == "turn" else None,
                straight=(t0, t1 + after_s) if kind in ("walk", "straight", "in place")
                else None)


SUITE: tuple[Case, ...] = (
    _case("start-stop forward", "walk_forward", 4.0, REALISTIC, "walk"),
    _case("start-stop left", "walk_left", 4.0, REALISTIC, "walk"),
    _case("straight walk 30 s", "walk_forward", 30.0, REALISTIC, "straight"),
    _case("stepping in place 20 s", "step", 20.0, REALISTIC, "in place"),
    _case("backward, wobbling heel", "walk_backward", 12.0,
          Realism(rollover=1.0, wobble=0.05), "straight"),
    _case("turn right", "turn_right", 6.0, REALISTIC, "turn"),
    _case("turn left", "turn_left", 6.0, REALISTIC, "turn"),
)


@dataclass(frozen=True)
class Result:
    case: str
    mode: str
    start_lag_s: float | None = None
    stop_overrun_m: float | None = None
    creep_m: float | None = None
    false_turn: float | None = None       # deg/min over straight walking
    false_turn_deg: float | None = None   # deg over the case
    turn_deg: float | None = None
    turn_first_s: float | None = None
    contact_agreement: float | None = None
    step_error: int | None = None


def _at(frames: Sequence[RigFrame], t: float) -> RigFrame:
    i = min(range(len(frames)), key=lambda k: abs(frames[k].t_s - t))
    return frames[i]


def _xz(f: RigFrame) -> tuple[float, float]:
    """Where the avatar has walked to: the travel (feet midpoint on the floor), which is what
    the VRChat sink turns into locomotion. The waist's own lean over the feet is posture."""
    return f.travel.position[0], f.travel.position[2]


def start_lag_s(frames: Sequence[RigFrame], t_start: float,
                direction: tuple[float, float] = (0.0, 1.0)) -> float | None:
    """Time from the intent's start to the first 10 cm of travel the way the user leans (a
    sideways jump of a swing foot is not a start)."""
    x0, z0 = _xz(_at(frames, t_start))
    for f in frames:
        x, z = _xz(f)
        if f.t_s >= t_start and ((x - x0) * direction[0] + (z - z0) * direction[1]
                                 >= START_TRAVEL_M):
            return f.t_s - t_start
    return None


def still_t(t: Sequence[float], loads: np.ndarray, t_end: float) -> float:
    """When the user has come to rest after ``t_end``: from then on no cell moves more than
    ``STILL_KG`` from where it ends (quiet standing sway stays well inside that)."""
    dev = np.max(np.abs(loads - loads[-1]), axis=1)
    moving = [k for k in range(len(t)) if t[k] >= t_end and dev[k] > STILL_KG]
    return t[moving[-1]] if moving else t_end


def _waist_xz(f: RigFrame) -> tuple[float, float]:
    return f.waist.position[0], f.waist.position[2]


def _moved_m(frames: Sequence[RigFrame], t0: float,
             where: Callable[[RigFrame], tuple[float, float]] = _xz) -> float:
    """The farthest ``where`` gets, from ``t0`` on, from where it was at ``t0``."""
    x0, z0 = where(_at(frames, t0))
    return max(math.hypot(where(f)[0] - x0, where(f)[1] - z0) for f in frames if f.t_s >= t0)


def creep_m(frames: Sequence[RigFrame], t_still: float) -> float:
    """Visible creep: how far the waist still moves once the user stands still."""
    return _moved_m(frames, t_still, _waist_xz)


def stop_overrun_m(frames: Sequence[RigFrame], t_end: float) -> float:
    return _moved_m(frames, t_end)


def heading_change(frames: Sequence[RigFrame], t0: float, t1: float) -> float:
    return _at(frames, t1).heading_deg - _at(frames, t0).heading_deg


def turn_first_s(frames: Sequence[RigFrame], t0: float, sign: float) -> float | None:
    h0 = _at(frames, t0).heading_deg
    for f in frames:
        if f.t_s >= t0 and sign * (f.heading_deg - h0) >= TURN_FIRST_DEG:
            return f.t_s - t0
    return None


def contacts(frames: Sequence[RigFrame], totals: np.ndarray, mass_kg: float
             ) -> tuple[float, int]:
    """Agreement (mean over both feet) and step-count error against foot totals (n, 2)."""
    ref = totals > REFERENCE_FRACTION * mass_kg
    ours = np.array([[f.contact_r, f.contact_l] for f in frames])
    agree = float(np.mean(ours == ref))
    err = sum(len(onsets(ours[:, k])) - len(onsets(ref[:, k])) for k in range(2))
    return agree, err


def onsets(a: np.ndarray) -> np.ndarray:
    """Indices where a boolean series turns true (a foot landing)."""
    return np.flatnonzero(a[1:] & ~a[:-1]) + 1


@functools.cache
def calibrate_sim(realism: Realism, seed: int = 1, plate: Plate | None = None) -> Calibration:
    """What the simulated user's own calibration gives (stand, twists, stepping in place), run
    through the same capture flow as ``slipper-bridge calibrate --walk``; on a board with
    ``plate``."""
    layout = BOARD if plate is not None else SLIPPERS
    src = SimSource("stand", script=[("stand", None)], paced=False, realism=realism, seed=seed,
                    layout=layout, plate=plate)
    cap = CalibrationCapture(countdown_s=1.0, walk=True, layout=layout)
    while not cap.done:
        src.follow_calibration_step(cap.step)
        f = src.read()
        if f is None or cap.failed:
            raise RuntimeError(f"the simulated calibration failed: {cap.status.line()}")
        cap.feed(f.values, f.t_s)
    assert cap.result is not None
    return cap.result


def run_case(case: Case, mode: str, plate: Plate | None = None) -> Result:
    """One case on the slippers, or with ``plate`` on a board (the reference contact is the
    simulated feet's own, not the board's cells')."""
    layout = BOARD if plate is not None else SLIPPERS
    src = SimSource(case.name, script=list(case.script), paced=False, realism=case.realism,
                    layout=layout, plate=plate)
    rows, feet = [], []
    while (f := src.read()) is not None:
        rows.append((f.t_s, f.values))
        feet.append(src.feet_kg)
    loads = np.array(feet)
    totals = np.stack([loads[:, MODEL_RIGHT].sum(axis=1), loads[:, MODEL_LEFT].sum(axis=1)],
                      axis=1)
    frames = list(estimate_rows(rows, calibration=calibrate_sim(case.realism, plate=plate),
                                mode=mode, layout=layout))
    agree, err = contacts(frames, totals, src.model.mass_kg)
    r: dict[str, Any] = {"case": case.name, "mode": mode, "contact_agreement": agree,
                         "step_error": err}
    if case.intent:
        r["start_lag_s"] = start_lag_s(frames, case.intent[0], case.direction)
        r["stop_overrun_m"] = stop_overrun_m(frames, case.intent[1])
        t_still = still_t([row[0] for row in rows], loads, case.intent[1])
        r["creep_m"] = creep_m(frames, t_still)
    if case.in_place:
        r["creep_m"] = _moved_m(frames, frames[0].t_s)
    if case.straight:
        t0, t1 = case.straight
        change = heading_change(frames, t0, t1)
        r["false_turn_deg"] = change
        r["false_turn"] = change / ((t1 - t0) / 60.0)
    if case.turn:
        t0, t1 = case.turn
        sign = 1.0 if "right" in case.name else -1.0
        r["turn_deg"] = heading_change(frames, t0, t1 + 2.0)
        r["turn_first_s"] = turn_first_s(frames, t0, sign)
    return Result(**r)


def run_record(path: Path, mode: str) -> Result:
    from bridge.offline.gaitpdb import load_record

    rec = load_record(path)
    frames = list(estimate_rows(rec.rows(),
                                mode=mode))
    totals = np.stack([rec.total_right_kg, rec.total_left_kg], axis=1)
    agree, err = contacts(frames, totals, rec.mass_kg)
    t0, t1 = frames[0].t_s, frames[-1].t_s
    change = frames[-1].heading_deg - frames[0].heading_deg
    return Result(f"gaitpdb {rec.name}", mode, false_turn=change / ((t1 - t0) / 60.0),
                  false_turn_deg=change, contact_agreement=agree, step_error=err)


def evaluate(modes: Iterable[str], gaitpdb: Path | None = None,
             progress: Callable[[str], None] | None = None) -> list[Result]:
    """Every case of the suite (and each gaitpdb record) per mode; ``progress`` hears which
    one runs."""
    out = []
    modes = tuple(modes)
    records: list[Path] = sorted(gaitpdb.glob("*_??.txt")) if gaitpdb is not None else []
    total, k = len(modes) * (len(SUITE) + len(records)), 0
    for mode in modes:
        items: tuple[Case | Path, ...] = (*SUITE, *records)
        for item in items:
            k += 1
            name = item.name if isinstance(item, Case) else f"gaitpdb {item.stem}"
            if progress is not None:
                progress(_("suite {k}/{total}: {name} ({mode})").format(
                    k=k, total=total, name=name, mode=mode))
            out.append(run_case(item, mode) if isinstance(item, Case)
                       else run_record(item, mode))
    return out


LEGEND = (
    ("start s", "from the intent to the first 10 cm of travel the way the user leans",
     "<= 0.15 s"),
    ("stop m", "travel after the intent ended", "<= 0.03 m"),
    ("creep m", "the waist moving once the user stands still; stepping in place: the "
                "travel in 20 s", "no visible creep"),
    ("false deg/min", "heading change where the user does not turn",
     "<= 5 deg/min on real walks, <= 3 deg in 12 s backward on a wobbling heel"),
    ("turn deg", "heading change over a 6 s twist and 2 s after it", "at least paper's"),
    ("10 deg s", "to the first 10 degrees of that turn", "<= 0.3 s"),
    ("contact", "agreement with the reference contact (a foot's total above 5 % of body "
                "weight)", "at least paper's"),
    ("steps", "steps counted minus the reference's, both feet", "0"),
)


def legend() -> str:
    """What each column of ``table`` means, and its target."""
    width = max(len(c) for c, _what, _target in LEGEND)
    return "\n".join(["columns (target):"]
                     + [f"  {c:{width}s}  {what} ({target})" for c, what, target in LEGEND])


def table(results: Sequence[Result]) -> str:
    def f(v: float | int | None, fmt: str) -> str:
        width = int("".join(ch for ch in fmt.split(".")[0] if ch.isdigit()) or 0)
        return "-".rjust(width) if v is None else format(v, fmt)

    head = (f"{'case':26s} {'mode':8s} {'start s':>8s} {'stop m':>7s} {'creep m':>7s} "
            f"{'false deg/min':>14s} "
            f"{'turn deg':>9s} {'10 deg s':>9s} {'contact':>8s} {'steps':>6s}")
    lines = [head, "-" * len(head)]
    for r in results:
        lines.append(f"{r.case:26s} {r.mode:8s} {f(r.start_lag_s, '8.2f')} "
                     f"{f(r.stop_overrun_m, '7.3f')} {f(r.creep_m, '7.3f')} "
                     f"{f(r.false_turn, '+14.1f')} "
                     f"{f(r.turn_deg, '+9.1f')} {f(r.turn_first_s, '9.2f')} "
                     f"{f(r.contact_agreement, '8.3f')} {f(r.step_error, '+6d')}")
    return "\n".join(lines)
