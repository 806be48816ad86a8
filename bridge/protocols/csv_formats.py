"""The load-recording and estimate CSV formats (docs/formats.md). Other tools depend on them.

Input (recordings, ``replay`` input): header ``t,L0,...,L7``; t in seconds, strictly increasing;
loads in kg after tare. Optional pose columns: for each of ``head``, ``lhand``, ``rhand`` the
seven columns ``P_x,P_y,P_z,P_qx,P_qy,P_qz,P_qw`` (room frame, internal axes, metres and a unit
quaternion); empty cells mean "not tracked in this row". Other columns are ignored.
Output (``replay --out``): one row per input row, columns ``OUTPUT_COLUMNS`` then extras.
"""

from __future__ import annotations

import csv
import logging
import math
import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from bridge.core.errors import CsvFormatError
from bridge.core.frames import RigFrame, TrackedPoses
from bridge.core.geometry import Pose, quat_normalize
from bridge.core.i18n import _
from bridge.core.layout import LAYOUTS, SLIPPERS, SensorLayout

log = logging.getLogger(__name__)



def input_columns(layout: SensorLayout) -> tuple[str, ...]:
    """A recording's time and load columns for a device of ``layout``: t, then its cells."""
    return ("t", *layout.names)


INPUT_COLUMNS: tuple[str, ...] = input_columns(SLIPPERS)


def header_layout(names: Sequence[str]) -> SensorLayout:
    """The device a recording's header names: the layout whose cells are all columns of it
    (the slippers' when none is: the reader then names the columns it misses)."""
    for layout in LAYOUTS.values():
        if all(c in names for c in layout.names):
            return layout
    return SLIPPERS


def recording_layout(path: str | os.PathLike[str]) -> SensorLayout:
    """The layout of the recording at ``path`` from its header alone (the slippers' for a
    file that cannot be read: reading it says why)."""
    try:
        with Path(path).open(newline="", encoding="utf-8-sig") as f:
            header = next(csv.reader(f), [])
    except (OSError, csv.Error, UnicodeDecodeError):
        return SLIPPERS
    return header_layout([h.strip() for h in header])
POSE_PARTS: tuple[tuple[str, str], ...] = (("head", "head"), ("lhand", "left_hand"),
                                            ("rhand", "right_hand"))
POSE_FIELDS = ("x", "y", "z", "qx", "qy", "qz", "qw")
POSE_COLUMNS: tuple[str, ...] = tuple(f"{p}_{f}" for p, _part in POSE_PARTS for f in POSE_FIELDS)
OUTPUT_COLUMNS: tuple[str, ...] = (
    "t", "contact_r", "contact_l",
    "waist_x", "waist_y", "waist_z", "waist_yaw",
    "rfoot_x", "rfoot_y", "rfoot_z", "rfoot_yaw",
    "lfoot_x", "lfoot_y", "lfoot_z", "lfoot_yaw",
    "final_rot",
)
OUTPUT_EXTRA_COLUMNS: tuple[str, ...] = (
    "heading", "phase", "cog_x", "cog_y", "cog_z",
    "rcog_x", "rcog_y", "rcog_z", "lcog_x", "lcog_y", "lcog_z",
    # head and hand rigs (paper 3.2, 3.3), world frame; from the rest pose when not tracked
    "head_x", "head_y", "head_z", "head_yaw", "lhand_x", "lhand_y", "lhand_z",
    "rhand_x", "rhand_y", "rhand_z", "tracked",
)


@dataclass(frozen=True, slots=True)
class LoadRow:
    line: int
    t_s: float
    loads_kg: tuple[float, ...]
    poses: TrackedPoses | None = None
    status: int = 0          # the recorded status bits (runtime/cell_health.py); 0: no column


