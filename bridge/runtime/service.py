"""The bridge service: one explicit tick, drain commands -> read source -> estimate -> sinks.

I/O threads (added by later sources and sinks) talk to the tick only through ``commands``.
Without a calibration file the service takes a standing baseline first (StandingBaseline).
"""

from __future__ import annotations

import dataclasses
import logging
import queue
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bridge.calibration.baseline import BASELINE_S, StandingBaseline
from bridge.calibration.capture import PHASE_DONE
from bridge.core import i18n
from bridge.core.calibration import Calibration
from bridge.core.errors import CalibrationError
from bridge.core.frames import LoadFrame, RigFrame, TrackedPoses
from bridge.core.geometry import Pose, checked_pose
from bridge.core.i18n import _
from bridge.estimator import DEFAULT_MODE, ESTIMATORS, check_mode
from bridge.estimator.base import Estimator
from bridge.estimator.params import DEFAULT_HEIGHT_M, EstimatorParams
from bridge.runtime.live_calibration import LiveCalibration
from bridge.runtime.pipeline import Pipeline
from bridge.runtime.status import (
    BaselineStatus,
    CalibrationRun,
    Discovery,
    OutputStatus,
    Status,
)
from bridge.sinks.base import Sink, Tick
from bridge.sinks.common import HEAD_ROOT_OFFSET_M
from bridge.sinks.locomotion import LocomotionParams
from bridge.sources.base import UNIT_COUNTS, Source
from bridge.sources.poses import NO_POSES, PoseSource, merge

log = logging.getLogger(__name__)

READ_TIMEOUT_S = 0.1
NOMINAL_DT_S = 0.0125          # a source that does not say its rate: the firmware's 80 Hz
RATE_WINDOW_S = 1.0
CMD_STOP = "stop"
CMD_PAUSE = "pause"
CMD_RESUME = "resume"
CMD_TOGGLE_PAUSE = "toggle pause"
CMD_RECENTER = "recenter"
RECENTER_COUNTDOWN_S = 3.0
# A headset that appears (first pose, or back after this long) recentres at once: the slippers'
# origin goes under the head and their forward along the headset's yaw.
AUTO_RECENTER_AFTER_S = 2.0
Command = str | Callable[[], None]


