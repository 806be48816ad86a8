"""Issue 32, part 3: a cell that fails without the device saying so, and nobody on the slippers,
read from the loads themselves (bridge/runtime/load_checks.py).

The faults are put into the simulated slippers' loads from 5 s on (the device flags nothing):
a cell that reads 0 (a broken solder joint), one that repeats its last value, one with 3 kg of
noise, one wired backwards. The estimate goes through the pipeline ``run`` uses, calibrated as
``run`` calibrates simulated slippers. The VRChat test sends over real UDP on loopback and
decodes with python-osc; VRChat itself cannot run here.
"""

from __future__ import annotations

import random
import socket

import pytest
from pythonosc.osc_packet import OscPacket

from bridge.protocols.vrchat import MODE_INPUT
from bridge.runtime.health import assess
from bridge.runtime.load_checks import LoadChecks
from bridge.runtime.pipeline import Pipeline
from bridge.runtime.service import Service
from bridge.sinks.vrchat_osc import VRChatSink
from bridge.sources.sim import SimSource
from bridge.sources.sim_model import Realism
from bridge.ui.status_line import format_status
from tests.conftest import GAITPDB_RECORDS

FAULT_AT_S = 5.0
WORDS = {"dead": "reads nothing", "frozen": "stuck at one value", "noisy": "noisy",
         "reversed": "reads an impossible load"}


def _rows(scenario: str, seconds: float | None = 14.0, realism: Realism | None = None,
          script=None):
    src = SimSource(scenario, seconds=seconds, paced=False, realism=realism, script=script)
    return src.first_run_calibration(), [(f.t_s, list(f.values)) for f in src._generate()]


def _with_fault(rows, cell: int, kind: str):
    rng = random.Random(cell)
    held = None
    out = []
    for t, v in rows:
        v = list(v)
        if t >= FAULT_AT_S:
            held = v[cell] if held is None else held
            v[cell] = {"dead": 0.0, "frozen": held, "noisy": v[cell] + rng.gauss(0.0, 3.0),
                       "reversed": -v[cell]}[kind]
        out.append((t, v))
    return out


@pytest.mark.parametrize(("kind", "cell"), [("dead", 1), ("dead", 7), ("frozen", 2),
                                            ("frozen", 4), ("noisy", 0), ("noisy", 6),
                                            ("reversed", 3), ("reversed", 5)])
def test_a_failing_cell_is_named_and_no_turn_comes_of_it(kind, cell):
    cal, rows = _rows("walk_forward", realism=Realism(rollover=1.0, wobble=0.2))
    pipe = Pipeline(cal)
    found_at = None
    rigs = []
    for t, v in _with_fault(rows, cell, kind):
        rigs += pipe.step(v, t)
        assert pipe.checks is not None
        assert not pipe.checks.bad & ~(1 << cell), f"another cell flagged at {t:.2f} s"
        if found_at is None and pipe.checks.bad:
            found_at = t
    assert found_at is not None and found_at - FAULT_AT_S < 2.0
    text = pipe.describe_cells()
    assert f"L{cell} " in text and WORDS[kind] in text
    # estimated around as a flagged cell: no turn from nowhere, and the walk goes on
    h0 = next(r.heading_deg for r in rigs if r.t_s >= FAULT_AT_S)
    assert max(abs(r.heading_deg - h0) for r in rigs if r.t_s >= FAULT_AT_S) <= 10.0
    assert rigs[-1].travel.position[2] > 2.0


def test_a_cell_that_works_again_is_trusted_again():
    cal, rows = _rows("walk_forward")
    pipe = Pipeline(cal)
    flagged = []
    for t, v in rows:
        if FAULT_AT_S <= t < FAULT_AT_S + 3.0:
            v[1] = 0.0                     # a loose connector, pushed back in 3 s later
        pipe.step(v, t)
        flagged.append((t, pipe.checks.bad))
    assert any(bad for t, bad in flagged if t < FAULT_AT_S + 3.0)
    assert not any(bad for t, bad in flagged if t > FAULT_AT_S + 5.0)


@pytest.mark.parametrize("realism", [None, Realism(rollover=1.5, wobble=0.3),
                                     Realism(drift_kg_per_min=1.5), Realism(asymmetry=0.6)])
def test_healthy_slippers_are_never_flagged(realism):
    cal, rows = _rows("tour", seconds=None, realism=realism)
    checks = LoadChecks(cal.standing_kg)
    for t, v in rows:
        assert checks.update(v, t) == 0, f"{checks.reasons} at {t:.2f} s"
        assert not checks.held, f"held at {t:.2f} s"


@pytest.mark.realdata
def test_real_walks_are_never_flagged(gaitpdb_dir):
    """The four records the tests read (benchmarks/cell_faults.py reads all 28)."""
    from bridge.offline.gaitpdb import load_record
    for name in GAITPDB_RECORDS:
        path = gaitpdb_dir / f"{name}.txt"
        rows = load_record(path).rows()
        t0 = rows[0][0]
        first = [r[1] for r in rows if r[0] < t0 + 2.0]
        checks = LoadChecks([sum(v[k] for v in first) / len(first) for k in range(8)])
        for t, v, *_ in rows:
            assert checks.update(v, t) == 0, f"{path.name}: {checks.reasons} at {t:.2f} s"
            assert not checks.held, f"{path.name}: held at {t:.2f} s"


def test_nobody_on_the_slippers_moves_nothing_and_says_so():
    """Walk, step off for 3 s, step back on and walk: while nobody stands VRChat gets its axes
    at 0 and no tracker, the status says so, and the walk then goes on."""
    script = [("stand", 3.0), ("walk_forward", 3.0), ("empty", 3.0), ("stand", 1.0),
              ("walk_forward", 3.0)]
    src = SimSource(script=script, paced=False)
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.setblocking(False)
    sink = VRChatSink("127.0.0.1", rx.getsockname()[1], mode=MODE_INPUT, rate_hz=0)
    svc = Service(src, [sink], calibration=src.first_run_calibration())
    seen = []          # (sim time, address, args) in arrival order
    said = {}
    try:
        while svc.tick():
            t = svc.stats.last_rig.t_s if svc.stats.last_rig is not None else 0.0
            while True:
                try:
                    data = rx.recv(65536)
                except BlockingIOError:
                    break
                for m in OscPacket(data).messages:
                    seen.append((t, m.message.address, tuple(m.message.params)))
            if 7.5 <= t < 7.51:
                st = svc.status()
                said = {"line": format_status(st), "summary": assess(st, st.wall_s).summary,
                        "occupied": st.occupied}
    finally:
        svc.close()
        rx.close()
    vertical = [(t, a[0]) for t, addr, a in seen if addr == "/input/Vertical"]
    assert any(v > 0.05 for t, v in vertical if t < 6.0)            # walked
    before = [v for t, v in vertical if t < 7.0]
    assert before[-1] == 0.0                                          # put to rest ...
    assert not any(v != 0.0 for t, v in vertical if 6.6 <= t < 9.0)  # ... and kept there
    assert not any(addr.startswith("/tracking/trackers/") for t, addr, _ in seen
                   if 6.6 <= t < 9.0)                                 # no tracker moves
    assert any(v > 0.05 for t, v in vertical if t > 10.5)             # walks again
    assert said["occupied"] is False
    assert "nobody on the slippers" in said["line"] and "nobody" in said["summary"]
