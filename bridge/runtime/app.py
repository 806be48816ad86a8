"""Assembles a running bridge from a Config: source, estimator, sinks and network services.

The command line, the demo and the tray all build their session here, so every entry
point wires the same parts in the same way and closes them in the right order.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

from bridge.config import Config, defaults
from bridge.config.schema import mode_params
from bridge.core.calibration import Calibration
from bridge.core.i18n import N_, _, warning_line
from bridge.estimator import ESTIMATORS, create_estimator
from bridge.estimator.params import NOMINAL_CELL_KG
from bridge.protocols.vrchat import VRSYSTEM_POSES, vrsystem_address
from bridge.runtime.service import Service
from bridge.runtime.targets import LateTargets, wait_for_targets, wanted
from bridge.sinks.base import Sink
from bridge.sinks.registry import FoundTarget, SinkContext, sink_kinds
from bridge.sources import open_source

if TYPE_CHECKING:
    from bridge.net.mdns import Mdns
    from bridge.net.osc_receiver import OscReceiver
    from bridge.net.oscquery import OscQueryAdvertiser
    from bridge.sinks.recorder import RecorderSink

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
    """A built, not yet running, bridge. ``close()`` releases everything ``build`` opened.
    ``outputs``: the sinks each output of the config opened, by its name."""

    service: Service
    outputs: dict[str, list[Sink]] = field(default_factory=dict)
    receiver: OscReceiver | None = None
    advertiser: OscQueryAdvertiser | None = None
    dashboard: ServedPage | None = None   # once the ui served the dashboard
    recorder: RecorderSink | None = None  # the recording asked for (record_to)
    notes: list[str] = field(default_factory=list)
    _closers: list[Callable[[], None]] = field(default_factory=list)

    def output(self, name: str) -> Sink | None:
        """The first sink output ``name`` opened (``vrchat``), None when it is off."""
        return next(iter(self.outputs.get(name, [])), None)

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


def build_session(cfg: Config, *, calibration: Calibration | None = None,
                  record_to: str | None = None,
                  targets: dict[str, FoundTarget] | None = None,
                  extra_sinks: list[Sink] | None = None,
                  allow_uncalibrated: bool = False,
                  progress: Callable[[str], None] | None = None) -> Session:
    """Open everything ``cfg`` asks for. On any failure, what was opened is closed again.

    Order: the source, the network services (ports may be taken), the sinks, the service, and
    the recording file last, so a failed start never truncates an existing recording.
    ``targets``: where outputs send by name, given on the command line (``--vrchat``); the
    others find theirs as their sections say (runtime/targets.py).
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
        kinds = sink_kinds()
        given = dict(targets or {})
        want = wanted(kinds, cfg.sinks, given) if cfg.oscquery.enabled else []
        late = LateTargets(want)
        lan = _lan_plan(cfg) if cfg.oscquery.enabled else _LanPlan(None, False)
        if cfg.oscquery.enabled:
            from bridge.net.mdns import Mdns

            mdns = Mdns(cfg.oscquery.interfaces if lan.host is not None else "loopback")
            closers.append(mdns.close)
            if cfg.oscquery.interfaces != "loopback":
                notes.append(_(MDNS_ALL_NOTE) if lan.host is not None
                             else warning_line(_(NO_LAN_WARNING)))
        if want:
            from bridge.net.vrchat_browser import VRChatBrowser

            browser = VRChatBrowser(mdns, on_found=late.found,  # type: ignore[arg-type]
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

        if browser is not None:
            given.update(wait_for_targets(want, browser, cfg.oscquery.discovery_wait_s,
                                          progress))
        sinks: list[Sink] = list(extra_sinks or [])
        built = _build_sinks(cfg, given, closers, notes)
        for outputs in built.values():
            sinks += outputs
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
        layout = service.source.layout
        create_estimator(calibration or Calibration.from_standing(
                             [NOMINAL_CELL_KG] * layout.n, layout=layout),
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
                               estimator=service.pipeline.settings(), layout=source.layout)
            closers.append(rec.close)
            service.add_sink(rec)
        # OSCQuery may find VRChat later: the discovery retargets the sinks built for it
        late.attach(service, built)
        # the VRChats found, for the user to choose from (the tray, the dashboard)
        service.discovery = browser
        return Session(service, built, receiver, adv, recorder=rec, notes=notes,
                       _closers=closers)
    except BaseException:
        while closers:
            try:
                closers.pop()()
            except Exception as e:
                log.error("closing after a failed start: %s", e)
        raise


def _build_sinks(cfg: Config, targets: dict[str, FoundTarget],
                 closers: list[Callable[[], None]], notes: list[str]) -> dict[str, list[Sink]]:
    """Every output the config turns on, built by its kind in the registry's order: by name,
    the sinks each opened. Then each kind's word on outputs that get in each other's way."""
    ctx = SinkContext(cfg.body, cfg.locomotion.params(), targets=targets, notes=notes)
    built: dict[str, list[Sink]] = {}
    kinds = sink_kinds()
    for name, kind in kinds.items():
        for sink in kind.build(cfg.section(name), ctx):
            closers.append(sink.close)
            built.setdefault(name, []).append(sink)
    for kind in kinds.values():
        warning = kind.warn(cfg.sinks) if kind.warn is not None else None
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
