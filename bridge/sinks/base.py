"""The Sink role: consumes one Tick per service tick.

The base owns the shared work: an optional rate limit, error counting and throttled logging, so
one failing sink never stops the tick or the other sinks. A backend fills in ``_write``.
"""

from __future__ import annotations

import logging
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from bridge.core.frames import LoadFrame, RigFrame, TrackedPoses
from bridge.core.geometry import Pose
from bridge.core.i18n import _
from bridge.sinks.common import BodyPoses, grounded_body, lift, to_room
from bridge.sinks.locomotion import Axes, LocomotionParams

log = logging.getLogger(__name__)

ERROR_LOG_INTERVAL_S = 5.0
RATE_WINDOW_S = 1.0
HEALTH_WINDOW_S = 3.0   # an error this recent still colours the sink's health
REFUSED_RECENT_S = 1.0  # a refused send this recent: nobody listens at the target now
# after a refusal, datagrams that must go out unrefused before the receiver counts as back (a
# refusal shows at a later send; a sink that sends nothing for a while learns nothing)
CONFIRM_SENDS = 2

HEALTH_OK = "ok"
HEALTH_NO_RECEIVER = "no receiver"
HEALTH_ERROR = "error"


# Tick's memo keys: the bodies by name, the trackers by (height, travelled), the room's by
# (_ROOM, height); distinct types, so no height can equal another key (0.0 == False)
_IN_PLACE, _TRAVELLED, _ROOM = "body", "travelled body", "room"


@dataclass(frozen=True, slots=True)
class Tick:
    """Everything one tick produced. ``rig`` is None while the estimator is not ready yet.

    ``body``, ``travelled_body``, ``trackers`` and ``room_trackers`` are the estimate's hip and
    feet in the forms the sinks send, each computed once, when a sink first asks, and shared by
    every sink of the tick (treat what they return as read-only)."""

    t_s: float
    frame: LoadFrame
    loads_kg: tuple[float, ...]
    rig: RigFrame | None
    # the service's clock (monotonic, s) when the frame was read: every sink's "now" for this
    # tick, so that no sink reads a clock of its own while it writes
    wall_s: float
    poses: TrackedPoses | None = None   # headset/controllers as measured, slipper frame
    anchor: Pose | None = None          # where the slippers' frame stands in the room
    # what the sinks asked for so far (a plain dict, not functools.cached_property: on Python
    # 3.11 that takes a lock, which measured as a few per cent of the tick with three tracker
    # sinks; docs/performance.md)
    _memo: dict[Any, Any] = field(default_factory=dict, init=False, repr=False, compare=False)

    @property
    def body(self) -> BodyPoses | None:
        """The hip and the feet with the travel taken out (the user's real place)."""
        return self._body(False)

    @property
    def travelled_body(self) -> BodyPoses | None:
        """The hip and the feet where the avatar has walked."""
        return self._body(True)

    def _body(self, travelled: bool) -> BodyPoses | None:
        rig = self.rig
        if rig is None:
            return None
        key = _TRAVELLED if travelled else _IN_PLACE
        out = self._memo.get(key)
        if out is None:
            out = self._memo[key] = grounded_body(rig, in_place=not travelled)
        return out

    def trackers(self, foot_height_m: float, travelled: bool = False
                 ) -> dict[str, Pose] | None:
        """By role, the hip and the feet lifted to a foot tracker's height, in place (or
        travelled)."""
        memo = self._memo
        key = (foot_height_m, travelled)
        out = memo.get(key)
        if out is None:
            body = self._body(travelled)
            if body is None:
                return None
            out = memo[key] = {"hip": body.hip, "left_foot": lift(body.left_foot, foot_height_m),
                               "right_foot": lift(body.right_foot, foot_height_m)}
        return out

    def room_trackers(self, foot_height_m: float) -> dict[str, Pose] | None:
        """The in-place trackers in the room (``anchor`` applied): what the SteamVR and VMC
        trackers send."""
        memo = self._memo
        key = (_ROOM, foot_height_m)
        out = memo.get(key)
        if out is None:
            trackers = self.trackers(foot_height_m)
            if trackers is None:
                return None
            out = memo[key] = to_room(self.anchor, trackers)
        return out