def read_load_csv(path: str | os.PathLike[str]) -> Iterator[LoadRow]:
    """Stream the rows of a load recording, validating as it goes.

    Raises CsvFormatError naming the file and line for a missing column, a value that is not a
    finite number, a short row, or a time that does not increase. A bad *last* row is what a
    recording cut by a crash or a pulled cable ends with: the rows before it are given, with
    one warning, instead of refusing the whole file.
    """
    p = Path(path)
    try:
        # utf-8-sig: a spreadsheet's byte-order mark must not hide the 't' column
        f = p.open(newline="", encoding="utf-8-sig")
    except FileNotFoundError:
        raise CsvFormatError(f"{p}: " + _("no such file")) from None
    except IsADirectoryError:
        raise CsvFormatError(f"{p}: " + _("is a folder, not a CSV file")) from None
    except OSError as e:
        raise CsvFormatError(f"{p}: " + _("cannot open ({reason})").format(reason=e.strerror)
                             ) from None
    with f:
        reader = csv.reader(f)
        try:
            header = next(reader)
        except StopIteration:
            raise CsvFormatError(f"{p}: " + _("the file is empty (expected a header {header})")
                                 .format(header=",".join(INPUT_COLUMNS))) from None
        except (csv.Error, UnicodeDecodeError) as e:
            raise CsvFormatError(f"{p}:1: " + _("unreadable header ({reason})").format(reason=e)
                                 ) from None
        names = [h.strip() for h in header]
        columns = input_columns(header_layout(names))
        idx = []
        for col in columns:
            if names.count(col) > 1:
                raise CsvFormatError(f"{p}:1: " + _("column {column} appears {count} times").format(
                    column=repr(col), count=names.count(col)))
            if col not in names:
                raise CsvFormatError(f"{p}:1: " + _("missing column {column} (the header needs "
                                                    "{header})").format(
                    column=repr(col), header=",".join(columns)))
            idx.append(names.index(col))
        pose_idx = {part: [names.index(f"{prefix}_{f}") for f in POSE_FIELDS]
                    for prefix, part in POSE_PARTS
                    if all(f"{prefix}_{f}" in names for f in POSE_FIELDS)}
        status_idx = names.index("status") if "status" in names else None
        need = max(idx) + 1
        prev_t: float | None = None
        line = 1
        while True:
            try:
                row = next(reader)
            except StopIteration:
                return
            except (csv.Error, UnicodeDecodeError) as e:
                if _at_end(reader):
                    _cut_warning(p, line + 1, f"unreadable ({e})")
                    return
                raise CsvFormatError(f"{p}:{line + 1}: " + _("unreadable row ({reason})").format(
                    reason=e)) from None
            line = reader.line_num
            if not row or all(not c.strip() for c in row):
                continue
            try:
                parsed = _parse_row(p, line, row, columns, idx, need, prev_t, pose_idx,
                                    status_idx)
            except CsvFormatError as e:
                if _at_end(reader):
                    _cut_warning(p, line, str(e).split(": ", 2)[-1])
                    return
                raise
            prev_t = parsed.t_s
            yield parsed


def _at_end(reader: Iterator[list[str]]) -> bool:
    """Whether nothing but blank lines follows (it reads on: call it only before raising)."""
    return all(not (row and any(c.strip() for c in row)) for row in reader)


def _cut_warning(p: Path, line: int, what: str) -> None:
    log.warning("%s:%d: the last row is cut short (%s): a recording stopped by a crash or "
                "a pulled cable? Replaying the rows before it", p, line, what)


def _parse_row(p: Path, line: int, row: list[str], columns: Sequence[str], idx: list[int],
               need: int, prev_t: float | None, pose_idx: dict[str, list[int]],
               status_idx: int | None) -> LoadRow:
    if len(row) < need:
        raise CsvFormatError(f"{p}:{line}: " + _(
            "the row has {fields} fields, the header asks for at least {need}").format(
                fields=len(row), need=need))
    vals = []
    for col, i in zip(columns, idx, strict=True):
        cell = row[i].strip()
        try:
            v = float(cell)
        except ValueError:
            raise CsvFormatError(f"{p}:{line}: " + _("{column} is {cell}, not a number").format(
                column=col, cell=repr(cell))) from None
        if not math.isfinite(v):
            raise CsvFormatError(f"{p}:{line}: " + _(
                "{column} is {cell}, not a finite number").format(column=col, cell=repr(cell)))
        vals.append(v)
    t = vals[0]
    if prev_t is not None and t <= prev_t:
        raise CsvFormatError(f"{p}:{line}: " + _(
            "time {t:g} s does not increase (the row before is at {before:g} s)").format(
                t=t, before=prev_t))
    poses = _row_poses(p, line, row, pose_idx) if pose_idx else None
    status = 0
    if status_idx is not None and status_idx < len(row) and row[status_idx].strip():
        cell = row[status_idx].strip()
        try:
            status = int(cell)
        except ValueError:
            raise CsvFormatError(f"{p}:{line}: " + _("status is {cell}, not a whole number")
                                 .format(cell=repr(cell))) from None
        if not 0 <= status < 1 << 24:
            raise CsvFormatError(f"{p}:{line}: " + _("status {status} is outside 0..2^24-1").format(
                status=status))
    return LoadRow(line, t, tuple(vals[1:]), poses, status)


