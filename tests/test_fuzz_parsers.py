"""Property-based fuzzing of the file parsers a user feeds (issue 10): whatever the bytes, the
config loader, the calibration loader and the replay CSV reader answer with their own one-line
error, never another exception."""

from __future__ import annotations

import json
import shutil
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from bridge.config import load_config
from bridge.core.calibration import load_calibration
from bridge.core.errors import CalibrationError, ConfigError
from bridge.protocols.csv_formats import CsvFormatError, read_load_csv

FUZZ = settings(max_examples=150, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture])
TMP = Path(tempfile.mkdtemp(prefix="slipper-fuzz-"))   # hypothesis reuses it for every example


@pytest.fixture(scope="module", autouse=True)
def _remove_tmp():
    """The folder and what the loaders left in it go when the module ends (issue 32: 70 files
    were left in the temp folder)."""
    yield
    shutil.rmtree(TMP, ignore_errors=True)

json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-10**6, 10**6)
    | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=20),
    lambda inner: st.lists(inner, max_size=10) | st.dictionaries(st.text(max_size=15), inner,
                                                                  max_size=8),
    max_leaves=30)

CAL_KEYS = ["format", "version", "standing_kg", "twist_right_kg", "twist_left_kg",
            "offset_counts", "scale_kg_per_count", "user_mass_kg", "note", "gait", "created"]


def _only_its_own_error(load, error: type[Exception], name: str, data: bytes) -> None:
    """``load`` a file holding ``data``: it loads, or raises ``error`` in one line."""
    p = TMP / name
    p.write_bytes(data)
    try:
        load(p)
    except error as e:
        assert str(e) and "\n" not in str(e).strip(), repr(e)


@FUZZ
@given(st.binary(max_size=400))
def test_any_bytes_as_a_config_file_are_a_config_error(data):
    _only_its_own_error(load_config, ConfigError, "config.toml", data)


@FUZZ
@given(st.dictionaries(st.sampled_from(["version", "source", "estimator", "sinks", "locomotion",
                                         "dashboard", "poses", "x"]),
                       st.dictionaries(st.text(max_size=12),
                                       st.integers(-5, 70000) | st.floats() | st.text(max_size=8)
                                       | st.lists(st.floats(), max_size=4) | st.booleans(),
                                       max_size=5) | st.integers(0, 5),
                       max_size=5))
def test_any_tables_as_a_config_are_a_config_or_a_config_error(tables):
    lines = []
    for name, value in tables.items():
        if isinstance(value, dict):
            lines.append(f"[{name}]")
            lines += [f"{json.dumps(k)} = {json.dumps(v)}" for k, v in value.items()]
        else:
            lines.insert(0, f"{name} = {value}")
    _only_its_own_error(load_config, ConfigError, "tables.toml",
                        ("\n".join(lines) + "\n").encode())


@FUZZ
@given(st.dictionaries(st.sampled_from(CAL_KEYS), json_values, max_size=11))
def test_any_json_as_a_calibration_is_a_calibration_error(d):
    _only_its_own_error(load_calibration, CalibrationError, "cal.json", json.dumps(d).encode())


@FUZZ
@given(st.binary(max_size=300))
def test_any_bytes_as_a_calibration_file_are_a_calibration_error(data):
    _only_its_own_error(load_calibration, CalibrationError, "cal.bin", data)


@FUZZ
@given(st.lists(st.lists(st.text(alphabet="0123456789.-eE,na", max_size=8), max_size=12),
                max_size=8),
       st.booleans())
@example([["0.01", "1", "2", "3", "4", "5", "6", "7", "8"]], True)     # a good row parses
def test_any_rows_as_a_recording_are_rows_or_a_csv_error(rows, header):
    text = ("t_s,L0,L1,L2,L3,L4,L5,L6,L7\n" if header else "") + "\n".join(
        ",".join(r) for r in rows)

    def read(p: Path) -> None:
        for row in read_load_csv(p):
            assert len(row.loads_kg) == 8

    _only_its_own_error(read, CsvFormatError, "rec.csv", text.encode())


