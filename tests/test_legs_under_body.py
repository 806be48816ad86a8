"""Issue 17: the foot trackers stay under the body, on the wire, for every scenario.

Every simulated scenario is played once through one service into four sinks at the same time:
VRChat in ``input`` mode (the default: VRChat moves and turns the playspace, so the feet must
show stepping in place), VRChat in ``travel`` mode, SteamVR through VMT and VMC (performer).
Each sink sends over real UDP on loopback to a python-osc receiver; the poses are decoded from
what arrived (scipy for the rotations, not our geometry) and checked in the hip's frame:
the right foot 3-95 cm right of the left one, each foot within 0.7 m of the hip (a step, not
a stride), each foot's yaw its own twist relative to the hip, never the accumulated heading.
SteamVR, VMT's driver and VRChat cannot run here; the receivers are plain OSC sockets.
"""

from __future__ import annotations

import math

import pytest
from scipy.spatial.transform import Rotation

from bridge.protocols.vrchat import MODE_TRAVEL
from bridge.runtime.service import Service
from bridge.sinks.steamvr_driver_shim import VMTSink
from bridge.sinks.vmc import VMCSink
from bridge.sinks.vrchat_osc import VRChatSink
from bridge.sources.sim import SCENARIOS, SimSource
from tests.osc_capture import OscCapture

SPEED = 16.0
SECONDS = 8.0       # of each single-activity scenario, after its 2.5 s lead-in
# The right foot's gap to the left one, and a foot's distance from the hip, horizontally. A foot
# on the floor is planted (issue 31), so the lead foot of a side step goes as far as the
# estimate steps: the simulator's side step at 0.75 m/s is 0.75 m, the feet then 0.86 m apart
# (in_place.py's max_gap_m, 0.90, is what a body spreads); the body frame follows the feet's
# midpoint at the locomotion's lag (0.4 s), which puts the leading foot of that side step 0.63 m
# from the hip. A stride (the estimate's whole world step, 0.75-1.5 m from the hip) is not.
MIN_GAP_M, MAX_GAP_M = 0.03, 0.95
MAX_STEP_M = 0.70
MAX_TWIST_DEG = 60.0


def _yaw_from_euler(args) -> float:
    return float(args[1])       # VRChat: Unity Euler angles, y is the yaw


def _yaw_from_quat(q) -> float:
    # a rotation about +y taking +z towards +x is a positive yaw (docs/frames.md); scipy's
    # intrinsic YXZ is Unity's Euler order
    return float(Rotation.from_quat(q).as_euler("YXZ", degrees=True)[0])


def _vrchat(cap: OscCapture) -> list[dict]:
    """One {role: (x, z, yaw)} per bundle, in order (a bundle is one datagram: all of it or
    none arrives)."""
    pos = {i: cap.values(f"/tracking/trackers/{i}/position") for i in (1, 2, 3)}
    rot = {i: cap.values(f"/tracking/trackers/{i}/rotation") for i in (1, 2, 3)}
    n = min(len(v) for v in (*pos.values(), *rot.values()))
    return [{role: (pos[i][k][0], pos[i][k][2], _yaw_from_euler(rot[i][k]))
             for role, i in (("hip", 1), ("left", 2), ("right", 3))} for k in range(n)]


def _quats(values: list[tuple], key_of, roles: dict) -> list[dict]:
    by = {role: [v for v in values if key_of(v) == k] for role, k in roles.items()}
    n = min(len(v) for v in by.values())
    out = []
    for k in range(n):
        frame = {}
        for role in roles:
            v = by[role][k]
            x, _, z = v[-7:-4]
            frame[role] = (x, z, _yaw_from_quat(v[-4:]))
        out.append(frame)
    return out


def _vmt(cap: OscCapture) -> list[dict]:
    # /VMT/Room/Unity: index, enable, time offset, x y z, qx qy qz qw (Unity frame)
    msgs = [v for v in cap.values("/VMT/Room/Unity") if v[1] != 0]
    return _quats(msgs, lambda v: v[0], {"hip": 0, "left": 1, "right": 2})


