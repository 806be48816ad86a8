"""``demo`` (simulated slippers into a mock VRChat, with a live view) and ``mock-vrchat``."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from bridge.config import CONFIG_FILE, defaults, with_overrides
from bridge.core.errors import BridgeError
from bridge.core.i18n import N_, _, fill_cells
from bridge.sinks.registry import FoundTarget
from bridge.ui.cli.parser import DEMO_SOURCE
from bridge.ui.signals import stop_on_signals


def cmd_demo(args: argparse.Namespace) -> int:
    from bridge.devtools.mock_vrchat import MockVRChat
    from bridge.runtime.app import build_session
    from bridge.sinks.base import Sink, Tick
    from bridge.ui.liveview import LiveBlock
    from bridge.ui.status_line import status_lines

    source = args.source
    if args.seconds is not None and source == DEMO_SOURCE:
        source += "?loop=1"     # a --seconds longer than the tour: it goes round again
    cfg = with_overrides(defaults(), source={"url": source},
                         vrchat={"mode": args.vrchat_mode}, oscquery={"enabled": False},
                         poses={"openvr": "off", "vrchat": False})
    view = LiveBlock(sys.stdout)

    with MockVRChat("127.0.0.1", 0, keep_history=True) as mock:
        class DemoView(Sink):
            name = "view"
            is_output = False          # the terminal's view, not an output (no dashboard row)
            period_s = 0.25

            def __init__(self) -> None:
                super().__init__()
                self._next = 0.0

            def _write(self, tick: Tick) -> None:
                now = time.monotonic()
                if now >= self._next:
                    self._next = now + self.period_s
                    view.draw(_("What VRChat would receive (a mock VRChat on {address}):")
                              .format(address=f"127.0.0.1:{mock.port}")
                              + f"\n{mock.table()}\n\n"
                              + "\n".join(status_lines(service.status())))

            def state(self) -> str:
                return ""

        session = build_session(cfg, targets={"vrchat": FoundTarget(
            "127.0.0.1", mock.port, N_("the demo's mock VRChat"))}, extra_sinks=[DemoView()])
        service = session.service
        # from here a signal stops the service, which closes the session (as in cmd_run)
        with stop_on_signals(service.stop):
            if args.dashboard:
                import tempfile

                from bridge.ui.dashboard.launch import start_dashboard

                # the demo's Save goes to a scratch file, never to the user's own config
                scratch = Path(tempfile.mkdtemp(prefix="slipper-bridge-demo-")) / CONFIG_FILE
                try:
                    url = start_dashboard(
                        session, with_overrides(cfg, dashboard={"port": args.dashboard_port}),
                        config_path=scratch, calibration_path=None)
                except BaseException:
                    session.close()
                    raise
                print(_("dashboard: {url}").format(url=url) if url else session.notes[-1],
                      flush=True)
            started = time.monotonic()
            session.run(seconds=args.seconds)
        time.sleep(0.2)   # let the last datagrams (the zeroed axes) arrive
        view.draw(_("What VRChat received (mock VRChat on {address}):").format(
            address=f"127.0.0.1:{mock.port}") + f"\n{mock.table()}")
        view.close()
    import shutil

    width = max(40, shutil.get_terminal_size().columns - 1)
    print(_("demo: {seconds:.1f} s of {source}, {frames} frames").format(
        seconds=time.monotonic() - started, source=args.source,
        frames=service.status().frames))
    print(fill_cells(mock.summary(), width, initial_indent="  ", subsequent_indent="    "))
    for axis in ("/input/Vertical", "/input/Horizontal", "/input/LookHorizontal"):
        vals = [v[0] for v in mock.values(axis)]
        if vals:
            print(f"  {axis:24s} " + _("min {low:+.2f}  max {high:+.2f}  last {last:+.2f}")
                  .format(low=min(vals), high=max(vals), last=vals[-1]))
    return 1 if mock.invalid else 0


def cmd_mock_vrchat(args: argparse.Namespace) -> int:
    from bridge.devtools.mock_vrchat import MockVRChat
    from bridge.ui.liveview import LiveBlock

    try:
        mock = MockVRChat(args.host, args.port)
    except OSError as e:
        raise BridgeError(str(e.strerror or e)) from None
    view = LiveBlock(sys.stdout)
    stop = {"now": False}
    adv = mdns = None
    with mock, stop_on_signals(lambda: stop.update(now=True)):
        if args.oscquery:
            from bridge.net.mdns import VRCHAT_PREFIX, Mdns
            from bridge.net.oscquery import OscNode, OscQueryAdvertiser, unique_name
            from bridge.protocols.vrchat import known_tracker_addresses

            mdns = Mdns(args.oscquery_interfaces)
            nodes = [OscNode(a, "fff") for a in sorted(known_tracker_addresses())]
            adv = OscQueryAdvertiser(mdns, unique_name(VRCHAT_PREFIX), mock.port, nodes).start()
            print(_("advertising {name} over OSCQuery").format(name=adv.name), file=sys.stderr)
        print(_("mock VRChat listening on {address} (Ctrl-C to stop)").format(
            address=f"{mock.host}:{mock.port}"), file=sys.stderr)
        started = time.monotonic()
        try:
            while not stop["now"]:
                if args.seconds is not None and time.monotonic() - started >= args.seconds:
                    break
                view.draw(mock.table())
                time.sleep(0.25)
        finally:
            view.close()
            if adv is not None:
                adv.close()
            if mdns is not None:
                mdns.close()
    print(mock.summary())
    return 0
