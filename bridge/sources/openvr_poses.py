"""Headset and controllers from SteamVR, through the ``openvr`` package (extra ``openvr``).

Runs as an OpenVR *background* application: no scene, no compositor, it only reads poses. Each
tick it asks for the standing-universe poses of the HMD and of the devices in the left- and
right-hand *roles* (not device indices, which change with the order devices were switched on),
keeps those that are valid and connected, and converts them to the internal frame
(bridge/protocols/openvr_frame.py).

SteamVR not installed, not running, or quitting mid-session: the source says which in one
sentence (``status()``), returns no poses, and tries to connect again every ``retry_s``; the
service keeps running on its other sources meanwhile.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import tempfile
from collections.abc import Iterator
from types import ModuleType
from typing import Any

from bridge.core.frames import TrackedPoses
from bridge.core.geometry import Pose, checked_pose
from bridge.core.i18n import N_, _
from bridge.protocols.openvr_frame import openvr_to_unity
from bridge.sources.poses import NO_POSES, PoseSource

log = logging.getLogger(__name__)
# what the connection's end says (the log in English, the state in the user's language)
QUIT = N_("SteamVR quit; the headset poses come back when it starts")
STOPPED = N_("SteamVR stopped answering ({error}); retrying")
NO_HEADSET = N_("no headset pose from SteamVR for {seconds:g} s (SteamVR closed or crashed?); "
                "reconnecting")

RETRY_S = 5.0
NATIVE_NOISE = ("Unable to read VR Path Registry",)   # what OpenVR prints without SteamVR
# SteamVR that was never started has no path registry yet, which reads as "not installed":
# keep asking, but rarely (each failed init prints a line of the runtime's own).
NOT_INSTALLED_RETRY_S = 30.0
# A crashed SteamVR leaves no error behind: the poses just stop. No valid headset pose for this
# long means reconnect (shut down and init again).
HMD_LOST_S = 5.0

# InitError names -> what they mean for the user
_NOT_INSTALLED = ("InitError_Init_PathRegistryNotFound", "InitError_Init_InstallationNotFound",
                  "InitError_Init_VRClientDLLNotFound", "InitError_Init_InstallationCorrupt",
                  "InitError_Init_FileNotFound", "InitError_Init_FactoryNotFound")
_NOT_RUNNING = ("InitError_Init_NoServerForBackgroundApp", "InitError_Init_NoServerForAppContainer")
_NO_HEADSET = ("InitError_Init_HmdNotFound", "InitError_Init_HmdNotFoundPresenceFailed")


@contextlib.contextmanager
def native_stderr_to_log() -> Iterator[None]:
    """OpenVR's C library prints "Unable to read VR Path Registry from ..." to the process's
    stderr when SteamVR was never installed, every time it is asked: that goes to the log
    (DEBUG) instead. Anything else written meanwhile is passed on to stderr afterwards."""
    try:
        saved = os.dup(2)
    except OSError:
        yield
        return
    with tempfile.TemporaryFile() as tmp:
        with contextlib.suppress(AttributeError, OSError, ValueError):
            sys.stderr.flush()
        os.dup2(tmp.fileno(), 2)
        try:
            yield
        finally:
            with contextlib.suppress(AttributeError, OSError, ValueError):
                sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            text = tmp.read().decode("utf-8", "replace")
            other = []
            for line in text.splitlines():
                if line.startswith(NATIVE_NOISE):
                    log.debug("openvr: %s", line)
                elif line.strip():
                    other.append(line)
            if other and sys.stderr is not None:
                with contextlib.suppress(OSError, ValueError):
                    sys.stderr.write("\n".join(other) + "\n")


def describe_init_error(e: BaseException) -> str:
    name = type(e).__name__
    if name in _NOT_INSTALLED:
        return _("SteamVR is not installed (OpenVR found no installation); using no headset "
                 "poses")
    if name in _NOT_RUNNING:
        return _("SteamVR is not running; the headset poses come when it starts")
    if name in _NO_HEADSET:
        return _("SteamVR is running but sees no headset; switch it on")
    return _("SteamVR could not be reached ({error}); retrying").format(error=name)


class OpenVRPoses(PoseSource):
    name = "steamvr"

    def __init__(self, openvr: ModuleType | None = None, retry_s: float = RETRY_S) -> None:
        if openvr is None:
            try:
                import openvr as openvr_module
            except ImportError:
                openvr_module = None
            openvr = openvr_module
        self.vr_module = openvr
        self.retry_s = retry_s
        self.system: Any = None          # openvr's IVRSystem while connected
        self.state = (_("the openvr package is not installed: pip install "
                        "'slipper-bridge[openvr]'") if openvr is None
                      else _("connecting to SteamVR"))
        self.connected = False
        self.connects = 0
        self.rejected = 0        # device poses SteamVR called valid that were not (NaN, zeros)
        self._next_try = 0.0
        self._poses: Any = None          # openvr's TrackedDevicePose_t array
        self._hmd_seen = 0.0

    # -- connection -----------------------------------------------------------------------------
    def _try_connect(self, now_s: float) -> None:
        vr = self.vr_module
        if vr is None or now_s < self._next_try:
            return
        self._next_try = now_s + self.retry_s
        try:
            with native_stderr_to_log():
                self.system = vr.init(vr.VRApplication_Background)
        except Exception as e:   # openvr.error_code.InitError_* (or a broken runtime)
            self.system = None
            state = describe_init_error(e)
            if state != self.state:
                log.info("%s", state)
            self.state = state
            if type(e).__name__ in _NOT_INSTALLED:
                self._next_try = now_s + NOT_INSTALLED_RETRY_S
            return
        self.connected = True
        self.connects += 1
        self.state = _("SteamVR connected")
        # pyopenvr fills an array it is given; given None it passes OpenVR a count of 0
        self._poses = (vr.TrackedDevicePose_t * vr.k_unMaxTrackedDeviceCount)()
        self._hmd_seen = now_s
        log.info("SteamVR connected")

    def _disconnect(self, why: str, said: str | None = None) -> None:
        """Drop the connection; ``why`` goes to the log (English), ``said`` (its translation,
        else ``why``) to the state the user reads."""
        vr = self.vr_module
        self.connected = False
        self.system = None
        try:
            vr.shutdown()
        except Exception as e:
            log.debug("openvr.shutdown: %s", e)
        self.state = why if said is None else said
        log.info("%s", why)

    # -- per tick -------------------------------------------------------------------------------
    def poll(self, now_s: float) -> TrackedPoses:
        if not self.connected:
            self._try_connect(now_s)
            if not self.connected:
                return NO_POSES
        vr, system = self.vr_module, self.system
        try:
            event = vr.VREvent_t()
            while system.pollNextEvent(event):
                if event.eventType == vr.VREvent_Quit:
                    try:
                        system.acknowledgeQuit_Exiting()
                    except Exception as e:
                        log.debug("acknowledgeQuit_Exiting: %s", e)
                    self._disconnect(QUIT, _(QUIT))
                    self._next_try = now_s + self.retry_s
                    return NO_POSES
            system.getDeviceToAbsoluteTrackingPose(vr.TrackingUniverseStanding, 0.0,
                                                   self._poses)
            left = system.getTrackedDeviceIndexForControllerRole(
                vr.TrackedControllerRole_LeftHand)
            right = system.getTrackedDeviceIndexForControllerRole(
                vr.TrackedControllerRole_RightHand)
            poses = TrackedPoses(self._pose(vr.k_unTrackedDeviceIndex_Hmd), self._pose(left),
                                 self._pose(right))
        except Exception as e:      # the runtime went away under us
            self._disconnect(STOPPED.format(error=type(e).__name__),
                             _(STOPPED).format(error=type(e).__name__))
            self._next_try = now_s + self.retry_s
            return NO_POSES
        if poses.head is not None:
            self._hmd_seen = now_s
            self.state = _("SteamVR connected")
        elif now_s - self._hmd_seen > HMD_LOST_S:
            self._disconnect(NO_HEADSET.format(seconds=HMD_LOST_S),
                             _(NO_HEADSET).format(seconds=HMD_LOST_S))
            self._next_try = now_s
            return NO_POSES
        else:
            self.state = _("SteamVR connected, no headset pose")
        return poses

    def _pose(self, index: int) -> Pose | None:
        if index is None or index < 0 or index >= len(self._poses):
            return None
        p = self._poses[index]
        if not (p.bPoseIsValid and p.bDeviceIsConnected):
            return None
        try:
            pose = openvr_to_unity(p.mDeviceToAbsoluteTracking.m)
        except ValueError:          # NaN, or zeros a driver reports as "valid": no pose
            self.rejected += 1
            return None
        if checked_pose(pose) is None:
            self.rejected += 1
            return None
        return pose

    def status(self) -> str:
        if self.rejected:
            return _("{state}, {count} invalid poses dropped").format(state=self.state,
                                                                       count=self.rejected)
        return self.state

    def close(self) -> None:
        if self.connected:
            self._disconnect("closed", _("closed"))
