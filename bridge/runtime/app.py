"""Assembles a running bridge from a Config: source, estimator, sinks and network services.

The command line, the demo and the tray all build their session here, so every entry
point wires the same parts in the same way and closes them in the right order.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol, cast

from bridge.config import SINK_KINDS, Config, SinkContext, defaults
from bridge.config.schema import mode_params
from bridge.core.calibration import Calibration
from bridge.core.i18n import N_, _, warning_line
from bridge.core.sensors import N_CELLS
from bridge.estimator import ESTIMATORS, create_estimator
from bridge.estimator.params import NOMINAL_CELL_KG
from bridge.protocols.vrchat import (
    DEFAULT_HOST,
    DEFAULT_SEND_PORT,
    VRSYSTEM_POSES,
    vrsystem_address,
)
from bridge.runtime.service import Service
from bridge.sinks.base import Sink
from bridge.sources import open_source

if TYPE_CHECKING:
    from bridge.net.osc_receiver import OscReceiver
    from bridge.net.oscquery import Mdns, OscQueryAdvertiser, VRChatBrowser
    from bridge.sinks.recorder import RecorderSink
    from bridge.sinks.vrchat_osc import VRChatSink

log = logging.getLogger(__name__)

APP_NAME_PREFIX = "slipper-bridge-"
NO_POSES_WITHOUT_OSCQUERY = N_("VRChat's poses: off without OSCQuery (VRChat sends them only "
                               "to apps it finds with it; turn oscquery.enabled on, or give "
                               "oscquery.receive_port for a router that forwards them)")
MDNS_ALL_NOTE = N_("OSCQuery: announced over mDNS (UDP 5353) on this PC's networks, as VRChat "
                   "needs; its ports there answer only this machine (docs/security.md, "
                   "oscquery.interfaces)")
NO_LAN_WARNING = N_("no local network found: OSCQuery announces on loopback only, where "
                    "VRChat's mDNS may not hear it; VRChat then gets the bridge's default port "
                    "only")


class ServedPage(Protocol):
    """A page the session serves: the dashboard, which the ui starts (ui/dashboard/launch.py)."""

    @property
    def url(self) -> str: ...

    def close(self) -> None: ...


@dataclass
class Session:
    """A built, not yet running, bridge. ``close()`` releases everything ``build`` opened."""

    service: Service
    vrchat: VRChatSink | None = None
    receiver: OscReceiver | None = None
    advertiser: OscQueryAdvertiser | None = None
    dashboard: ServedPage | None = None   # once the ui served the dashboard
    recorder: RecorderSink | None = None  # the recording asked for (record_to)
    notes: list[str] = field(default_factory=list)
    _closers: list[Callable[[], None]] = field(default_factory=list)

    def on_close(self, close: Callable[[], None]) -> None:
        """Close ``close`` with the session (before what it opened itself)."""
        self._closers.append(close)

    def run(self, seconds: float | None = None) -> None:
        try:
            self.service.run(seconds)
        finally:
            self.close()

    def close(self) -> None:
        # The service closes its sinks (zeroing VRChat's axes) and its source; the network
        # services go after, in reverse order of opening.
        self.service.close()
        while self._closers:
            try:
                self._closers.pop()()
            except Exception as e:
                log.error("closing: %s", e)


def _tracker_nodes() -> list[Any]:
    from bridge.net.oscquery import OscNode

    return [OscNode(vrsystem_address(p), "ffffff",
                    description=f"{p} pose from VRChat: x y z (m), Euler x y z (deg)")
            for p in VRSYSTEM_POSES]


class _Discovered:
    """Carries a late OSCQuery discovery from zeroconf's thread to the tick, without a race:
    a VRChat found before the service exists is kept and handed over when it does."""

    def __init__(self, keep_port: int | None = None) -> None:
        self._lock = threading.Lock()
        self._keep_port = keep_port     # a port the user set: discovery gives the host only
        self._service: Service | None = None
        self._sink: VRChatSink | None = None
        self._pending: tuple[str, int, str] | None = None

    def found(self, host: str, port: int, name: str) -> None:
        with self._lock:
            if self._service is None:
                self._pending = (host, port, name)
                return
            service, sink = self._service, self._sink
        assert sink is not None
        if self._keep_port is not None:
            port = self._keep_port
        note = oscquery_note(name, self._keep_port)
        service.call_soon(lambda: sink.retarget(host, port, note))

    def attach(self, service: Service, sink: VRChatSink) -> None:
        with self._lock:
            self._service, self._sink = service, sink
            pending, self._pending = self._pending, None
        if pending is not None and f"{pending[0]}:{self._keep_port or pending[1]}" != sink.target:
            self.found(*pending)


def oscquery_note(name: str, kept_port: int | None) -> str:
    """Where the VRChat target came from when OSCQuery found it, for the user."""
    if kept_port is None:
        return _("OSCQuery: {name}").format(name=name)
    return _("OSCQuery: {name}, port {port} as set").format(name=name, port=kept_port)


def build_session(cfg: Config, *, calibration: Calibration | None = None,
                  record_to: str | None = None, vrchat_target: tuple[str, int] | None = None,
                  vrchat_note: str = "--vrchat",
                  extra_sinks: list[Sink] | None = None,
                  allow_uncalibrated: bool = False,
                  progress: Callable[[str], None] | None = None) -> Session:
    """Open everything ``cfg`` asks for. On any failure, what was opened is closed again.

    Order: the source, the network services (ports may be taken), the sinks, the service, and
    the recording file last, so a failed start never truncates an existing recording.
    """

    closers: list[Callable[[], None]] = []
    notes: list[str] = []
    source = open_source(cfg.source.url)
    closers.append(source.close)
    try:
        if calibration is None:
            # simulated slippers take the first run's calibration as a new user does (stand,
            # walk, twists), so a run without a calibration file starts calibrated
            calibration = source.first_run_calibration()
            if calibration is not None and calibration.gait is not None:
                notes.append(_("the simulated user calibrated first: stand, walk ({steps} "
                               "steps per foot), twists").format(
                                   steps=min(calibration.gait.steps)))
        mdns = browser = None
        # VRChat keeps advertising 9000 when --osc moved its input port: a port the user set
        # is kept, and discovery only finds the host
        keep_port = (vrchat_target[1] if vrchat_target is not None
                     else cfg.vrchat.port or None)
        discovered = _Discovered(keep_port)
        given = _vrchat_target(cfg, vrchat_target, vrchat_note)   # host None: not given
        want_discovery = cfg.vrchat.enabled and cfg.oscquery.enabled and given[0] is None
        lan = _lan_plan(cfg) if cfg.oscquery.enabled else _LanPlan(None, False)
        if cfg.oscquery.enabled:
            from bridge.net.oscquery import Mdns

            mdns = Mdns(cfg.oscquery.interfaces if lan.host is not None else "loopback")
            closers.append(mdns.close)
            if cfg.oscquery.interfaces != "loopback":
                notes.append(_(MDNS_ALL_NOTE) if lan.host is not None
                             else warning_line(_(NO_LAN_WARNING)))
        if want_discovery:
            from bridge.net.oscquery import VRChatBrowser

            browser = VRChatBrowser(mdns, on_found=discovered.found,  # type: ignore[arg-type]
                                    is_local=lan.own, prefer=cfg.oscquery.prefer)
            closers.append(browser.close)
        receiver = adv = None
        # VRChat sends its poses only to apps it finds with OSCQuery: without it a receive port
        # is bound only when one is given (an OSC router forwarding them), never 9001 for
        # nothing (issue 31)
        if cfg.oscquery.enabled or (cfg.poses.vrchat and cfg.oscquery.receive_port):
            receiver = _receiver(cfg, lan, closers, notes)
        elif cfg.poses.vrchat:
            notes.append(_(NO_POSES_WITHOUT_OSCQUERY))
        if cfg.oscquery.enabled:
            adv = _advertise(receiver, mdns, lan, closers, notes)
        pose_sources = _pose_sources(cfg, receiver, closers, notes)

        found: tuple[str, int, str] | None = None
        if cfg.vrchat.enabled:
            found = _find_vrchat(cfg, given, browser, keep_port, progress)
        sinks: list[Sink] = list(extra_sinks or [])
        built = _build_sinks(cfg, found, closers, notes)
        for outputs in built.values():
            sinks += outputs
        # OSCQuery may find VRChat later: the discovery retargets the sink its entry built
        vrchat = cast("VRChatSink", built["vrchat"][0]) if built.get("vrchat") else None
        own_params = mode_params(cfg)
        ox, oy, oz = cfg.body.head_offset_m          # three, checked by the config
        service = Service(source, sinks, calibration=calibration, mode=cfg.estimator.mode,
                          height_m=cfg.body.height_m, pose_sources=pose_sources,
                          head_offset_m=(ox, oy, oz),
                          allow_uncalibrated=allow_uncalibrated,
                          param_overrides=cfg.estimator.param_overrides(),
                          mode_params=own_params)
        unset = defaults().estimator
        for key in ESTIMATORS[cfg.estimator.mode].unused_params:
            if getattr(cfg.estimator, key) != getattr(unset, key):
                notes.append(warning_line(_(
                    "estimator.{key} = {value} is not used by the {mode} mode").format(
                        key=key, value=getattr(cfg.estimator, key), mode=cfg.estimator.mode)))
        own = own_params.get(cfg.estimator.mode)
        # what the mode's own checks refuse (a level set on one side only, against the other
        # side's from the walk or the prior) is one line now, not a failure in the tick
        create_estimator(calibration or Calibration.from_standing([NOMINAL_CELL_KG] * N_CELLS),
                         cfg.estimator.mode, None, own)
        missing = ESTIMATORS[cfg.estimator.mode].missing(calibration, own)
        if missing and not service.needs_calibration:
            notes.append(warning_line(_(missing)))
        rec = None
        if record_to:
            from bridge.sinks.recorder import RecorderSink

            rec = RecorderSink(record_to, source_url=cfg.source.url, rate_hz=source.rate_hz,
                               raw=source.unit == "counts",
                               calibration=calibration.to_json_dict() if calibration else None,
                               estimator=service.pipeline.settings())
            closers.append(rec.close)
            service.sinks.append(rec)
        if vrchat is not None:
            discovered.attach(service, vrchat)
        # the VRChats found, for the user to choose from (the tray, the dashboard)
        service.discovery = browser
        return Session(service, vrchat, receiver, adv, recorder=rec, notes=notes,
                       _closers=closers)
    except BaseException:
        while closers:
            try:
                closers.pop()()
            except Exception as e:
                log.error("closing after a failed start: %s", e)
        raise


def _vrchat_target(cfg: Config, explicit: tuple[str, int] | None, note: str
                   ) -> tuple[str | None, int, str]:
    if explicit is not None:
        return explicit[0], explicit[1], note
    port = cfg.vrchat.port or DEFAULT_SEND_PORT
    if cfg.vrchat.host:
        return cfg.vrchat.host, port, N_("config")
    return None, port, ""


def duplicate_tracker_warning(cfg: Config) -> str | None:
    """VRChat shows SteamVR trackers and OSC trackers side by side: say so when both are on."""
    if cfg.vmt.enabled and cfg.vrchat.enabled and cfg.vrchat.trackers:
        return warning_line(_(
            "both SteamVR trackers (VMT) and VRChat OSC trackers are on; VRChat would show each "
            "tracker twice. Set vrchat.trackers = false (VRChat keeps the locomotion input) or "
            "turn VMT off."))
    return None


def _find_vrchat(cfg: Config, given: tuple[str | None, int, str],
                 browser: VRChatBrowser | None, keep_port: int | None,
                 progress: Callable[[str], None] | None) -> tuple[str, int, str]:
    """Where VRChat's OSC input is, and how we know: the flags or the config, else OSCQuery
    (waiting up to discovery_wait_s), else the default host."""
    host, port, note = given
    if browser is not None:
        if progress is not None and cfg.oscquery.discovery_wait_s > 0:
            progress(_("looking for VRChat with OSCQuery (up to {seconds:g} s)...")
                     .format(seconds=cfg.oscquery.discovery_wait_s))
        found = browser.wait(cfg.oscquery.discovery_wait_s)
        if found is not None:
            host, note = found[0], oscquery_note(found[2], keep_port)
            if keep_port is None:
                port = found[1]
    if host is None:
        host, note = DEFAULT_HOST, N_("default")
    return host, port, note


def _build_sinks(cfg: Config, vrchat_target: tuple[str, int, str] | None,
                 closers: list[Callable[[], None]], notes: list[str]) -> dict[str, list[Sink]]:
    """Every output the config turns on, built by its SINK_KINDS entry in the registry's
    order: by name, the sinks each entry opened."""
    ctx = SinkContext(cfg.body, cfg.locomotion.params(), notes=notes)
    if vrchat_target is not None:
        ctx.vrchat_target = vrchat_target
    built: dict[str, list[Sink]] = {}
    for name, kind in SINK_KINDS.items():
        for sink in kind.build(cfg.section(name), ctx):
            closers.append(sink.close)
            built.setdefault(name, []).append(sink)
    warning = duplicate_tracker_warning(cfg)
    if warning:
        notes.append(warning)
    return built


@dataclass(frozen=True)
class _LanPlan:
    """Where OSCQuery meets VRChat off loopback: ``host``, the local-network address announced
    (None: loopback only); ``open``, whether other machines may use it (a Quest)."""

    host: str | None
    open: bool
    own: Callable[[str], bool] | None = None     # is a peer this machine (one reader)


def _lan_plan(cfg: Config) -> _LanPlan:
    from bridge.net.exposure import ANY_HOSTS, exposed
    from bridge.net.lan import primary_lan_address

    q = cfg.oscquery
    if exposed(q.receive_host):
        # the user asked for the network (a Quest): there, and announced there
        host = q.receive_host if q.receive_host not in ANY_HOSTS else (
            q.address or primary_lan_address() or "127.0.0.1")
        return _LanPlan(host, True)
    if q.interfaces == "loopback":
        return _LanPlan(None, False)
    from bridge.net.lan import OwnAddresses

    return _LanPlan(q.address or primary_lan_address(), False, OwnAddresses().__contains__)


def _receiver(cfg: Config, lan: _LanPlan, closers: list[Callable[[], None]],
              notes: list[str]) -> OscReceiver:
    """Our OSC receive port: advertised with OSCQuery (any free port unless one is given), or
    without it the port given (VRChat's poses then come only through something that forwards
    them). On this PC, with OSCQuery announced on the network, it also receives on the
    announced address, from this machine only."""
    from bridge.net.exposure import exposure_warning
    from bridge.net.osc_receiver import OscReceiver

    port = cfg.oscquery.receive_port    # 0: any free port, which OSCQuery advertises
    host = cfg.oscquery.receive_host
    fix = (_("choose another port with oscquery.receive_port (--vrchat-listen)")
           if cfg.oscquery.enabled else
           _("choose another port with oscquery.receive_port (--vrchat-listen), or turn OSCQuery "
             "on to use any free one"))
    also = [lan.host] if lan.host is not None and not lan.open else []
    receiver = OscReceiver(host, port, purpose=_("VRChat's pose output"), fix=fix,
                           also_on=also, allow_also=lan.own)
    closers.append(receiver.close)
    receiver.start()
    if also:
        notes.append(_("OSC in on {address} and {lan} (this machine only)").format(
            address=f"{host}:{receiver.port}", lan=f"{also[0]}:{receiver.port}"))
    else:
        notes.append(_("OSC in on {address}").format(address=f"{host}:{receiver.port}"))
    warning = exposure_warning(_("the OSC receive port"), host, receiver.port,
                               "oscquery.receive_host")
    if warning:
        notes.append(warning)
    return receiver


def _advertise(receiver: OscReceiver | None, mdns: Mdns | None, lan: _LanPlan,
               closers: list[Callable[[], None]], notes: list[str]) -> OscQueryAdvertiser:
    from bridge.net.oscquery import OscQueryAdvertiser, unique_name

    assert receiver is not None and mdns is not None   # OSCQuery has both (build_session)
    adv = OscQueryAdvertiser(mdns, unique_name(APP_NAME_PREFIX), receiver.port,
                             _tracker_nodes(), lan_host=lan.host,
                             allow=lan.own)
    closers.append(adv.close)
    adv.start()
    if lan.host is None:
        notes.append(_("OSCQuery: advertising {name} (HTTP on {address})").format(
            name=adv.name, address=f"127.0.0.1:{adv.http_port}"))
    else:
        notes.append(_("OSCQuery: advertising {name} (HTTP on 127.0.0.1 and {lan})").format(
            name=adv.name, lan=f"{lan.host}:{adv.http_port}"))
    return adv


def _pose_sources(cfg: Config, receiver: OscReceiver | None, closers: list[Callable[[], None]],
                  notes: list[str]) -> list[Any]:
    sources: list[Any] = []
    mode = cfg.poses.openvr
    if mode != "off":
        from bridge.sources.openvr_poses import OpenVRPoses

        src = OpenVRPoses()
        if src.vr_module is not None or mode == "on":
            closers.append(src.close)
            sources.append(src)
            notes.append(_("SteamVR poses: {status}").format(status=src.status()))
    if cfg.poses.vrchat and receiver is not None:
        from bridge.sources.vrchat_poses import VRChatPoses

        sources.append(VRChatPoses(receiver, cfg.poses.stale_s,
                                   advertised=cfg.oscquery.enabled))
    return sources