class Sink:
    """Base of every sink. Backends override ``_write`` and, if they need them, the hooks
    ``_idle`` (no frame arrived this tick), ``_pause``/``_resume`` and ``close``."""

    name = "sink"
    receiver_hint = ""     # what to check when nobody listens, e.g. "is VRChat running?"
    # an output whose state the status, the tray and the dashboard list (the terminal's own
    # status line is not one)
    is_output = True
    # the /input axes this sink sent last, for the dashboard (None: it moves no avatar)
    axes: Axes | None = None

    def __init__(self, rate_hz: float | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.rate_hz = rate_hz
        self._clock = clock
        self._next_t: float | None = None
        self.written = 0
        self.errors = 0
        self.last_error: str | None = None
        self.last_error_t: float | None = None
        self.last_error_refused = False   # the last failed send was refused: no receiver
        self.refused = 0                  # sends refused: nobody listens (not an error)
        self.refused_t: float | None = None
        self._last_log_t: float | None = None
        self._suppressed = 0
        self.paused = False
        self._out_times: deque[float] = deque()
        self._sent_at_refusal = 0

    def use_clock(self, clock: Callable[[], float]) -> None:
        """The clock of the service that runs this sink: the one its status and health read
        between ticks (a tick's own time comes with it: ``Tick.wall_s``, ``idle(now)``)."""
        self._clock = clock

    @property
    def target(self) -> str:
        """Where it sends, "host:port" ("" for a sink that sends nowhere)."""
        return ""

    @property
    def held(self) -> int:
        """Values replaced by the last valid one because they could not be sent (NaN)."""
        return 0

    @property
    def rate_out_hz(self) -> float:
        """Successful writes per second over the last second of wall time."""
        self._trim(self._clock())
        return len(self._out_times) / RATE_WINDOW_S

    def _trim(self, now: float) -> None:
        q = self._out_times
        while q and now - q[0] > RATE_WINDOW_S:
            q.popleft()

    def write(self, tick: Tick) -> None:
        """Rate-limit, then hand the tick to the backend; errors are counted and logged."""
        if self.paused:
            return
        if self.rate_hz:
            if self._next_t is not None and tick.t_s < self._next_t:
                return
            period = 1.0 / self.rate_hz
            self._next_t = tick.t_s + period if self._next_t is None else max(
                self._next_t + period, tick.t_s - period)
        try:                                # _guard's try, inlined on the tick's path
            self._write(tick)
        except Exception as e:
            self._failed(e)
        else:
            self.written += 1
            now = tick.wall_s
            self._out_times.append(now)
            # trimmed here too, not only when someone reads the rate: a run that nobody watches
            # (no status line, no tray) grew by 32 bytes per write, 46 MB an hour with 4 sinks
            self._trim(now)

    def idle(self, now: float) -> None:
        """Called when a tick had no new frame (source stalled or slow); ``now`` is the
        service's clock."""
        self._guard(self._idle, now)

    def pause(self) -> None:
        if not self.paused:
            self.paused = True
            self._guard(self._pause)

    def resume(self) -> None:
        if self.paused:
            self.paused = False
            self._guard(self._resume)

    def _guard(self, fn: Callable[..., None], *args: object) -> bool:
        try:
            fn(*args)
            return True
        except Exception as e:
            self._failed(e)
            return False

    def _failed(self, e: Exception) -> None:
        """Count and log a failed call of the backend; it never takes the tick down."""
        if isinstance(e, ConnectionError):
            # refused / reset (Windows reports a closed UDP port as a reset): nobody listens,
            # which is where a user starts (VRChat not running yet), not a fault of ours
            now = self._clock()
            if self.refused_t is None or now - self.refused_t > HEALTH_WINDOW_S:
                log.info("%s: nothing listens on %s%s", self.name,
                         self.target or "its target",
                         f" ({self.receiver_hint})" if self.receiver_hint else "")
            self.refused += 1
            self.refused_t = now
            self._sent_at_refusal = self.datagrams_sent() or 0
            self.last_error_refused = True
            return
        self.errors += 1
        self.last_error = f"{type(e).__name__}: {e}"
        self.last_error_t = self._clock()
        self.last_error_refused = False
        self._log_error(self._clock())

    def _idle(self, now: float) -> None:
        pass

    def on_calibration(self, calibration: dict[str, Any]) -> None:
        """The service took a standing baseline (live runs without a calibration file)."""

    def on_estimator(self, settings: dict[str, Any]) -> None:
        """The estimator was retuned live (``Pipeline.settings()``: mode, height, parameters)."""

    def _pause(self) -> None:
        pass

    def _resume(self) -> None:
        pass

    def _log_error(self, t_s: float) -> None:
        if self._last_log_t is None or t_s - self._last_log_t >= ERROR_LOG_INTERVAL_S:
            extra = f" ({self._suppressed} more since the last report)" if self._suppressed else ""
            log.error("%s: %s%s", self.name, self.last_error, extra)
            self._last_log_t = t_s
            self._suppressed = 0
        else:
            self._suppressed += 1

    def _write(self, tick: Tick) -> None:
        raise NotImplementedError

    def datagrams_sent(self) -> int | None:
        """How many datagrams the kernel took from this sink (None: it sends none)."""
        return None

    def health(self) -> str:
        """HEALTH_OK, HEALTH_NO_RECEIVER (sends refused lately) or HEALTH_ERROR (other errors
        lately), for the tray's icon."""
        now = self._clock()
        t = self.last_error_t
        if t is not None and now - t <= HEALTH_WINDOW_S:
            return HEALTH_ERROR
        if self.refused_t is not None:
            if now - self.refused_t <= HEALTH_WINDOW_S:
                return HEALTH_NO_RECEIVER
            # quiet since (standing still, no trackers: nothing to send) is not an answer
            sent = self.datagrams_sent()
            if sent is not None and sent - self._sent_at_refusal < CONFIRM_SENDS:
                return HEALTH_NO_RECEIVER
        return HEALTH_OK

    def refused_lately(self) -> bool:
        """A send was refused (nobody listens at the target) within REFUSED_RECENT_S."""
        t = self.refused_t
        return t is not None and self._clock() - t <= REFUSED_RECENT_S

    def no_receiver(self) -> str:
        """"nothing listens on HOST:PORT (hint)" while sends are refused, else ""."""
        if not self.refused_lately():
            return ""
        target = self.target or _("its target")
        if self.receiver_hint:
            return _("nothing listens on {target} ({hint})").format(target=target,
                                                                     hint=_(self.receiver_hint))
        return _("nothing listens on {target}").format(target=target)

    def counts_note(self) -> str:
        """", N errors, M held" for the status line (empty when all is well)."""
        held = self.held
        missing = self.no_receiver()
        return ((", " + _("{count} errors").format(count=self.errors) if self.errors else "")
                + (", " + _("{count} held").format(count=held) if held else "")
                + (f"; {missing}" if missing else ""))

    def state(self) -> str:
        """A few words for the status line."""
        out = _("{count} out").format(count=self.written)
        return out + (", " + _("{count} errors").format(count=self.errors) if self.errors else "")

    def set_locomotion(self, params: LocomotionParams) -> None:
        """Take new locomotion settings (live tuning); a sink that moves no avatar has none."""

    def retarget(self, host: str, port: int, note: str = "") -> None:
        """Send to ``host:port`` from now on; ``note`` says how it was found. A sink whose kind
        finds its target by discovery (``SinkKind.finds``) implements it."""
        raise NotImplementedError(f"{self.name} cannot change where it sends")

    def realign(self) -> None:
        """The user recentred on the headset: forget what was aligned to the old centre."""

    def close(self) -> None:
        """Flush and release. Safe to call twice."""
