"""Benchmark (not a test): how fast the trackers VRChat gets move, measured on the wire (issue 31).

    python benchmarks/tracker_speeds.py [--scenarios tour,walk_left,turn_right] [--mode both]

Each scenario of the simulated slippers (first-run calibrated, as ``run`` starts them) drives
the VRChat sink into a plain UDP socket, one tick at a time (unpaced: the simulator's clock is
the time base). After every tick the datagrams that arrived are decoded with python-osc (an
independent decoder) and each tracker's position (``/tracking/trackers/N/position``) is
stamped with that tick's time. Printed per scenario, VRChat mode and tracker: the largest speed
between consecutive frames, when it happened, and how many frames were over issue 31's limits
(5 m/s for a foot, 2 m/s for the hip), and which axis the worst step was on; for the feet, the
largest speed of a foot the estimate has on the floor in the world the avatar walks in, and the
most it slid in one stance. That world is the wire's in travel mode; in input mode it is the
wire's carried by the avatar the /input axes moved (``walk_speed_mps`` per full axis,
``turn_speed_dps`` per full LookHorizontal: the config's meaning; VRChat's own speed per axis
is the world's, unverified).

    python benchmarks/tracker_speeds.py --independent [--users 12] [--estimator improved]

The same figures, worst case, on loads the shown body was not built on: the second load
generator's users (``bridge/offline/loadgen.py``: each user's own calibration walk first, then
every case of ``heldout.user_cases``: wobbling heels and toes, twists, starts, stepping in
place, plus a sideways lean walk) and the real walks (``../shared/data``, both folds, when
present; counted from 2 s after a record's start to 2 s before its end: a record starts
mid-walk and is cut mid-stride). Off the wire: the poses every sink starts from
(``sinks.common.grounded_body``) and, for input mode, the sink's own locomotion on the
estimate's travel; the wire adds the foot tracker's height and float32.
"""

from __future__ import annotations

import argparse
import itertools
import math
import socket
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pythonosc.osc_packet import OscPacket

from bridge.core.geometry import rotate_xz
from bridge.protocols.vrchat import MODE_INPUT, MODE_TRAVEL
from bridge.runtime.service import Service
from bridge.sinks.vrchat_osc import VRChatSink
from bridge.sources.sim import SimSource

SCENARIO_S = 10.0
LIMITS = {"1": 2.0, "2": 5.0, "3": 5.0}     # hip, left foot, right foot (m/s)
NAMES = {"1": "hip", "2": "left foot", "3": "right foot"}
REAL_EDGE_S = 2.0   # the real walks' edges left out of the count (--independent)
AXES = {"/input/Vertical": 0, "/input/Horizontal": 1, "/input/LookHorizontal": 2}


