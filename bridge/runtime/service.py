"""The bridge service: one explicit tick, drain commands -> read source -> estimate -> sinks.

I/O threads (added by later sources and sinks) talk to the tick only through ``commands``.
Without a calibration file the service takes a standing baseline first (StandingBaseline).
"""

from __future__ import annotations

import logging
import queue
import time
from collections import deque
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from bridge.calibration.baseline import BASELINE_S, StandingBaseline
from bridge.core import i18n
from bridge.core.calibration import Calibration
from bridge.core.errors import CalibrationError
from bridge.core.frames import LoadFrame, RigFrame, TrackedPoses
from bridge.core.i18n import _
from bridge.estimator import DEFAULT_MODE, check_mode
from bridge.estimator.base import Estimator
from bridge.estimator.params import DEFAULT_HEIGHT_M, EstimatorParams
from bridge.runtime.cell_log import CellLog
from bridge.runtime.live_calibration import LiveCalibration, check_masses
from bridge.runtime.pipeline import Pipeline
from bridge.runtime.room import RoomAnchor, poll_poses
from bridge.runtime.snapshot import take_status
from bridge.runtime.status import Discovery, ServiceStats, Status
from bridge.runtime.timeline import SourceTimeline
from bridge.sinks.base import Sink, Tick
from bridge.sinks.common import HEAD_ROOT_OFFSET_M
from bridge.sinks.locomotion import LocomotionParams
from bridge.sources.base import UNIT_COUNTS, Source
from bridge.sources.poses import NO_POSES, PoseSource

log = logging.getLogger(__name__)

READ_TIMEOUT_S = 0.1
RATE_WINDOW_S = 1.0
CMD_STOP = "stop"
CMD_PAUSE = "pause"
CMD_RESUME = "resume"
CMD_TOGGLE_PAUSE = "toggle pause"
CMD_RECENTER = "recenter"
RECENTER_COUNTDOWN_S = 3.0
Command = str | Callable[[], None]


