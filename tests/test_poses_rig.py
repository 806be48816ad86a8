"""Headset and wrist poses through the whole bridge: VRChat's pose output over loopback into
--vrchat-listen, the head alignment it produces, stale streams, recentre, and replays with
scripted poses."""

from __future__ import annotations

import csv
import math
import subprocess
import sys
import threading
import time

import pytest
from pythonosc.udp_client import SimpleUDPClient

from bridge.config import defaults, with_overrides
from bridge.core.geometry import Pose, yaw_quat
from bridge.devtools.mock_vrchat import MockVRChat
from bridge.runtime.app import build_session
from bridge.runtime.service import CMD_RECENTER
from tests.helpers import free_udp_port


def send_poses(port: int, seconds: float, head=(0.4, 1.62, -0.3, 0.0, 35.0, 0.0), rate=60):
    """VRChat's pose output, encoded by python-osc (not by us)."""
    client = SimpleUDPClient("127.0.0.1", port)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        client.send_message("/tracking/vrsystem/head/pose", [float(v) for v in head])
        client.send_message("/tracking/vrsystem/leftwrist/pose",
                            [-0.3, 1.0, 0.2, 0.0, 0.0, 0.0])
        time.sleep(1.0 / rate)


def run_ticks(service, seconds):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        service.tick()


def test_vrchat_poses_drive_the_head_alignment_and_go_stale():
    listen = free_udp_port()
    with MockVRChat("127.0.0.1", 0, keep_history=True) as mock:
        cfg = with_overrides(defaults(), source={"url": "sim://stand?speed=2"},
                             vrchat={"host": "127.0.0.1", "port": mock.port},
                             oscquery={"enabled": False, "receive_port": listen},
                             poses={"openvr": "off"})
        session = build_session(cfg)
        try:
            _drive_and_go_stale(session, mock, listen)
        finally:
            session.close()


def _drive_and_go_stale(session, mock, listen):
    svc = session.service
    sender = threading.Thread(target=send_poses, args=(listen, 3.0), daemon=True)
    sender.start()
    run_ticks(svc, 2.5)                      # baseline (1 s at 2x), then the estimate
    head = mock.last("/tracking/trackers/head/position")
    # the first headset pose recentred the slippers under the head-bone root (the VRChat head
    # pose moved 10 cm down and 8 cm back in its frame), facing the head's yaw: in the slippers'
    # frame the head root is over the origin, looking forward
    assert head == pytest.approx((0.0, 1.62 - 0.10, 0.0), abs=1e-3)
    rot = mock.values("/tracking/trackers/head/rotation")
    assert rot and rot[0][1] == pytest.approx(0.0, abs=1e-3)
    assert "recentred on the headset: +35 deg" in svc.room.last_recenter
    # the hip under the head, at the user's size below it, and over the feet
    hip = mock.last("/tracking/trackers/1/position")
    assert hip[1] == pytest.approx(1.62 - 0.10 - 1.70 * 0.34, abs=0.02)
    assert math.hypot(hip[0] - head[0], hip[2] - head[2]) < 0.05
    lf = mock.last("/tracking/trackers/2/position")
    rf = mock.last("/tracking/trackers/3/position")
    mid = ((lf[0] + rf[0]) / 2, (lf[2] + rf[2]) / 2)
    assert math.hypot(hip[0] - mid[0], hip[2] - mid[1]) < 0.1
    assert "VRChat poses on port" in svc.pose_sources[0].status()
    sender.join()
    run_ticks(svc, 1.0)                      # the stream stopped: stale after 0.5 s
    assert "stale" in svc.pose_sources[0].status()
    assert svc.stats.last_rig.measured.head is None
    synthetic = mock.last("/tracking/trackers/head/position")
    assert synthetic[1] == pytest.approx(1.70 * 0.87, abs=0.01)
    # the alignment followed: snapped to the real head, and again when it went stale
    rot = mock.values("/tracking/trackers/head/rotation")
    assert rot[-1] == pytest.approx((0.0, 0.0, 0.0))


