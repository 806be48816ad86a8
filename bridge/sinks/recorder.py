"""Records load frames as CSV (the replay input format), flushed as it goes.

Columns: ``t,L0..L7`` (kg after tare; t from the first recorded frame), ``seq,status``, the
headset and controller poses (``head_x..head_qw``, ``lhand_*``, ``rhand_*``: room frame, empty
when not tracked) and ``raw0..raw7`` when the source gives raw HX711 codes. A sidecar
``FILE.meta.json`` (written atomically) holds the format version, source, rate, the
calibration used and the estimator's settings (mode, body height, parameters; a live retune
is listed in ``estimator_changes`` with the frame it came at), so a replay reproduces the live
run.

A write that fails (a full disk) stops the recording, not the bridge: the file is cut back to
its last whole row, the sidecar says why it stopped, one error is logged and counted, and the
other sinks go on. On a full disk the sidecar's atomic rewrite gets no blocks for its new file,
so the last word is written over the old sidecar's own bytes, which keep spaces for it.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
from pathlib import Path
from typing import Any

from bridge import __version__
from bridge.core.atomic import atomic_write_text
from bridge.core.errors import BridgeError
from bridge.core.i18n import _
from bridge.core.layout import SLIPPERS, SensorLayout
from bridge.protocols.csv_formats import POSE_COLUMNS, input_columns, pose_cells
from bridge.sinks.base import Sink, Tick

# 2: the sidecar has the estimator's settings (issue 30)
RECORDING_VERSION = 2
# spaces after the sidecar's JSON: room to say, in place, why a full disk stopped the recording
META_ROOM_BYTES = 1024


class RecordingStopped(BridgeError):
    """A write to the recording failed (a full disk); the recording stopped, the bridge did not."""


def meta_path(csv_path: str | os.PathLike[str]) -> Path:
    p = Path(csv_path)
    return p.with_name(p.name + ".meta.json")


class RecorderSink(Sink):
    name = "recorder"

    def __init__(self, path: str | os.PathLike[str], source_url: str = "",
                 rate_hz: float | None = None, raw: bool = False,
                 calibration: dict[str, Any] | None = None,
                 estimator: dict[str, Any] | None = None,
                 layout: SensorLayout = SLIPPERS) -> None:
        super().__init__()
        self.path = Path(path)
        self.raw = raw
        self.stopped = ""          # why the recording stopped early (a full disk), else ""
        self._kept_bytes = 0       # the file's length up to its last whole row
        self._t0: float | None = None
        self.meta: dict[str, Any] = {
            "format": "slipper-bridge-recording", "version": RECORDING_VERSION,
            "software": f"slipper-bridge {__version__}", "source": source_url,
            "rate_hz": rate_hz, "units": "kg", "calibration": calibration,
            "estimator": estimator, "estimator_changes": [], "frames": 0, "complete": False,
        }
        if layout is not SLIPPERS:      # a slippers' recording says nothing, as before
            self.meta["layout"] = layout.name
        cols = [*input_columns(layout), "seq", "status", *POSE_COLUMNS]
        if raw:
            cols += [f"raw{k}" for k in range(layout.n)]
        header = ",".join(cols) + "\n"
        try:
            self._f = self.path.open("w", newline="", encoding="utf-8")
            try:
                self._f.write(header)
                self._f.flush()
                self._write_meta()
            except BaseException:
                with contextlib.suppress(OSError):
                    self._f.close()
                raise
        except OSError as e:
            raise BridgeError(f"{self.path}: " + _("cannot record there ({reason})").format(
                reason=e.strerror or e)) from None
        self._kept_bytes = len(header.encode("utf-8"))

    def on_calibration(self, calibration: dict[str, Any]) -> None:
        self.meta["calibration"] = calibration
        if not self.stopped:
            # the service calls this outside the sink's guard: a full disk must not reach it
            self._guard(self._update_meta)

    def on_estimator(self, settings: dict[str, Any]) -> None:
        self.meta["estimator_changes"].append({"frame": self.written, **settings})
        if not self.stopped:
            self._guard(self._update_meta)

    def _update_meta(self) -> None:
        try:
            self._write_meta()
        except OSError as e:
            raise self._stop(e) from None

    def _write_meta(self) -> None:
        """The sidecar, atomically, padded with META_ROOM_BYTES of spaces (JSON allows them):
        the room a full disk leaves for the last word (``_write_meta_in_place``)."""
        text = json.dumps(self.meta, indent=2) + "\n"
        atomic_write_text(meta_path(self.path), text + " " * META_ROOM_BYTES + "\n")

    def _write_meta_in_place(self) -> None:
        """The sidecar rewritten over its own bytes, for a full disk, where the atomic write's
        new file gets no blocks: the old sidecar's are already the file's (its padding is the
        room), so no new one is needed. Raises OSError if it does not fit or cannot go."""
        text = (json.dumps(self.meta, indent=2) + "\n").encode("utf-8")
        with open(meta_path(self.path), "r+b") as f:
            size = f.seek(0, os.SEEK_END)
            if len(text) + 1 > size:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            f.seek(0)
            f.write(text + b" " * (size - len(text) - 1) + b"\n")
            f.flush()
            os.fsync(f.fileno())

    def _append(self, text: str) -> None:
        """Write and flush ``text`` (whole rows); a failure stops the recording."""
        try:
            self._f.write(text)
            self._f.flush()
        except OSError as e:
            raise self._stop(e) from None
        self._kept_bytes += len(text.encode("utf-8"))

    def _stop(self, e: OSError) -> RecordingStopped:
        """Stop recording after a failed write: close the file, cut it back to its last whole
        row (a full disk can take half a row), say why in the sidecar. Returns the error to
        raise, which the sink's guard counts and logs once."""
        reason = e.strerror or str(e)
        self.stopped = _("stopped after {frames} frames: {reason}").format(frames=self.written,
                                                                        reason=reason)
        fd = -1
        with contextlib.suppress(OSError, ValueError):
            fd = os.dup(self._f.fileno())
        # closing tries to flush what the disk refused once more; whatever gets through is
        # cut off below with the rest of the half row
        with contextlib.suppress(OSError):
            self._f.close()
        if fd >= 0:
            with contextlib.suppress(OSError):
                os.ftruncate(fd, self._kept_bytes)
            os.close(fd)
        self.meta.update(frames=self.written, complete=False, stopped=reason)
        try:
            self._write_meta()
        except OSError:
            # a full disk: over the sidecar's own bytes (the old one stays if that fails too)
            with contextlib.suppress(OSError):
                self._write_meta_in_place()
        return RecordingStopped(f"{self.path}: " + _(
            "cannot write ({reason}); the recording stopped after {frames} frames, which are "
            "kept, and the bridge goes on without it").format(reason=reason, frames=self.written))

    def write(self, tick: Tick) -> None:
        if not self.stopped:
            super().write(tick)

    def _write(self, tick: Tick) -> None:
        if self._t0 is None:
            self._t0 = tick.frame.t_s
        t = tick.frame.t_s - self._t0
        # repr() round-trips a float exactly: a replay sees the very loads the live run used.
        parts = [repr(t), *(repr(float(v)) for v in tick.loads_kg),
                 str(tick.frame.seq), str(tick.frame.status), *pose_cells(tick.poses)]
        if self.raw:
            parts += [f"{v:.0f}" for v in tick.frame.values]
        self._append(",".join(parts) + "\n")

    def state(self) -> str:
        if self.stopped:
            return f"{self.path.name}: {self.stopped}"
        return _("recording {count} frames to {file}").format(count=self.written,
                                                              file=self.path.name)

    def close(self) -> None:
        if self._f.closed:
            return
        try:
            self._f.flush()
            os.fsync(self._f.fileno())
        except OSError as e:
            raise self._stop(e) from None
        self._f.close()
        self.meta["frames"] = self.written
        self.meta["complete"] = True
        try:
            self._write_meta()
        except OSError:
            self._write_meta_in_place()      # a full disk (see there)