osc_like = st.one_of(
    st.binary(max_size=200),
    st.builds(lambda a, b: b"#bundle\x00" + a + b, st.binary(min_size=8, max_size=8),
              st.binary(max_size=120)),
    st.builds(lambda addr, tags, rest: addr + b"\x00" * (4 - len(addr) % 4) + b"," + tags
              + b"\x00" * (4 - (len(tags) + 1) % 4) + rest,
              st.binary(min_size=1, max_size=12).map(lambda b: b"/" + b.replace(b"\x00", b"")),
              st.text(alphabet="ifsbhtdcrmTFNIS[]", max_size=6).map(str.encode),
              st.binary(max_size=60)),
)


@settings(max_examples=500, deadline=None)
@given(st.lists(osc_like, min_size=1, max_size=5))
def test_any_datagram_on_our_osc_port_is_parsed_or_counted(datagrams):
    from bridge.net.osc_receiver import OscReceiver

    rx = OscReceiver("127.0.0.1", 0)        # bound, not started: the parser is fed directly
    try:
        for data in datagrams:
            rx.feed(data, 0.0)              # never raises, whatever the bytes
        assert rx.malformed <= len(datagrams)
        assert rx.received == len(rx.queue) + rx.dropped
        for _, address, args in rx.queue:
            assert isinstance(address, str) and isinstance(args, tuple)
    finally:
        rx.close()


osc_args = st.lists(
    st.floats(allow_nan=True, allow_infinity=True) | st.floats(-1e6, 1e6)
    | st.integers(-(2**31), 2**31 - 1) | st.text(max_size=12) | st.booleans() | st.none()
    | st.binary(max_size=8), max_size=8).map(tuple)


@settings(max_examples=400, deadline=None)
@given(st.lists(st.tuples(
    st.sampled_from(["/tracking/vrsystem/head/pose", "/tracking/vrsystem/leftwrist/pose",
                     "/tracking/vrsystem/rightwrist/pose", "/VMT/Out/Alive",
                     "/VMT/Out/Unavailable", "/avatar/parameters/x"]) | st.text(max_size=20),
    osc_args), min_size=1, max_size=12))
@example([("/VMT/Out/Alive", ("v1\r\n2",)), ("/VMT/Out/Unavailable", (7, "driver\nbroken")),
          ("/tracking/vrsystem/head/pose", (0.0, 1.6, 0.0, 1e300, float("inf"), 0.0))])
def test_any_osc_message_into_our_handlers_is_taken_or_counted(messages):
    """The handlers after the parser: VRChat's pose output and the VMT driver's status. Any
    address with any arguments is taken, ignored or counted; a pose that comes out is a pose."""
    import math

    from bridge.net.osc_receiver import OscReceiver
    from bridge.sinks.steamvr_driver_shim import VMTSink
    from bridge.sources.vrchat_poses import VRChatPoses
    from tests.helpers import free_udp_port

    rx = OscReceiver("127.0.0.1", 0)        # bound, not started: messages are put in directly
    vmt = VMTSink("127.0.0.1", free_udp_port(), listen_port=None, clock=lambda: 0.1)
    try:
        poses = VRChatPoses(rx)
        for address, args in messages:
            rx.queue.append((0.0, address, args))
        got = poses.poll(0.1)
        assert poses.received + poses.rejected + poses.ignored == len(messages)
        for p in (got.head, got.left_hand, got.right_hand):
            if p is not None:
                assert all(math.isfinite(v) for v in (*p.position, *p.rotation))
                assert math.isclose(sum(q * q for q in p.rotation), 1.0, abs_tol=1e-6)
        vmt.receiver = rx                   # the same messages as the VMT driver's status
        for address, args in messages:
            rx.queue.append((0.0, address, args))
        vmt._read_driver()
        assert isinstance(vmt.driver_state, str) and "\n" not in vmt.driver_state
    finally:
        vmt.receiver = None
        vmt.close()
        rx.close()