def test_recentre_aligns_the_slippers_with_the_headset():
    listen = free_udp_port()
    cfg = with_overrides(defaults(), source={"url": "sim://stand?speed=2"},
                         vrchat={"enabled": False},
                         oscquery={"enabled": False, "receive_port": listen},
                         poses={"openvr": "off"})
    session = build_session(cfg)
    svc = session.service
    turned = threading.Event()

    def send():
        client = SimpleUDPClient("127.0.0.1", listen)
        end = time.monotonic() + 6.0
        while time.monotonic() < end:
            yaw = 60.0 if turned.is_set() else 35.0
            client.send_message("/tracking/vrsystem/head/pose", [0.4, 1.62, -0.3, 0.0, yaw, 0.0])
            time.sleep(1 / 60)

    sender = threading.Thread(target=send, daemon=True)
    sender.start()
    run_ticks(svc, 1.5)
    # the first headset pose already recentred: the head faces the slippers' forward
    assert svc.stats.last_rig.measured.head.yaw_deg == pytest.approx(0.0, abs=0.1)
    turned.set()                         # the user turns the headset to 60 deg, then recentres
    run_ticks(svc, 0.3)
    assert svc.stats.last_rig.measured.head.yaw_deg == pytest.approx(25.0, abs=0.5)
    svc.commands.put(CMD_RECENTER)
    run_ticks(svc, 1.0)
    assert svc.room.recenter_at is not None                        # counting down (3 s)
    run_ticks(svc, 2.6)
    assert svc.room.recenter_at is None and "recentred on the headset" in svc.room.last_recenter
    after = svc.stats.last_rig.measured.head
    # the head-bone root now stands over the slippers' origin, facing their forward
    assert after.yaw_deg == pytest.approx(0.0, abs=0.1)
    root = after.compose(Pose((0.0, -0.10, -0.08))).position
    assert root == pytest.approx((0.0, 1.52, 0.0), abs=1e-6)
    assert "+60 deg" in svc.room.last_recenter
    sender.join()
    session.close()


def test_run_command_with_vrchat_listen():
    listen = free_udp_port()
    with MockVRChat("127.0.0.1", 0, keep_history=True) as mock:
        sender = threading.Thread(target=send_poses, args=(listen, 6.0), daemon=True)
        sender.start()
        r = subprocess.run([sys.executable, "-m", "bridge", "run", "--source",
                            "sim://stand?seconds=4&speed=2", "--vrchat",
                            f"127.0.0.1:{mock.port}", "--no-oscquery", "--no-openvr",
                            "--vrchat-listen", str(listen)],
                           capture_output=True, text=True, timeout=60)
        sender.join()
        assert r.returncode == 0, r.stderr
        assert "vrchat poses: VRChat poses on port" in r.stdout
        rot = mock.values("/tracking/trackers/head/rotation")
        assert rot[0][1] == pytest.approx(0.0, abs=1e-3)      # recentred on the first pose
        assert mock.last("/tracking/trackers/head/position")[1] == pytest.approx(1.52, abs=1e-3)