def measure(scenario: str, mode: str, estimator: str = "improved") -> dict[str, tuple]:
    """Per tracker: (largest speed, when, frames over the limit, its axis, largest slide of a
    foot on the floor, the most a foot slid in one stance)."""
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.setblocking(False)
    sink = VRChatSink("127.0.0.1", rx.getsockname()[1], mode=mode)
    loco = sink.locomotion.params
    # the tour ends by itself; a single activity runs SCENARIO_S after its standing start
    seconds = None if scenario == "tour" else SCENARIO_S
    src = SimSource(scenario, seconds=seconds, paced=False)
    # calibrated as ``run`` starts simulated slippers (runtime/app.py): the first run's stand,
    # walk and twists
    svc = Service(src, [sink], calibration=src.first_run_calibration(), mode=estimator)
    # per tracker: (t, wire position, the avatar's world position, foot down in the estimate)
    tracks: dict[str, list[tuple[float, tuple[float, ...], tuple[float, float], bool]]] = {
        k: [] for k in LIMITS}
    # the avatar VRChat moves with the /input axes (input mode): walk_speed_mps per full axis,
    # turn_speed_dps per full LookHorizontal (what the config says they are; VRChat's own
    # speeds are the world's, unverified here)
    axes = [0.0, 0.0, 0.0]
    ax = az = yaw = 0.0
    t_prev = None
    try:
        while svc.tick():
            rig = svc.stats.last_rig        # what this tick sent was made from
            if rig is None:
                continue
            t = rig.t_s
            if t_prev is not None and mode == MODE_INPUT:
                dt = t - t_prev
                yaw += axes[2] * loco.turn_speed_dps * dt
                dx, dz = rotate_xz(yaw, axes[1] * loco.walk_speed_mps * dt,
                                   axes[0] * loco.walk_speed_mps * dt)
                ax, az = ax + dx, az + dz
            t_prev = t
            down = {"1": False, "2": rig.contact_l, "3": rig.contact_r}
            while True:
                try:
                    data = rx.recv(65536)
                except BlockingIOError:
                    break
                for m in (t.message for t in OscPacket(data).messages):
                    if m.address in AXES:
                        axes[AXES[m.address]] = float(m.params[0])
                        continue
                    parts = m.address.split("/")
                    if len(parts) == 5 and parts[4] == "position" and parts[3] in LIMITS:
                        pos = tuple(float(v) for v in m.params)
                        wx, wz = rotate_xz(yaw, pos[0], pos[2])
                        tracks[parts[3]].append((t, pos, (ax + wx, az + wz), down[parts[3]]))
    finally:
        svc.close()
        rx.close()
    out = {}
    for k, rows in tracks.items():
        worst, at, over, axis = 0.0, 0.0, 0, "-"
        slide, stance, most = 0.0, 0.0, 0.0
        for (t0, a, wa, d0), (t1, b, wb, d1) in itertools.pairwise(rows):
            if t1 <= t0:
                continue
            v = math.dist(a, b) / (t1 - t0)
            if v > LIMITS[k]:
                over += 1
            if v > worst:
                d = [abs(b[i] - a[i]) for i in range(3)]
                worst, at, axis = v, t1, "xyz"[d.index(max(d))]
            if d0 and d1:       # on the floor in both frames: how far it slid in the world
                moved = math.dist(wa, wb)    # (x, z: a landing foot still comes down)
                slide = max(slide, moved / (t1 - t0))
                stance += moved
                most = max(most, stance)
            else:
                stance = 0.0
        out[k] = (worst, at, over, axis, slide, most)
    return out


def off_the_wire(frames, count_from: float = -math.inf, count_to: float = math.inf
                 ) -> dict[str, tuple[float, float, float, float]]:
    """Per mode: (the hip's largest speed, a foot's, the most a foot on the floor slid in one
    stance, when that stance ended), counting the frames from ``count_from`` to ``count_to``
    (the locomotion runs from the first)."""
    from bridge.sinks.common import grounded_body
    from bridge.sinks.locomotion import Locomotion

    out: dict[str, tuple[float, float]] = {}
    for mode in (MODE_INPUT, MODE_TRAVEL):
        loco = Locomotion()
        p = loco.params
        ax = az = yaw = 0.0
        prev = None
        worst = {"hip": 0.0, "foot": 0.0}
        slid = {"l": 0.0, "r": 0.0}
        most, most_at = 0.0, 0.0
        for f in frames:
            b = grounded_body(f, in_place=mode == MODE_INPUT)
            here = {"hip": b.hip.position, "l": b.left_foot.position,
                    "r": b.right_foot.position}
            if mode == MODE_INPUT and prev is not None:
                a = loco.update(f.t_s, f.travel.position[0], f.travel.position[2],
                                f.heading_deg)
                dt = f.t_s - prev[0]
                yaw += a.look_horizontal * p.turn_speed_dps * dt
                dx, dz = rotate_xz(yaw, a.horizontal * p.walk_speed_mps * dt,
                                   a.vertical * p.walk_speed_mps * dt)
                ax, az = ax + dx, az + dz
            world = {}
            for k in ("l", "r"):
                x, _y, z = here[k]
                wx, wz = rotate_xz(yaw, x, z) if mode == MODE_INPUT else (x, z)
                world[k] = (ax + wx, az + wz)
            if prev is not None and f.t_s > prev[0] and count_from <= f.t_s <= count_to:
                dt = f.t_s - prev[0]
                worst["hip"] = max(worst["hip"], math.dist(here["hip"], prev[1]["hip"]) / dt)
                for k, down, was in (("l", f.contact_l, prev[3]), ("r", f.contact_r, prev[4])):
                    worst["foot"] = max(worst["foot"], math.dist(here[k], prev[1][k]) / dt)
                    slid[k] = slid[k] + math.dist(world[k], prev[2][k]) if down and was else 0.0
                    if slid[k] > most:
                        most, most_at = slid[k], f.t_s
            prev = (f.t_s, here, world, f.contact_l, f.contact_r)
        out[mode] = (worst["hip"], worst["foot"], most, most_at)
    return out