class Service:
    def __init__(self, source: Source, sinks: Sequence[Sink] = (),
                 calibration: Calibration | None = None, mode: str = DEFAULT_MODE,
                 params: EstimatorParams | None = None, baseline_s: float = BASELINE_S,
                 height_m: float = DEFAULT_HEIGHT_M,
                 pose_sources: Sequence[PoseSource] = (),
                 auto_recenter: bool = True,
                 head_offset_m: tuple[float, float, float] = HEAD_ROOT_OFFSET_M,
                 allow_uncalibrated: bool = False,
                 param_overrides: dict[str, Any] | None = None,
                 mode_params: dict[str, dict[str, Any]] | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        tared = calibration is not None and calibration.offset_counts is not None
        # Raw HX711 codes mean nothing without a tare. The command line refuses to start; the
        # tray starts anyway (allow_uncalibrated) and waits for a calibration from its menu.
        self.needs_calibration = source.unit == UNIT_COUNTS and not tared
        if self.needs_calibration and not allow_uncalibrated:
            raise CalibrationError(_(
                "{source} gives raw HX711 codes but there is no calibration with a tare; run "
                "'slipper-bridge calibrate'").format(source=source.describe()))
        self.source = source
        self.clock = clock         # the one clock of the tick, its sinks and its snapshot
        self.sinks: list[Sink] = []
        for s in sinks:
            self.add_sink(s)
        # baseline -> cell health -> estimator, the same path a replay takes (runtime/pipeline)
        self.pipeline = Pipeline(
            calibration, mode=mode, params=params, height_m=height_m,
            param_overrides=param_overrides, mode_params=mode_params,
            baseline_s=None if self.needs_calibration else baseline_s, layout=source.layout)
        self.pose_sources = list(pose_sources)
        # where the slippers stand in the room, facing which way (a recentre sets it)
        self.room = RoomAnchor(head_offset_m, auto=auto_recenter)
        self.room_poses = NO_POSES
        # Other threads reach the tick only through this queue: a command name, or a callable
        # run inside the tick (e.g. OSCQuery found VRChat: retarget the sink). A SimpleQueue,
        # whose put is reentrant: Ctrl-C's handler calls ``stop`` in the main thread, which may
        # be inside the tick's own get at that moment. A Queue's lock then deadlocked the stop
        # (a CI run hung 30 s on a Ctrl-C).
        self.commands: queue.SimpleQueue[Command] = queue.SimpleQueue()
        self.paused = False
        self._cell_log = CellLog()
        self.calibrating: LiveCalibration | None = None
        self.last_calibration = ""      # how the last live calibration ended, for the status
        self.last_calibration_ok = False    # ... and whether it ended with a calibration
        # called at the end of every tick, in the tick thread, with ``status``: the tray, the
        # dashboard (each takes the snapshot when it wants one)
        self.observers: list[Callable[[Callable[[], Status]], None]] = []
        # what finds VRChat on the network, if anything (the session sets it)
        self.discovery: Discovery | None = None
        self.tick_no = 0
        # this tick's snapshot, by language: emptied when a tick starts, when it ends (the
        # observers get the finished tick's) and when the service closes
        self._status: dict[str, Status] = {}
        self.stats = ServiceStats()
        self._timeline = SourceTimeline(source.rate_hz, source.describe())
        self._arrivals: deque[float] = deque()
        self._stop = False

    def add_sink(self, sink: Sink) -> None:
        """Feed ``sink`` from the next tick on; it reads the service's clock from now on."""
        sink.use_clock(self.clock)
        self.sinks.append(sink)

    # what the pipeline holds (the status snapshot reads them)
    @property
    def calibration(self) -> Calibration | None:
        return self.pipeline.calibration

    @property
    def estimator(self) -> Estimator | None:
        return self.pipeline.estimator

    @property
    def baseline(self) -> StandingBaseline | None:
        return self.pipeline.baseline if not self.pipeline.ready else None

    @property
    def mode(self) -> str:
        return self.pipeline.mode

    # -- control ------------------------------------------------------------------------------
    def stop(self) -> None:
        """Ask the loop to finish after the current tick (thread-safe)."""
        self.commands.put(CMD_STOP)

    def call_soon(self, fn: Callable[[], None]) -> None:
        """Run ``fn`` inside the tick thread at the next tick (thread-safe)."""
        self.commands.put(fn)

    @property
    def ready(self) -> bool:
        return self.pipeline.ready

    def retune(self, mode: str, param_overrides: dict[str, Any],
               locomotion: LocomotionParams | None = None, estimator: bool = True) -> None:
        """New estimator mode and gains (the config's [estimator] keys) and, optionally, new
        LocomotionParams for every sink that walks the avatar. Thread-safe: applied at the next
        tick. With ``estimator``, the estimator restarts from the user's calibration (its feet
        at rest); a locomotion change alone leaves it as it is."""
        check_mode(mode)

        def apply() -> None:
            before = self.pipeline.settings()
            self.pipeline.retune(mode, param_overrides, rebuild=estimator)
            settings = self.pipeline.settings()
            if settings != before:       # a locomotion change alone is not the estimator's
                for s in self.sinks:
                    s.on_estimator(settings)
            if locomotion is not None:
                for s in self.sinks:
                    s.set_locomotion(locomotion)
            log.info("retuned: %s mode", mode)
        self.call_soon(apply)

    def choose_vrchat(self, name: str) -> bool:
        """Send to the VRChat called ``name`` while it is seen ("": this PC's, else the newest),
        from any thread: the discovery hands a changed target to the tick. False when no
        discovery runs (OSCQuery off, or the target given)."""
        found = self.discovery
        if found is None:
            return False
        found.choose(name)
        return True

    def toggle_pause(self) -> None:
        """Pause the outputs if they run, else resume them (thread-safe: decided in the tick,
        from the service's own state)."""
        self.commands.put(CMD_TOGGLE_PAUSE)

    # -- live calibration (thread-safe) ---------------------------------------------------------
    def calibrate(self, save_to: Path | None, countdown_s: float = 3.0, walk: bool = True,
                  user_mass_kg: float | None = None, cell_mass_kg: float | None = None,
                  names: tuple[str, str] = ("--mass", "--cell-mass")) -> None:
        """Start a guided calibration on this service's own source (the tray's and the
        dashboard's Calibrate), saved to ``save_to`` (None: not saved, simulated slippers);
        the masses as ``calibrate --mass`` and ``--cell-mass`` take them. A mass no
        calibration can use is a ConfigError now, naming it as ``names`` do."""
        self.check_calibration(user_mass_kg, cell_mass_kg, names)
        self.start_calibration(LiveCalibration(self.source, save_to, countdown_s=countdown_s,
                                               walk=walk, user_mass_kg=user_mass_kg,
                                               cell_mass_kg=cell_mass_kg))

    def check_calibration(self, user_mass_kg: float | None, cell_mass_kg: float | None,
                          names: tuple[str, str] = ("--mass", "--cell-mass")) -> None:
        """A ConfigError for masses ``calibrate`` would refuse on this source (any thread)."""
        check_masses(self.source, user_mass_kg, cell_mass_kg, names)

    def start_calibration(self, live: LiveCalibration) -> None:
        """Capture a calibration from the running frames; outputs pause until it ends."""
        def start() -> None:
            if self.calibrating is not None:
                self.calibrating.end()
            self.calibrating = live
            live.begin()
            self.last_calibration, self.last_calibration_ok = "", False
            for s in self.sinks:
                s.pause()
            log.info("calibration started")
        self.call_soon(start)

    def retry_calibration(self) -> None:
        self.call_soon(lambda: self.calibrating.retry() if self.calibrating else None)

    def cancel_calibration(self) -> None:
        def cancel() -> None:
            if self.calibrating is not None:
                self._end_calibration(_("calibration cancelled; the old one is still in use"),
                                      "calibration cancelled; the old one is still in use")
        self.call_soon(cancel)

    def _end_calibration(self, message: str, log_message: str, ok: bool = False) -> None:
        """``message`` for the user (the status), ``log_message`` in English for the log;
        ``ok``: it ended with a calibration in use."""
        assert self.calibrating is not None
        self.calibrating.end()
        self.calibrating = None
        self.last_calibration = message
        self.last_calibration_ok = ok
        log.info("%s", log_message)
        if not self.paused:
            for s in self.sinks:
                s.resume()

    def _feed_calibration(self, frame: LoadFrame) -> None:
        assert self.calibrating is not None
        try:
            cal = self.calibrating.feed(frame)
        except Exception as e:     # e.g. the file cannot be written: say so, keep running
            self._end_calibration(_("calibration failed: {error}").format(error=e),
                                  f"calibration failed: {e}")
            return
        if cal is None:
            return
        self.pipeline.set_calibration(cal)
        self.needs_calibration = False
        for s in self.sinks:
            s.on_calibration(cal.to_json_dict())
        self._end_calibration(*self.calibrating.outcome(), ok=True)

    def _drain_commands(self) -> None:
        while True:
            try:
                cmd = self.commands.get_nowait()
            except queue.Empty:
                return
            if callable(cmd):
                try:
                    cmd()
                except Exception as e:
                    log.error("command %r failed: %s", cmd, e)
            elif cmd == CMD_STOP:
                self._stop = True
            elif cmd in (CMD_PAUSE, CMD_RESUME, CMD_TOGGLE_PAUSE):
                self._set_paused(cmd == CMD_PAUSE or (cmd == CMD_TOGGLE_PAUSE
                                                      and not self.paused))
            elif cmd == CMD_RECENTER:
                self.room.recenter_at = self.clock() + RECENTER_COUNTDOWN_S
            else:
                log.warning("unknown command %r ignored", cmd)

    def _set_paused(self, paused: bool) -> None:
        self.paused = paused
        if paused:
            for s in self.sinks:
                s.pause()
        elif self.calibrating is None:     # a capture keeps them paused till it ends
            for s in self.sinks:
                s.resume()

    # -- the tick -----------------------------------------------------------------------------
    def tick(self) -> bool:
        """Run one tick. Returns False when the service should stop."""
        self.tick_no += 1
        self._status.clear()
        self._drain_commands()
        if self._stop:
            return False
        frame = self.source.read(READ_TIMEOUT_S)
        now = self.clock()
        if frame is None:
            self._update_rate(now)
            # keep the pose sources serviced (SteamVR's quit event must be answered even while
            # the slippers are unplugged)
            self.room_poses = poll_poses(self.pose_sources, None, now)
            for sink in self.sinks:
                sink.idle(now)
            self._notify()
            return not self.source.finished
        self._arrivals.append(now)
        self.stats.last_frame_wall_s = now
        self._update_rate(now)
        self.stats.frames += 1
        frame = self._timeline.place(frame)
        self.stats.time_jumps = self._timeline.jumps
        if self.calibrating is not None:
            self._feed_calibration(frame)
        # the frame's loads in kg, made once: every stage after reads this tuple
        if self.source.unit != UNIT_COUNTS:
            loads = frame.values
        elif self.calibration is not None and self.calibration.offset_counts is not None:
            loads = self.calibration.counts_to_kg(frame.values)
        else:             # raw codes and no calibration yet: nothing to estimate from
            self.stats.ticks += 1
            self._notify()
            return True
        self.stats.last_loads = loads
        self.room_poses = poll_poses(self.pose_sources, frame.poses, now)
        self.room.watch(self.room_poses, now)
        if self.room.due(now):
            self.room.recenter(self.room_poses.head)
            for s in self.sinks:
                s.realign()
        poses = self.room.to_slippers(self.room_poses, self._bad_pose)
        rig = None
        if self.calibrating is not None:
            # the user is stepping off and twisting on request: no estimate, but the cells'
            # health goes on
            self.pipeline.health.update(frame.status)
        else:
            rig = self._estimate(loads, frame.t_s, frame.status, poses)
        # sinks (the recorder) get the poses in the slippers' frame, after any recentre, so a
        # replay of a recording needs no anchor to reproduce the live run
        # nobody on the slippers: no output gets an estimate (the avatar's axes go to 0 and
        # nothing moves); the recorder still gets the loads
        tick = Tick(t_s=frame.t_s, frame=frame, loads_kg=loads,
                    rig=rig if rig is None or rig.occupied else None, wall_s=now,
                    poses=poses, anchor=self.room.pose)
        for sink in self.sinks:
            sink.write(tick)
        self.stats.ticks += 1
        self._notify()
        return True

    def _estimate(self, loads: Sequence[float], t_s: float, status: int,
                  poses: TrackedPoses) -> RigFrame | None:
        """One pipeline step. A failure is a bug, but it must not stop the bridge beside a
        running game: it is logged with its traceback (throttled), counted, and the estimator
        starts afresh from the calibration; the sinks hold their last poses meanwhile."""
        was_ready = self.pipeline.estimator is not None
        try:
            rigs = self.pipeline.step(loads, t_s, status, poses)
        except Exception as e:
            self.stats.estimator_errors += 1
            # a stable first argument: the log's throttle holds back the repeats
            log.exception("the estimator failed (%s); restarting it (%d failures so far)",
                          type(e).__name__, self.stats.estimator_errors)
            self.pipeline.restart()
            rigs = ()
        if not was_ready and self.pipeline.estimator is not None:
            # the standing baseline was taken: the pipeline estimated the rows it held, so the
            # estimator's state (moving average, contacts) is what a replay computes
            cal = self.pipeline.calibration
            assert cal is not None
            log.info("standing baseline taken: %.1f kg in all", sum(cal.standing_kg))
            for s in self.sinks:
                s.on_calibration(cal.to_json_dict())
        self._cell_log.tell(self.pipeline)
        if not rigs:
            return None
        self.stats.last_rig = rigs[-1]
        return rigs[-1]

    def _notify(self) -> None:
        # a snapshot a sink took during the tick (the status line) was taken before the
        # outputs after it wrote: the observers get one of the finished tick
        self._status.clear()
        for fn in self.observers:
            try:
                fn(self.status)
            except Exception as e:   # an observer must never take the tick down
                log.error("status observer failed: %s", e)

    # -- the status snapshot --------------------------------------------------------------------
    def status(self) -> Status:
        """The state after the last tick (runtime/status.py), taken when first asked in a
        tick, once per language. Call it in the tick thread (an observer, a sink) or after
        the run; other threads read a snapshot an observer kept."""
        lang = i18n.current()      # a dashboard page's, inside i18n.speaking
        snap = self._status.get(lang)
        if snap is None:
            snap = self._status[lang] = take_status(self)
        return snap

    def recenter(self, countdown_s: float = RECENTER_COUNTDOWN_S) -> None:
        """Align the slippers' heading and origin with the headset after a countdown (the user
        looks straight ahead). Thread-safe."""
        self.call_soon(lambda: setattr(self.room, "recenter_at", self.clock() + countdown_s))

    def _bad_pose(self) -> None:
        self.stats.bad_poses += 1

    def _update_rate(self, now: float) -> None:
        while self._arrivals and now - self._arrivals[0] > RATE_WINDOW_S:
            self._arrivals.popleft()
        self.stats.rate_in_hz = len(self._arrivals) / RATE_WINDOW_S

    def run(self, seconds: float | None = None) -> None:
        """Tick until stopped, the source ends, or ``seconds`` of wall time have passed."""
        start = self.clock()
        self.stats.started_wall_s = start
        try:
            while self.tick():
                if seconds is not None and self.clock() - start >= seconds:
                    break
        finally:
            self.close()

    def close(self) -> None:
        self._status.clear()           # a status asked for after this says how it all ended
        for sink in self.sinks:
            try:
                sink.close()
            except Exception as e:
                log.error("%s: close failed: %s", sink.name, e)
        for src in self.pose_sources:
            try:
                src.close()
            except Exception as e:
                log.error("%s: close failed: %s", src.name, e)
        self.source.close()