def _row_poses(p: Path, line: int, row: list[str],
               pose_idx: dict[str, list[int]]) -> TrackedPoses:
    parts: dict[str, Pose | None] = {}
    for part, cols in pose_idx.items():
        cells = [row[i].strip() if i < len(row) else "" for i in cols]
        if not any(cells):
            parts[part] = None
            continue
        try:
            v = [float(c) for c in cells]
        except ValueError:
            raise CsvFormatError(f"{p}:{line}: " + _(
                "the {part} pose needs seven numbers (or seven empty cells)").format(part=part)
            ) from None
        if not all(math.isfinite(x) for x in v):
            raise CsvFormatError(f"{p}:{line}: " + _(
                "the {part} pose has a value that is not finite").format(part=part))
        try:
            q = quat_normalize((v[3], v[4], v[5], v[6]))
        except ValueError:
            raise CsvFormatError(f"{p}:{line}: " + _(
                "the {part} rotation is a zero-length quaternion").format(part=part)) from None
        parts[part] = Pose((v[0], v[1], v[2]), q)
    return TrackedPoses(parts.get("head"), parts.get("left_hand"), parts.get("right_hand"))


def pose_cells(poses: TrackedPoses | None) -> list[str]:
    """The POSE_COLUMNS cells of a row (empty where a part is not tracked)."""
    out: list[str] = []
    for _prefix, part in POSE_PARTS:
        pose = getattr(poses, part) if poses is not None else None
        if pose is None:
            out += [""] * len(POSE_FIELDS)
        else:
            out += [repr(float(v)) for v in (*pose.position, *pose.rotation)]
    return out


def _f(v: float, nd: int) -> str:
    return f"{v:.{nd}f}"


def output_row(r: RigFrame) -> list[str]:
    """One OUTPUT_COLUMNS + OUTPUT_EXTRA_COLUMNS row for an estimate (metres, degrees)."""
    w, rf, lf = r.waist.position, r.rfoot.position, r.lfoot.position
    return [
        _f(r.t_s, 6), "1" if r.contact_r else "0", "1" if r.contact_l else "0",
        _f(w[0], 5), _f(w[1], 5), _f(w[2], 5), _f(r.waist_yaw_deg, 3),
        _f(rf[0], 5), _f(rf[1], 5), _f(rf[2], 5), _f(r.rfoot_yaw_deg, 3),
        _f(lf[0], 5), _f(lf[1], 5), _f(lf[2], 5), _f(r.lfoot_yaw_deg, 3),
        _f(r.final_rot_deg, 3),
        _f(r.heading_deg, 3), r.phase,
        *(_f(v, 5) for v in (*r.cog_all, *r.cog_r, *r.cog_l)),
        *_rig_cells(r),
    ]


def _rig_cells(r: RigFrame) -> list[str]:
    m = r.measured
    out = []
    if r.head is not None:
        out += [_f(v, 5) for v in r.head.position] + [_f(r.head.yaw_deg, 3)]
    else:
        out += [""] * 4
    for hand in (r.left_hand, r.right_hand):
        out += [_f(v, 5) for v in hand.position] if hand is not None else [""] * 3
    tracked = "".join(c for c, p in (("h", m and m.head), ("l", m and m.left_hand),
                                     ("r", m and m.right_hand)) if p is not None)
    return [*out, tracked or "-"]