def independent(users: int, estimator: str) -> None:
    from bridge.offline.evaluation.folds import records
    from bridge.offline.evaluation.heldout import STAND_S, first_run_calibration, user_cases
    from bridge.offline.gaitpdb import load_record
    from bridge.offline.loadgen import Act, LoadGenerator
    from bridge.offline.replay import estimate_rows

    worst: dict[tuple[str, str], tuple[float, float, float, str]] = {}

    def take(source: str, name: str, frames, t0: float = -math.inf,
             t1: float = math.inf) -> None:
        for mode, (hip, foot, slide, at) in off_the_wire(frames, t0, t1).items():
            key = (source, mode)
            w = worst.get(key, (0.0, 0.0, 0.0, ""))
            worst[key] = (max(w[0], hip), max(w[1], foot), max(w[2], slide),
                          f"{name} at {at:.1f} s" if slide > w[2] else w[3])

    for seed in range(1, users + 1):
        case = user_cases(seed)
        cal = first_run_calibration(case.user)
        lean = 0.35
        runs = dict(case.runs)
        runs["sideways"] = ([Act(STAND_S), Act(8.0, True, (lean, 0.0)), Act(3.0, True),
                             Act(8.0, True, (-lean, 0.0)), Act(3.0)], ())
        for name, (script, dist) in runs.items():
            rows = LoadGenerator(case.user, dist).run(script)
            take("second load generator", f"user {seed} {name}",
                 list(estimate_rows(rows, cal, mode=estimator)))
        print(f"  user {seed} done", file=sys.stderr)
    for fold, paths in records().items():
        for path in paths:
            rows = load_record(path).rows()
            # counted 2 s from each end: a record starts mid-walk (the locomotion's window is
            # not full yet) and is cut mid-stride
            frames = list(estimate_rows(rows, mode=estimator))
            take(f"real walks, {fold}", path.stem, frames, frames[0].t_s + REAL_EDGE_S,
                 frames[-1].t_s - REAL_EDGE_S)
    print(f"{'loads':<26} {'mode':<7} {'hip m/s':>8} {'foot m/s':>9} {'slid m/stance':>14}  "
          "where")
    for (source, mode), (hip, foot, slide, where) in worst.items():
        print(f"{source:<26} {mode:<7} {hip:8.2f} {foot:9.2f} {slide:14.3f}  {where}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenarios", default="tour,walk_left,turn_right")
    ap.add_argument("--mode", choices=("input", "travel", "both"), default="both")
    ap.add_argument("--independent", action="store_true",
                    help="the second load generator's users and the real walks, off the wire")
    ap.add_argument("--users", type=int, default=12)
    ap.add_argument("--estimator", default="improved", help="the estimator mode")
    a = ap.parse_args()
    if a.independent:
        independent(a.users, a.estimator)
        return
    modes = (MODE_INPUT, MODE_TRAVEL) if a.mode == "both" else (a.mode,)
    print(f"{'scenario':<12} {'mode':<7} {'tracker':<11} {'max m/s':>8} {'at s':>7} "
          f"{'frames over':>12} {'axis':>5} {'down: m/s':>9} {'m/stance':>8}")
    for scenario in a.scenarios.split(","):
        for mode in modes:
            for k, (v, at, over, axis, slide, most) in measure(scenario, mode,
                                                                a.estimator).items():
                feet = f" {slide:9.3f} {most:8.3f}" if k != "1" else ""
                print(f"{scenario:<12} {mode:<7} {NAMES[k]:<11} {v:8.2f} {at:7.2f} "
                      f"{over:>6} (>{LIMITS[k]:g}) {axis:>4}{feet}")


if __name__ == "__main__":
    main()
