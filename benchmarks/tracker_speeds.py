"""Benchmark (not a test): how fast the trackers VRChat gets move, measured on the wire (issue 31).

    python benchmarks/tracker_speeds.py [--scenarios tour,walk_left,turn_right] [--mode both]

Each scenario of the simulated slippers (first-run calibrated, as ``run`` starts them) drives
the VRChat sink into a plain UDP socket, one tick at a time (unpaced: the simulator's clock is
the time base). After every tick the datagrams that arrived are decoded with python-osc (an
independent decoder) and each tracker's position (``/tracking/trackers/N/position``) is
stamped with that tick's time. Printed per scenario, VRChat mode and tracker: the largest speed
between consecutive frames, when it happened, and how many frames were over issue 31's limits
(5 m/s for a foot, 2 m/s for the hip), and which axis the worst step was on.
"""

from __future__ import annotations

import argparse
import itertools
import math
import socket
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pythonosc.osc_bundle import OscBundle
from pythonosc.osc_message import OscMessage

from bridge.protocols.vrchat import MODE_INPUT, MODE_TRAVEL
from bridge.runtime.service import Service
from bridge.sinks.vrchat_osc import VRChatSink
from bridge.sources.sim import SimSource

SCENARIO_S = 10.0
LIMITS = {"1": 2.0, "2": 5.0, "3": 5.0}     # hip, left foot, right foot (m/s)
NAMES = {"1": "hip", "2": "left foot", "3": "right foot"}


def _messages(data: bytes):
    if OscBundle.dgram_is_bundle(data):
        for item in OscBundle(data):
            yield from _messages(item.dgram) if isinstance(item, OscBundle) else [item]
    else:
        yield OscMessage(data)


def measure(scenario: str, mode: str) -> dict[str, tuple[float, float, int, str]]:
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.setblocking(False)
    sink = VRChatSink("127.0.0.1", rx.getsockname()[1], mode=mode)
    # the tour ends by itself; a single activity runs SCENARIO_S after its standing start
    seconds = None if scenario == "tour" else SCENARIO_S
    svc = Service(SimSource(scenario, seconds=seconds, paced=False), [sink])
    tracks: dict[str, list[tuple[float, tuple[float, ...]]]] = {k: [] for k in LIMITS}
    try:
        while svc.tick():
            rig = svc.stats.last_rig        # what this tick sent was made from
            t = rig.t_s if rig is not None else None
            while True:
                try:
                    data = rx.recv(65536)
                except BlockingIOError:
                    break
                for m in _messages(data):
                    parts = m.address.split("/")
                    if (t is not None and len(parts) == 5 and parts[4] == "position"
                            and parts[3] in LIMITS):
                        tracks[parts[3]].append((t, tuple(m.params)))
    finally:
        svc.close()
        rx.close()
    out = {}
    for k, rows in tracks.items():
        worst, at, over, axis = 0.0, 0.0, 0, "-"
        for (t0, a), (t1, b) in itertools.pairwise(rows):
            if t1 <= t0:
                continue
            v = math.dist(a, b) / (t1 - t0)
            if v > LIMITS[k]:
                over += 1
            if v > worst:
                d = [abs(b[i] - a[i]) for i in range(3)]
                worst, at, axis = v, t1, "xyz"[d.index(max(d))]
        out[k] = (worst, at, over, axis)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenarios", default="tour,walk_left,turn_right")
    ap.add_argument("--mode", choices=("input", "travel", "both"), default="both")
    a = ap.parse_args()
    modes = (MODE_INPUT, MODE_TRAVEL) if a.mode == "both" else (a.mode,)
    print(f"{'scenario':<12} {'mode':<7} {'tracker':<11} {'max m/s':>8} {'at s':>7} "
          f"{'frames over':>12} {'axis':>5}")
    for scenario in a.scenarios.split(","):
        for mode in modes:
            for k, (v, at, over, axis) in measure(scenario, mode).items():
                print(f"{scenario:<12} {mode:<7} {NAMES[k]:<11} {v:8.2f} {at:7.2f} "
                      f"{over:>6} (>{LIMITS[k]:g}) {axis:>4}")


if __name__ == "__main__":
    main()
