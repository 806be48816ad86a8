"""``replay://FILE.csv``: a load recording played back as a source (paced in real time).

Options: ``paced`` (default 1), ``speed`` (pacing factor, default 1), ``loop`` (default 0).
The file is validated as it is read; a malformed row ends the replay with the error recorded in
``error`` (the service reports it).
"""

from __future__ import annotations

from collections.abc import Iterator

from bridge.core.errors import ConfigError, CsvFormatError
from bridge.core.frames import LoadFrame
from bridge.core.i18n import _
from bridge.protocols.csv_formats import read_load_csv, recording_layout
from bridge.sources.base import UNIT_KG, IteratorSource, SourceInfo
from bridge.sources.urls import SourceUrl


class ReplaySource(IteratorSource):
    def __init__(self, path: str, paced: bool = True, loop: bool = False,
                 url: str | None = None, **kw: object) -> None:
        self.path = path
        self.loop = loop
        self.layout = recording_layout(path)       # its header's: the slippers' or a board's
        # Read the first row now so a missing or malformed file fails at open, not mid-run.
        first = next(read_load_csv(path), None)
        if first is None:
            raise CsvFormatError(f"{path}: " + _("has a header but no rows"))
        super().__init__(url or f"replay://{path}", self._generate(), paced=paced, **kw)  # type: ignore[arg-type]

    def _generate(self) -> Iterator[LoadFrame]:
        offset = 0.0
        seq = 0
        while True:
            last_t = 0.0
            first_t: float | None = None
            try:
                for row in read_load_csv(self.path):
                    if first_t is None:
                        first_t = row.t_s
                    last_t = row.t_s - first_t
                    yield LoadFrame(t_s=offset + last_t, values=row.loads_kg, seq=seq & 0xFFFF,
                                    status=row.status, poses=row.poses)
                    seq += 1
            except CsvFormatError as e:
                self.error = e
                return
            if not self.loop:
                return
            offset += last_t + 0.01


def describe_replay(url: SourceUrl) -> SourceInfo:
    """A recording: not the user's device, loads in kg, of the device its header names."""
    return SourceInfo(layout=recording_layout(url.target), device=False, unit=UNIT_KG)


def open_replay(url: SourceUrl, **kw: object) -> ReplaySource:
    if not url.target:
        raise ConfigError(f"{url.text}: " + _("give a file, e.g. replay://session.csv"))
    src = ReplaySource(url.target, paced=url.take_bool("paced", True),
                       loop=url.take_bool("loop", False), url=url.text,
                       speed=url.take_float("speed", 1.0, 0.01, 1000.0), **kw)
    url.reject_unused()
    return src
