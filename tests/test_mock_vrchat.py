"""The mock VRChat rejects what VRChat would ignore; checked with liblo's oscsend as the sender."""

from __future__ import annotations

import math
import shutil
import subprocess
import sys

import pytest

from bridge.devtools.mock_vrchat import MockVRChat
from bridge.protocols.osc import encode_bundle, encode_message
from tests.conftest import in_ci
from tests.helpers import wait_for, wait_until_listening


@pytest.mark.parametrize(("address", "args", "valid"), [
    ("/tracking/trackers/1/position", [0.1, 0.9, 0.2], True),
    ("/tracking/trackers/head/rotation", [0.0, 45.0, 0.0], True),
    ("/tracking/trackers/1/position", [0, 1, 0], False),          # ints: VRChat ignores them
    ("/tracking/trackers/2/position", [0.1, 0.9], False),
    ("/tracking/trackers/3/rotation", [0.0, math.nan, 0.0], False),
    ("/tracking/trackers/9/position", [0.1, 0.9, 0.2], False),    # only 8 trackers
    ("/input/Vertical", [0.5], True),
    ("/input/Vertical", [1.5], False),
    ("/input/Vertical", [1], False),
    ("/input/Jump", [1], True),
    ("/input/Jump", [0.5], False),
    ("/input/Teleport", [1.0], False),
    ("/avatar/parameters/Anything", [1.0], True),
    ("/tracking/trackers/1/pos", [0.0, 0.0, 0.0], False),
])
def test_validation(address, args, valid):
    mock = MockVRChat("127.0.0.1", 0)
    try:
        mock.handle_datagram(encode_message(address, args), 0.0)
        assert (mock.invalid == 0) is valid, mock.last_invalid
        if not valid:
            assert address in mock.last_invalid
    finally:
        mock.stop()


def test_garbage_and_bundles():
    mock = MockVRChat("127.0.0.1", 0)
    try:
        mock.handle_datagram(b"\x00\x01garbage", 0.0)
        assert mock.invalid == 1 and "malformed" in mock.last_invalid
        mock.handle_datagram(encode_bundle([encode_message("/input/Vertical", [0.25]),
                                            encode_message("/input/Horizontal", [2.0])]), 1.0)
        assert mock.bundles == 1 and mock.invalid == 2
        assert mock.last("/input/Vertical") == (0.25,)
    finally:
        mock.stop()


def test_mock_vrchat_command_with_liblo_oscsend(tmp_path):
    oscsend = shutil.which("oscsend")
    if oscsend is None:
        if in_ci():
            pytest.fail("CI needs liblo's oscsend (Debian package liblo-tools)")
        pytest.skip("oscsend not installed (apt-get install liblo-tools)")
    import socket
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    p = subprocess.Popen([sys.executable, "-m", "bridge", "mock-vrchat", "--port", str(port),
                          "--seconds", "3"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True)
    wait_until_listening(p, port, "the mock VRChat to listen")
    subprocess.run([oscsend, "127.0.0.1", str(port), "/tracking/trackers/1/position", "fff",
                    "0.1", "0.9", "0.0"], check=True, timeout=10)
    subprocess.run([oscsend, "127.0.0.1", str(port), "/tracking/trackers/1/position", "iii",
                    "0", "1", "0"], check=True, timeout=10)
    out, err = p.communicate(timeout=30)
    assert p.returncode == 0, err
    assert "2 packets" in out and "1 invalid" in out and "expected three floats" in out


def test_garbage_never_stops_the_receiving_thread():
    import random
    import socket

    rng = random.Random(3)
    with MockVRChat("127.0.0.1", 0) as mock:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for _ in range(300):
            s.sendto(bytes(rng.randrange(256) for _ in range(rng.randrange(1, 60))),
                     ("127.0.0.1", mock.port))
        # a non-UTF-8 address made python-osc raise UnicodeDecodeError, not ParseError
        s.sendto(b"/\xff\xfe\x00,f\x00\x00\x00\x00\x00\x00", ("127.0.0.1", mock.port))
        s.sendto(encode_message("/input/Vertical", [0.5]), ("127.0.0.1", mock.port))
        s.close()
        wait_for(lambda: mock.last("/input/Vertical") is not None, 10,
                 "the valid message after the garbage")
        assert mock.last("/input/Vertical") == (0.5,)
        assert mock.invalid >= 290
