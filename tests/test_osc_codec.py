"""Our OSC encoder and Unity Euler conversion against independent references: golden bytes from
the OSC 1.0 spec, python-osc's parser, liblo's oscdump, and scipy's rotations."""

from __future__ import annotations

import math
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest
from pythonosc.osc_bundle import OscBundle
from pythonosc.osc_message import OscMessage
from scipy.spatial.transform import Rotation

from bridge.core.geometry import quat_rotate, quat_to_unity_euler, unity_euler_to_quat, yaw_quat
from bridge.devtools.mock_vrchat import typetag_of
from bridge.protocols.osc import encode_bundle, encode_floats, encode_message, osc_string
from tests.conftest import in_ci
from tests.helpers import free_udp_port, wait_until_listening


def test_message_bytes_match_the_osc_spec():
    # "/oscillator/4/frequency" ,f 440.0 -- the OSC 1.0 specification's own example
    data = encode_message("/oscillator/4/frequency", [440.0])
    assert data == (b"/oscillator/4/frequency\x00,f\x00\x00" + bytes.fromhex("43dc0000"))
    assert len(data) % 4 == 0


def test_types_are_explicit():
    m = OscMessage(encode_message("/x", [1.0, 2, "s", True]))
    assert typetag_of(m) == "fisT" and m.params == [1.0, 2, "s", True]
    with pytest.raises(TypeError, match="cast numpy"):
        encode_message("/x", [np.float32(1.0)])


def test_bundle_parses_with_python_osc():
    msgs = [encode_floats(osc_string("/tracking/trackers/1/position"), (0.1, 0.9, -0.2)),
            encode_floats(osc_string("/input/Vertical"), (0.5,))]
    b = OscBundle(encode_bundle(msgs))
    parsed = [(m.address, m.params) for m in b]
    assert parsed[0][0] == "/tracking/trackers/1/position"
    assert parsed[0][1] == pytest.approx([0.1, 0.9, -0.2])
    assert parsed[1] == ("/input/Vertical", [0.5])


def oscdump_path() -> str:
    exe = shutil.which("oscdump")
    if exe is None:
        if in_ci():
            pytest.fail("CI needs liblo's oscdump (Debian package liblo-tools)")
        pytest.skip("oscdump not installed (apt-get install liblo-tools)")
    return exe


def test_liblo_oscdump_decodes_the_bridges_traffic(tmp_path):
    """An independent decoder (liblo) receives a real run of the bridge."""
    exe = oscdump_path()
    port = free_udp_port()
    log = tmp_path / "oscdump.txt"
    with log.open("w") as f:
        dump = subprocess.Popen([exe, "-L", str(port)], stdout=f, stderr=subprocess.STDOUT)
    try:
        wait_until_listening(dump, port, "oscdump to listen")
        r = subprocess.run([sys.executable, "-m", "bridge", "run", "--source",
                            "sim://walk_forward?seconds=2&speed=2", "--vrchat",
                            f"127.0.0.1:{port}", "--no-oscquery",
                            "--vrchat-listen", str(free_udp_port())],
                           capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        # oscdump may still be printing its backlog: wait until its output stops growing
        size, end = -1, time.monotonic() + 10
        while time.monotonic() < end and log.stat().st_size != size:
            size = log.stat().st_size
            time.sleep(0.3)
    finally:
        dump.terminate()
        dump.wait(timeout=10)
    lines = [ln.split() for ln in log.read_text().splitlines() if ln.strip()]
    # oscdump prints: <timetag> <address> <types> <values...>
    by_addr: dict[str, list[list[float]]] = {}
    for parts in lines:
        addr, types, vals = parts[1], parts[2], parts[3:]
        expected = "f" if addr.startswith("/input/") else "fff"
        assert types == expected, parts
        by_addr.setdefault(addr, []).append([float(v) for v in vals])
    assert {"/tracking/trackers/1/position", "/tracking/trackers/2/rotation",
            "/tracking/trackers/head/position", "/input/Vertical"} <= set(by_addr)
    assert all(math.isfinite(v) for vals in by_addr.values() for row in vals for v in row)
    assert max(v[0] for v in by_addr["/input/Vertical"]) > 0.2
    assert by_addr["/input/Vertical"][-1] == [0.0]         # zeroed at shutdown
    assert by_addr["/tracking/trackers/1/position"][-1][1] == pytest.approx(0.9, abs=0.05)


# --- Unity Euler angles (VRChat applies them Z, then X, then Y) ------------------------------

def test_euler_matches_scipy_for_many_random_rotations():
    rots = Rotation.random(2000, random_state=7)
    for r in rots:
        q = tuple(float(v) for v in r.as_quat())           # scipy: (x, y, z, w)
        x, y, z = quat_to_unity_euler(q)
        # R = Ry(y) Rx(x) Rz(z) is scipy's intrinsic "YXZ" sequence
        back = Rotation.from_euler("YXZ", [y, x, z], degrees=True)
        assert (back.inv() * r).magnitude() < 1e-6
        sy, sx, sz = r.as_euler("YXZ", degrees=True)
        assert (x, y, z) == pytest.approx((sx, sy, sz), abs=1e-6)


def test_euler_round_trip_and_gimbal_lock():
    for angles in [(10.0, 20.0, 30.0), (-45.0, 170.0, -90.0), (90.0, 30.0, 0.0),
                   (-90.0, -60.0, 0.0)]:
        q = unity_euler_to_quat(*angles)
        back = unity_euler_to_quat(*quat_to_unity_euler(q))
        v = (0.3, -0.5, 0.8)
        assert quat_rotate(back, v) == pytest.approx(quat_rotate(q, v), abs=1e-9)


def test_a_yaw_is_a_y_euler_angle():
    assert quat_to_unity_euler(yaw_quat(35.0)) == pytest.approx((0.0, 35.0, 0.0))


def test_handedness_matches_unity():
    # Unity: Quaternion.Euler(0, 90, 0) * Vector3.forward == Vector3.right
    assert quat_rotate(unity_euler_to_quat(0, 90, 0), (0, 0, 1)) == pytest.approx((1, 0, 0))
    # Quaternion.Euler(90, 0, 0) * forward == down (pitching the nose down is +x in Unity)
    assert quat_rotate(unity_euler_to_quat(90, 0, 0), (0, 0, 1)) == pytest.approx((0, -1, 0))
    # Quaternion.Euler(0, 0, 90) * right == up
    assert quat_rotate(unity_euler_to_quat(0, 0, 90), (1, 0, 0)) == pytest.approx((0, 1, 0))

