"""The bridge's state after a tick, as one frozen snapshot: what the terminal's status line,
the tray, health and the dashboard read.

The service takes it (``Service.status()``) when a reader first asks, once per tick and
language, so a tick that nobody reads costs nothing, and every reader of the same tick shares
it. Its words (the outputs' states, the calibration's instruction) are in the language the
asking thread speaks (``i18n.current()``): the dashboard builds each page's inside
``i18n.speaking``. The observers at the tick's end get the finished tick's; a sink that asks
during the tick (the terminal's status line) sees it before the outputs after it wrote.
A snapshot holds values and finished texts only, never a live part of the service, so a
reader in another thread (the tray's menu, the dashboard's HTTP threads) sees one consistent
tick, and no reader needs to know how the service is built.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from bridge.calibration.capture import CaptureStatus
from bridge.core.frames import RigFrame
from bridge.core.layout import SensorLayout
from bridge.net.vrchat_browser import FoundVRChat
from bridge.sinks.locomotion import Axes


class Discovery(Protocol):
    """What found the outputs' targets on the network (net/vrchat_browser.VRChatBrowser): the ones
    it sees, and the user's choice among them."""

    prefer: str

    def targets(self) -> tuple[FoundVRChat, ...]: ...

    def choose(self, name: str) -> None: ...


@dataclass(frozen=True)
class OutputStatus:
    """One output (the sinks that are one: ``Sink.is_output``)."""

    name: str
    state: str                 # a few words: "1234 out, 2 errors"
    health: str                # sinks.base.HEALTH_*
    paused: bool
    axes: Axes | None = None   # the /input axes it sent last (an output that walks the avatar)


@dataclass(frozen=True)
class BaselineStatus:
    """The standing baseline while it is being taken."""

    progress: float            # 0..1 of its window
    seconds: float             # the window
    problem: str | None        # why a window was dropped ("stand still"), or None


@dataclass(frozen=True)
class CalibrationRun:
    """A guided calibration running live (the tray's and the dashboard's Calibrate)."""

    status: CaptureStatus      # its instruction in the snapshot's language
    steps: tuple[str, ...]
    failed: bool

    def line(self) -> str:
        return self.status.line()


@dataclass(frozen=True)
class Status:
    tick: int                          # the service's tick count when taken
    wall_s: float                      # the service's clock when taken
    # the source
    device: str                        # Source.describe()
    activity: str | None               # what a simulated user is doing
    link: str                          # the device link's state in a few words ("" if none)
    state_reason: str                  # why the link is in that state ("unplugged")
    device_ok: bool
    finished: bool
    error: Exception | None            # why a finite source ended early
    dropped_frames: int
    bad_frames: int
    crc_errors: int
    # the ticks
    frames: int
    rate_in_hz: float
    last_frame_wall_s: float | None
    loads_kg: tuple[float, ...] | None     # the last frame's, one per cell of ``layout``
    layout: SensorLayout                   # the source's cells (core/layout.py)
    rig: RigFrame | None                   # the last estimate
    # the estimate
    mode: str
    ready: bool                        # an estimator runs
    needs_calibration: bool            # raw codes and no tare: Calibrate first
    standing_kg: tuple[float, ...] | None
    baseline: BaselineStatus | None    # while it is being taken
    cells: str                         # which cells are estimated from the others ("" if none)
    occupied: bool                     # somebody stands on the slippers (runtime/load_checks)
    missing: str                       # what the mode lacks in the calibration, and its cost
    paused: bool
    recenter_in_s: float | None        # a recentre counting down
    calibrating: CalibrationRun | None
    last_calibration: str              # how the last live calibration ended
    last_calibration_ok: bool
    # the other parts
    poses: tuple[tuple[str, str], ...]     # (pose source, its state) for those with one
    outputs: tuple[OutputStatus, ...]
    # the VRChats discovery sees, and the user's choice ("": this PC's, else the newest);
    # None: no discovery runs (OSCQuery off, or the target given)
    vrchats: tuple[FoundVRChat, ...] = ()
    vrchat_prefer: str | None = None

    def axes(self) -> tuple[str, Axes] | None:
        """The first output's /input axes, and its name (None: no output walks the avatar)."""
        for o in self.outputs:
            if o.axes is not None:
                return o.name, o.axes
        return None


@dataclass
class ServiceStats:
    """What the service counted, frame by frame (the snapshot reads it)."""

    ticks: int = 0
    frames: int = 0
    rate_in_hz: float = 0.0
    last_rig: RigFrame | None = None
    last_loads: tuple[float, ...] | None = None   # kg, the last frame's (dashboard)
    started_wall_s: float = 0.0
    last_frame_wall_s: float | None = None
    time_jumps: int = 0          # frames whose source time went backwards (re-timed)
    estimator_errors: int = 0    # estimator steps that raised (logged; estimator restarted)
    bad_poses: int = 0           # headset/controller poses dropped as invalid