@dataclass
class ServiceStats:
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
        self.sinks = list(sinks)
        # baseline -> cell health -> estimator, the same path a replay takes (runtime/pipeline)
        self.pipeline = Pipeline(
            calibration, mode=mode, params=params, height_m=height_m,
            param_overrides=param_overrides, mode_params=mode_params,
            baseline_s=None if self.needs_calibration else baseline_s)
        self.pose_sources = list(pose_sources)
        # Where the slippers' origin stands in the room, facing which way (a recentre sets it).
        self.anchor = Pose()
        self._anchor_inv = Pose()
        self.recenter_at: float | None = None
        self.last_recenter: str = ""
        self.room_poses = NO_POSES
        self.auto_recenter = auto_recenter
        self._head_offset = Pose(tuple(float(v) for v in head_offset_m))  # type: ignore[arg-type]
        self._head_last_seen: float | None = None
        # Other threads reach the tick only through this queue: a command name, or a callable
        # run inside the tick (e.g. OSCQuery found VRChat: retarget the sink). A SimpleQueue,
        # whose put is reentrant: Ctrl-C's handler calls ``stop`` in the main thread, which may
        # be inside the tick's own get at that moment. A Queue's lock then deadlocked the stop
        # (a CI run hung 30 s on a Ctrl-C).
        self.commands: queue.SimpleQueue[Command] = queue.SimpleQueue()
        self.paused = False
        self._cell_reasons: dict[int, str] = {}   # what was last logged of the load checks
        self._occupied = True
        self.calibrating: LiveCalibration | None = None
        self.last_calibration = ""      # how the last live calibration ended, for the status
        self.last_calibration_ok = False    # ... and whether it ended with a calibration
        # called at the end of every tick, in the tick thread, with ``status``: the tray, the
        # dashboard (each takes the snapshot when it wants one)
        self.observers: list[Callable[[Callable[[], Status]], None]] = []
        # what finds VRChat on the network, if anything (the session sets it)
        self.discovery: Discovery | None = None
        self._tick_no = 0
        # this tick's snapshot, by language: emptied when a tick starts, when it ends (the
        # observers get the finished tick's) and when the service closes
        self._status: dict[str, Status] = {}
        self.stats = ServiceStats()
        self._t_offset = 0.0                 # added to source time after a jump back
        self._t_last: float | None = None
        self._clock = clock
        self._arrivals: deque[float] = deque()
        self._stop = False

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
    def calibrate(self, save_to: Path | None, countdown_s: float = 3.0,
                  walk: bool = True) -> None:
        """Start a guided calibration on this service's own source (the tray's and the
        dashboard's Calibrate), saved to ``save_to`` (None: not saved, simulated slippers)."""
        self.start_calibration(LiveCalibration(self.source, save_to, countdown_s=countdown_s,
                                               walk=walk))

    def start_calibration(self, live: LiveCalibration) -> None:
        """Capture a calibration from the running frames; outputs pause until it ends."""
        def start() -> None:
            if self.calibrating is not None:
                self.calibrating.end()
            self.calibrating = live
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
        live = self.calibrating
        self.pipeline.set_calibration(cal)
        self.needs_calibration = False
        for s in self.sinks:
            s.on_calibration(cal.to_json_dict())
        kg = sum(cal.standing_kg)
        if live.saved_to is not None:
            self._end_calibration(
                _("calibration complete: {kg:.1f} kg, saved to {file}").format(
                    kg=kg, file=live.saved_to),
                f"calibration complete: {kg:.1f} kg, saved to {live.saved_to}", ok=True)
        else:
            self._end_calibration(
                _("calibration complete: {kg:.1f} kg, in use until the bridge stops "
                  "(simulated slippers: not saved)").format(kg=kg),
                f"calibration complete: {kg:.1f} kg, in use until the bridge stops "
                "(simulated slippers: not saved)", ok=True)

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
                self.recenter_at = self._clock() + RECENTER_COUNTDOWN_S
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
        self._tick_no += 1
        self._status.clear()
        self._drain_commands()
        if self._stop:
            return False
        frame = self.source.read(READ_TIMEOUT_S)
        now = self._clock()
        if frame is None:
            self._update_rate(now)
            # keep the pose sources serviced (SteamVR's quit event must be answered even while
            # the slippers are unplugged)
            self.room_poses = self._poll_poses(None, now)
            for sink in self.sinks:
                sink.idle()
            self._notify()
            return not self.source.finished
        self._arrivals.append(now)
        self.stats.last_frame_wall_s = now
        self._update_rate(now)
        self.stats.frames += 1
        frame = self._monotonic(frame)
        if self.calibrating is not None:
            self._feed_calibration(frame)
        if self.source.unit != UNIT_COUNTS:
            loads = frame.values
        elif self.calibration is not None and self.calibration.offset_counts is not None:
            loads = tuple(self.calibration.counts_to_kg(frame.values))
        else:             # raw codes and no calibration yet: nothing to estimate from
            self.stats.ticks += 1
            self._notify()
            return True
        self.stats.last_loads = tuple(loads)
        self.room_poses = self._poll_poses(frame.poses, now)
        if self.room_poses.head is not None:
            if self.auto_recenter and (self._head_last_seen is None
                                       or now - self._head_last_seen > AUTO_RECENTER_AFTER_S):
                self.recenter_at = now
            self._head_last_seen = now
        if self.recenter_at is not None and now >= self.recenter_at:
            self._do_recenter()
        poses = self._to_slippers(self.room_poses)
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
        tick = Tick(t_s=frame.t_s, frame=frame, loads_kg=tuple(loads),
                    rig=rig if rig is None or rig.occupied else None, wall_s=now,
                    poses=poses, anchor=self.anchor)
        for sink in self.sinks:
            sink.write(tick)
        self.stats.ticks += 1
        self._notify()
        return True

    def _monotonic(self, frame: LoadFrame) -> LoadFrame:
        """Source time never goes backwards for the estimator, the sinks and a recording: a
        jump back (a replay spliced from two files, a device that reset without saying so) is
        counted, logged, and the timeline continues one nominal period after the last frame."""
        t = frame.t_s + self._t_offset
        last = self._t_last
        if last is not None and t <= last:
            dt = 1.0 / self.source.rate_hz if self.source.rate_hz else NOMINAL_DT_S
            self.stats.time_jumps += 1
            # (repeats are held back by the log's throttle, bridge.core.logs)
            log.warning("%s: source time did not advance (%.3f s back); continuing from the "
                        "last frame (%d such frames)", self.source.describe(), last - t,
                        self.stats.time_jumps)
            self._t_offset += last - t + dt
            t = frame.t_s + self._t_offset
        self._t_last = t
        return frame if t == frame.t_s else dataclasses.replace(frame, t_s=t)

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
        self._tell_cells()
        if not rigs:
            return None
        self.stats.last_rig = rigs[-1]
        return rigs[-1]

    def _tell_cells(self) -> None:
        """Logs a cell the loads show failing or back, and nobody standing or back (always:
        the log's repeat filter never holds these back)."""
        checks = self.pipeline.checks
        if checks is None:
            return
        reasons = checks.reasons
        if reasons != self._cell_reasons:
            if reasons:
                log.warning("load cells: %s", self.pipeline.describe_cells(),
                            extra={"always": True})
            else:
                log.info("load cells: every cell reads as a working one again",
                         extra={"always": True})
            self._cell_reasons = reasons
        if checks.occupied != self._occupied:
            self._occupied = checks.occupied
            log.info("somebody stands on the slippers" if checks.occupied else
                     "nobody stands on the slippers: nothing moves the avatar",
                     extra={"always": True})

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
            snap = self._status[lang] = self._take_status()
        return snap

    def _take_status(self) -> Status:
        src, stats, now = self.source, self.stats, self._clock()
        b = self.baseline
        cal = self.calibration
        live = self.calibrating
        run = None
        if live is not None:
            st = live.status
            if st.phase != PHASE_DONE:   # said in this snapshot's language
                st = dataclasses.replace(st, instruction=live.capture.instruction(st.step))
            run = CalibrationRun(st, tuple(live.capture.steps), live.failed)
        poses = []
        for ps in self.pose_sources:
            text = ps.status()
            if text:
                poses.append((ps.name, text))
        found = self.discovery
        return Status(
            tick=self._tick_no, wall_s=now, device=src.describe(),
            activity=src.current_activity, link=src.status(), state_reason=src.state_reason,
            device_ok=src.device_ok, finished=src.finished, error=src.error,
            dropped_frames=src.dropped_frames, bad_frames=src.bad_frames,
            crc_errors=src.crc_errors, frames=stats.frames, rate_in_hz=stats.rate_in_hz,
            last_frame_wall_s=stats.last_frame_wall_s, loads_kg=stats.last_loads,
            rig=stats.last_rig, mode=self.mode, ready=self.ready,
            needs_calibration=self.needs_calibration,
            standing_kg=tuple(cal.standing_kg) if cal is not None else None,
            baseline=BaselineStatus(b.progress, b.seconds, b.problem) if b is not None else None,
            cells=self.pipeline.describe_cells(), occupied=self.pipeline.occupied,
            missing=self._missing(cal),
            paused=self.paused,
            recenter_in_s=(max(0.0, self.recenter_at - now) if self.recenter_at is not None
                           else None),
            calibrating=run, last_calibration=self.last_calibration,
            last_calibration_ok=self.last_calibration_ok, poses=tuple(poses),
            outputs=tuple(OutputStatus(s.name, s.state(), s.health(), s.paused, s.axes)
                          for s in self.sinks if s.is_output),
            vrchats=found.targets() if found is not None else (),
            vrchat_prefer=found.prefer if found is not None else None)

    def _missing(self, cal: Calibration | None) -> str:
        """What the estimator mode lacks in the calibration in use, said in the snapshot's
        language ("" when nothing, or before there is one)."""
        if cal is None:
            return ""
        text = ESTIMATORS[self.mode].missing(cal, self.pipeline.mode_params.get(self.mode))
        return _(text) if text else ""

    def recenter(self, countdown_s: float = RECENTER_COUNTDOWN_S) -> None:
        """Align the slippers' heading and origin with the headset after a countdown (the user
        looks straight ahead). Thread-safe."""
        self.call_soon(lambda: setattr(self, "recenter_at", self._clock() + countdown_s))

    def _do_recenter(self) -> None:
        self.recenter_at = None
        head = self.room_poses.head
        if head is None:
            self.last_recenter = "no headset pose: only the VRChat alignment was reset"
        else:
            # under the head-bone root (the neck), not the eyes
            x, _y, z = head.compose(self._head_offset).position
            self.anchor = Pose.from_yaw(x, 0.0, z, head.yaw_deg)
            self._anchor_inv = self.anchor.inverse()
            self.last_recenter = (f"recentred on the headset: {head.yaw_deg:+.0f} deg at "
                                  f"x {x:+.2f} z {z:+.2f} m")
        log.info("%s", self.last_recenter)
        for s in self.sinks:
            s.realign()

    def _poll_poses(self, frame_poses: TrackedPoses | None, now: float) -> TrackedPoses:
        """Room-frame poses for this tick: the frame's own (a replay), then each source."""
        poses = frame_poses
        for src in self.pose_sources:
            try:
                got = src.poll(now)
            except Exception as e:     # a pose source must never take the tick down
                log.error("%s: %s", src.name, e)
                continue
            poses = merge(poses, got)
        return poses or NO_POSES

    def _to_slippers(self, p: TrackedPoses) -> TrackedPoses:
        inv = self._anchor_inv

        def conv(x: Pose | None) -> Pose | None:
            if x is None:
                return None
            checked = checked_pose(x)     # NaN, inf, a zero-length rotation: no pose
            if checked is None:
                self.stats.bad_poses += 1
                return None
            return inv.compose(checked)

        return TrackedPoses(conv(p.head), conv(p.left_hand), conv(p.right_hand))

    def _update_rate(self, now: float) -> None:
        while self._arrivals and now - self._arrivals[0] > RATE_WINDOW_S:
            self._arrivals.popleft()
        self.stats.rate_in_hz = len(self._arrivals) / RATE_WINDOW_S

    def run(self, seconds: float | None = None) -> None:
        """Tick until stopped, the source ends, or ``seconds`` of wall time have passed."""
        start = self._clock()
        self.stats.started_wall_s = start
        try:
            while self.tick():
                if seconds is not None and self._clock() - start >= seconds:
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