def test_replay_with_scripted_head_and_wrist_poses(tmp_path):
    """The replay format's optional pose columns reach the head and hand rigs (paper 3.2, 3.3)."""
    from bridge.protocols.csv_formats import POSE_COLUMNS

    rows = []
    for i in range(400):
        t = i / 100
        yaw = 0.0 if t < 2.5 else 20.0                 # the head turns 20 deg right at 2.5 s
        head = Pose((0.0, 1.6, 0.05), yaw_quat(yaw))
        hand = Pose((0.3, 1.1, 0.25))
        cells = [*(repr(v) for v in (*head.position, *head.rotation)),
                 *[""] * 7,                            # left hand: not tracked
                 *(repr(v) for v in (*hand.position, *hand.rotation))]
        rows.append(",".join([f"{t:.2f}", *["8.75"] * 8, *cells]))
    src = tmp_path / "session.csv"
    src.write_text("t,L0,L1,L2,L3,L4,L5,L6,L7," + ",".join(POSE_COLUMNS) + "\n"
                   + "\n".join(rows) + "\n")
    out = tmp_path / "est.csv"
    r = subprocess.run([sys.executable, "-m", "bridge", "replay", str(src), "--out", str(out)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    est = list(csv.DictReader(out.open()))
    last = est[-1]
    # standing still: the waist rig sits at its rest pose, so the rigs are the measured poses
    assert float(last["head_y"]) == pytest.approx(1.6, abs=0.02)
    assert float(last["head_yaw"]) == pytest.approx(20.0, abs=1.0)
    assert float(est[100]["head_yaw"]) == pytest.approx(0.0, abs=1.0)
    assert float(last["rhand_x"]) == pytest.approx(0.3, abs=0.02)
    assert float(last["rhand_y"]) == pytest.approx(1.1, abs=0.02)
    # the untracked left hand hangs at the waist's left side
    assert float(last["lhand_x"]) == pytest.approx(-0.22, abs=0.02)
    assert last["tracked"] == "hr"


def test_recording_keeps_the_poses_for_replay(tmp_path):
    listen = free_udp_port()
    rec = tmp_path / "rec.csv"
    cfg = with_overrides(defaults(), source={"url": "sim://stand?seconds=3&speed=2"},
                         vrchat={"enabled": False},
                         oscquery={"enabled": False, "receive_port": listen},
                         poses={"openvr": "off"})
    session = build_session(cfg, record_to=str(rec))
    sender = threading.Thread(target=send_poses, args=(listen, 2.0), daemon=True)
    sender.start()
    session.run()
    sender.join()
    from bridge.protocols.csv_formats import read_load_csv

    got = [row.poses.head for row in read_load_csv(rec) if row.poses and row.poses.head]
    assert len(got) > 50
    # recorded in the slippers' frame (after the recentre), so a replay needs no anchor
    assert got[-1].position == pytest.approx((0.0, 1.62, 0.08), abs=1e-5)
    assert got[-1].yaw_deg == pytest.approx(0.0, abs=1e-4)


def test_replay_while_walking_and_twisting_composes_the_rigs(tmp_path):
    """The head and hand rigs while the waist moves, sways and twists: each must be the waist
    rig's transform (from its rest pose) applied to the measured pose, computed here by hand
    from the output's own waist columns."""
    from bridge.core.geometry import rotate_xz
    from bridge.protocols.csv_formats import POSE_COLUMNS
    from bridge.sources.sim import SimSource

    src = SimSource("turn_right", seconds=4.0, paced=False)
    rows = []
    head = Pose((0.05, 1.62, 0.03), yaw_quat(12.0))
    hand = Pose((0.3, 1.05, 0.25), yaw_quat(-30.0))
    while (f := src.read()) is not None:
        cells = [*(repr(v) for v in (*head.position, *head.rotation)), *[""] * 7,
                 *(repr(v) for v in (*hand.position, *hand.rotation))]
        rows.append(",".join([repr(f.t_s), *(repr(v) for v in f.values), *cells]))
    csv_in = tmp_path / "walk.csv"
    csv_in.write_text("t,L0,L1,L2,L3,L4,L5,L6,L7," + ",".join(POSE_COLUMNS) + "\n"
                      + "\n".join(rows) + "\n")
    out = tmp_path / "est.csv"
    # the paper's mode: a recording without a walk calibration does not turn the default one
    r = subprocess.run([sys.executable, "-m", "bridge", "replay", str(csv_in), "--out",
                        str(out), "--mode", "paper"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    est = list(csv.DictReader(out.open()))
    h_rest = 1.70 * 0.53
    twisted = 0
    for row in est[300::37]:
        wx, wy, wz = (float(row[k]) for k in ("waist_x", "waist_y", "waist_z"))
        wyaw = float(row["waist_yaw"])
        twisted += abs(wyaw) > 5
        for prefix, pose, has_yaw in (("head", head, True), ("rhand", hand, False)):
            # p_world = waist + R(waist_yaw) * (p - (0, h_rest, 0))
            dx, dz = rotate_xz(wyaw, pose.position[0], pose.position[2])
            want = (wx + dx, wy + pose.position[1] - h_rest, wz + dz)
            got = tuple(float(row[f"{prefix}_{c}"]) for c in "xyz")
            assert got == pytest.approx(want, abs=2e-4), (prefix, row["t"])
            if has_yaw:
                assert float(row["head_yaw"]) == pytest.approx(wyaw + 12.0, abs=1e-2)
    assert twisted >= 3       # the waist really turned: the composition order mattered