def _vmc(cap: OscCapture) -> list[dict]:
    # /VMC/Ext/Tra/Pos: serial, x y z, qx qy qz qw (Unity frame)
    from bridge.sinks.vmc import SERIALS

    return _quats(cap.values("/VMC/Ext/Tra/Pos"), lambda v: v[0],
                  {"hip": SERIALS["hip"], "left": SERIALS["left_foot"],
                   "right": SERIALS["right_foot"]})


def _wrap(a: float) -> float:
    return (a + 180.0) % 360.0 - 180.0


def _problems(frames: list[dict]) -> list[str]:
    bad = []
    for k, f in enumerate(frames):
        hx, hz, hyaw = f["hip"]
        c, s = math.cos(math.radians(hyaw)), math.sin(math.radians(hyaw))

        def body(x, z, hx=hx, hz=hz, c=c, s=s):     # into the hip's frame: rotate by -yaw
            dx, dz = x - hx, z - hz
            return dx * c - dz * s, dx * s + dz * c

        (lx, lz), (rx, rz) = body(*f["left"][:2]), body(*f["right"][:2])
        gap = rx - lx
        if not MIN_GAP_M <= gap <= MAX_GAP_M:
            bad.append(f"frame {k}: right foot {gap * 100:.0f} cm right of the left one")
        for name, (x, z) in (("left", (lx, lz)), ("right", (rx, rz))):
            if math.hypot(x, z) > MAX_STEP_M:
                bad.append(f"frame {k}: {name} foot {math.hypot(x, z):.2f} m from the hip")
        for name in ("left", "right"):
            twist = _wrap(f[name][2] - hyaw)
            if abs(twist) > MAX_TWIST_DEG:
                bad.append(f"frame {k}: {name} foot turned {twist:.0f} deg from the hip")
    return bad


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_the_feet_stay_under_the_body_in_every_sink(scenario):
    with OscCapture() as vr_in, OscCapture() as vr_travel, OscCapture() as vmt_cap, \
            OscCapture() as vmc_cap:
        sinks = [VRChatSink(port=vr_in.port),
                 VRChatSink(port=vr_travel.port, mode=MODE_TRAVEL),
                 VMTSink(port=vmt_cap.port, listen_port=None),
                 VMCSink(port=vmc_cap.port)]
        src = SimSource(scenario, seconds=None if scenario == "tour" else SECONDS,
                        paced=True, speed=SPEED)
        # calibrated as ``run`` starts simulated slippers, so that the turns turn
        svc = Service(src, sinks, calibration=src.first_run_calibration())
        while svc.tick():
            pass
        svc.close()
        for cap in (vr_in, vr_travel, vmt_cap, vmc_cap):
            cap.settle()
        decoded = {"vrchat input": _vrchat(vr_in), "vrchat travel": _vrchat(vr_travel),
                   "vmt": _vmt(vmt_cap), "vmc": _vmc(vmc_cap)}
    for name, frames in decoded.items():
        assert len(frames) > 100, f"{name}: only {len(frames)} frames arrived"
        bad = _problems(frames)
        assert not bad, f"{scenario}, {name}: {len(bad)} bad frames, first: {bad[:3]}"


@pytest.mark.parametrize("scenario", ["turn_right", "walk_left", "walk_forward"])
def test_the_improved_mode_keeps_them_there_too(scenario):
    # off the wire: the same check on the poses every sink starts from, for the improved mode
    # with a walk calibration (so that it turns as the user does)
    from bridge.offline.evaluation import REALISTIC, calibrate_sim
    from bridge.offline.replay import estimate_rows
    from bridge.sinks.common import grounded_body

    cal = calibrate_sim(REALISTIC)
    src = SimSource(scenario, seconds=SECONDS, paced=False, realism=REALISTIC)
    rows = [(f.t_s, list(f.values)) for f in src._generate()]
    frames, turned = [], 0.0
    for rig in estimate_rows(rows, calibration=cal, mode="improved"):
        turned = max(turned, abs(rig.heading_deg))
        for in_place in (True, False):
            b = grounded_body(rig, in_place=in_place)
            frames.append({role: (p.position[0], p.position[2], _yaw_from_quat(p.rotation))
                           for role, p in (("hip", b.hip), ("left", b.left_foot),
                                           ("right", b.right_foot))})
    if scenario == "turn_right":
        assert turned > 90.0          # it did turn: the feet stayed side by side through it
    assert not _problems(frames)

