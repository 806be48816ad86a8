"""File faults (issue 10): damaged config and calibration files, a full disk while saving them and
while recording.

Real files throughout, and real ENOSPC from the kernel: writes that should meet a full disk go to
/dev/full. What is simulated, where a test says so, is only *which* file sits on the full disk,
or the moment it fills. One recording test fills a real filesystem: a small tmpfs mounted in a
mount namespace of its own (root and unshare; CI has both). One test uses a real file-size
limit (RLIMIT_FSIZE) instead, the only way to have the kernel write half a row and then refuse
the rest without a mount.
"""

from __future__ import annotations

import json
import logging
import os
import shlex
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from bridge.config import load_config, save_values
from bridge.core.calibration import Calibration, save_calibration
from bridge.core.errors import ConfigError
from bridge.devtools.mock_vrchat import MockVRChat
from bridge.protocols.csv_formats import read_load_csv
from bridge.runtime.service import Service
from bridge.sinks.recorder import RecorderSink, meta_path
from bridge.sinks.vrchat_osc import VRChatSink
from bridge.sources.sim import SimSource
from bridge.ui.signals import EXIT_RECORDING_STOPPED
from tests.helpers import free_udp_port, wait_for

LINUX = sys.platform.startswith("linux")
on_linux = pytest.mark.skipif(not LINUX, reason="/dev/full and prlimit() are Linux's")
BRIDGE = [sys.executable, "-m", "bridge"]
QUIET = ["--no-vrchat", "--no-oscquery", "--no-openvr"]


def _mkstemp_on_a_full_disk(real=tempfile.mkstemp):
    """mkstemp whose file is real (so its clean-up is real too) but whose descriptor writes to
    /dev/full: the first flush meets a real ENOSPC from the kernel."""
    def mkstemp(*args, **kwargs):
        fd, path = real(*args, **kwargs)
        full = os.open("/dev/full", os.O_WRONLY)
        os.dup2(full, fd)
        os.close(full)
        return fd, path
    return mkstemp


def temp_files_on_a_full_disk() -> None:
    """From now on every atomic write's temporary file is on a "full disk" (for a subprocess;
    simulated: that the folder's disk is full)."""
    tempfile.mkstemp = _mkstemp_on_a_full_disk()   # type: ignore[assignment]


@pytest.fixture
def full_disk(monkeypatch):
    """Call it to fill the disk, after the test has set up its files."""
    return lambda: monkeypatch.setattr(tempfile, "mkstemp", _mkstemp_on_a_full_disk())


def _one_line(msg: str) -> bool:
    return bool(msg) and "\n" not in msg.strip() and "Traceback" not in msg


def _config_with_a_backup(folder: Path) -> tuple[Path, Path]:
    """A config saved twice by the dashboard's Save: the file and its .bak."""
    p = folder / "config.toml"
    p.write_text('version = 2\n[source]\nurl = "COM3"  # my slippers\n')
    save_values(p, {"body": {"height_m": 1.80}})
    save_values(p, {"estimator": {"theta_max_deg": 60.0}})
    return p, folder / "config.toml.bak"


# --- config ------------------------------------------------------------------------------------

DAMAGE = {
    "cut to nothing": lambda b: b"",
    "cut mid-key": lambda b: b[:b.index(b"height_m") + 4],
    "tail of NULs": lambda b: b[:20] + b"\0" * (len(b) - 20),   # a crash under delayed allocation
    "not text": lambda b: b"\xff\xfe\x00\x81" + b[4:],
}


@pytest.mark.parametrize("damage", DAMAGE)
def test_a_damaged_config_is_one_line_and_neither_it_nor_its_backup_is_replaced(tmp_path, damage):
    """Real files. A config cut short or damaged: loading it is one line naming the file, what is
    wrong and where the last good one is; the dashboard's Save refuses to write over it (so the
    .bak, the last good file, is not replaced by the damaged one)."""
    p, bak = _config_with_a_backup(tmp_path)
    p.write_bytes(DAMAGE[damage](p.read_bytes()))
    damaged, good = p.read_bytes(), bak.read_bytes()
    with pytest.raises(ConfigError) as e:
        load_config(p)
    msg = str(e.value)
    assert _one_line(msg) and msg.startswith(f"{p}: ") and str(bak) in msg, msg
    with pytest.raises(ConfigError):
        save_values(p, {"body": {"height_m": 1.75}})
    assert p.read_bytes() == damaged and bak.read_bytes() == good


def test_the_run_command_refuses_an_empty_config_rather_than_running_on_defaults(tmp_path):
    """A real process and file. A config.toml cut to nothing used to be read as 'all defaults':
    the bridge started the simulated tour instead of the user's slippers, without a word."""
    p = tmp_path / "config.toml"
    p.write_bytes(b"")
    r = subprocess.run([*BRIDGE, "run", "--config", str(p), "--seconds", "1", *QUIET],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, r.stdout + r.stderr
    assert _one_line(r.stderr) and f"{p}: the file is empty" in r.stderr
    assert p.read_bytes() == b""


@on_linux
def test_a_full_disk_while_saving_the_config_keeps_the_file_and_its_backup(tmp_path, full_disk):
    """Real ENOSPC (/dev/full) for the new file and the new backup; simulated: which disk is full.
    The dashboard's Save fails naming the file; both old files stay byte for byte, no temp file
    is left, and the change can be saved again once there is room."""
    p, bak = _config_with_a_backup(tmp_path)
    before = {f.name: f.read_bytes() for f in tmp_path.iterdir()}
    full_disk()
    with pytest.raises(OSError) as e:
        save_values(p, {"body": {"height_m": 1.60}})
    assert e.value.strerror == os.strerror(28) and e.value.filename in (str(p), str(bak))
    assert {f.name: f.read_bytes() for f in tmp_path.iterdir()} == before
    assert load_config(p).body.height_m == 1.80


# --- calibration -------------------------------------------------------------------------------

GOOD = Calibration.from_standing([8.0, 9.0, 9.5, 8.5, 8.2, 9.1, 9.4, 8.3])


CAL_DAMAGE = {
    "cut to nothing": DAMAGE["cut to nothing"],
    "cut short": lambda b: b[:57],
    "tail of NULs": DAMAGE["tail of NULs"],
}


@pytest.mark.parametrize("damage", CAL_DAMAGE)
def test_run_with_a_damaged_calibration_is_one_line_and_leaves_the_file(tmp_path, damage):
    """A real process and file, damaged the ways a crash or a full disk leave a file (nothing,
    a head, the right length of zeros): one line naming the file and saying to calibrate again,
    exit 2, the file as it was (for the user to look at)."""
    p = save_calibration(GOOD, tmp_path / "calibration.json")
    p.write_bytes(CAL_DAMAGE[damage](p.read_bytes()))
    damaged = p.read_bytes()
    r = subprocess.run([*BRIDGE, "run", "--source", "sim://stand?units=counts&paced=0&seconds=1",
                        "--calibration", str(p), *QUIET], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 2 and _one_line(r.stderr), r.stderr
    assert f"{p}: not valid JSON" in r.stderr and "calibrate again" in r.stderr
    assert p.read_bytes() == damaged


@on_linux
def test_calibrate_onto_a_full_disk_keeps_the_previous_calibration(tmp_path):
    """A real process running the whole 'calibrate' on simulated raw-count slippers, with its
    atomic writes' temporary files on /dev/full (real ENOSPC; simulated: which disk is full, set
    up inside the process before main() runs). One line naming the file, exit 2, the previous
    calibration byte for byte, no temporary file left."""
    p = save_calibration(GOOD, tmp_path / "calibration.json")
    before = p.read_bytes()
    code = ("from tests.test_faults_files import temp_files_on_a_full_disk as full; full(); "
            "from bridge.ui.cli import main; raise SystemExit(main(['calibrate', '--source', "
            "'sim://stand?units=counts&seed=3&mass_kg=80&paced=0', '--mass', '80', "
            f"'--countdown', '0.2', '--out', {str(p)!r}]))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=90,
                       cwd=Path(__file__).resolve().parents[1])
    assert r.returncode == 2, r.stdout + r.stderr
    assert _one_line(r.stderr) and f"{p}: cannot write the calibration (No space left" in r.stderr
    assert "previous calibration" in r.stderr
    assert p.read_bytes() == before and [f.name for f in tmp_path.iterdir()] == [p.name]


# --- recording ---------------------------------------------------------------------------------

@on_linux
def test_a_disk_that_fills_mid_recording_stops_the_recording_not_the_bridge(tmp_path, caplog):
    """A real service: simulated slippers walking, a VRChat sink sending to a mock VRChat on
    loopback, and the recorder writing a real file. After 300 frames the recorder's file
    descriptor is pointed at /dev/full (real ENOSPC from the kernel; simulated: the moment the
    disk fills). The recording stops with one logged, counted error naming the file; the
    service goes on ticking and VRChat goes on receiving; the rows written are whole and
    replay, and the sidecar says how many there are and why it stopped."""
    from tests.helpers import baseline_ticks

    rec_path = tmp_path / "walk.csv"
    before_full, after_full = 300, 200         # frames recorded, then ticks with the disk full
    assert baseline_ticks() < before_full      # the estimate runs before the disk fills
    with MockVRChat("127.0.0.1", 0) as mock:
        rec = RecorderSink(rec_path, source_url="sim://walk_forward")
        vrchat = VRChatSink("127.0.0.1", mock.port)
        svc = Service(SimSource("walk_forward", paced=False), [vrchat, rec])
        try:
            while rec.written < before_full:
                assert svc.tick()
            assert svc.ready, f"the baseline ({baseline_ticks()} frames) should be taken by now"
            full = os.open("/dev/full", os.O_WRONLY)
            os.dup2(full, rec._f.fileno())
            os.close(full)
            time.sleep(0.3)          # let what was sent land: how much is in flight is unknown
            received = mock.packets
            with caplog.at_level(logging.ERROR):
                for _ in range(after_full):
                    assert svc.tick()
            assert svc.stats.frames == before_full + after_full and vrchat.errors == 0
            wait_for(lambda: mock.packets >= received + 100, 10, "VRChat to go on receiving")
        finally:
            svc.close()
    assert rec.written == before_full and rec.errors == 1 and rec.stopped
    errors = [r.getMessage() for r in caplog.records if r.levelno >= logging.ERROR]
    assert len(errors) == 1, errors
    assert str(rec_path) in errors[0] and "No space left on device" in errors[0]
    assert f"recording stopped after {before_full} frames" in errors[0]
    assert "No space left on device" in rec.state()
    rows = list(read_load_csv(rec_path))
    assert len(rows) == before_full
    meta = json.loads(meta_path(rec_path).read_text())
    assert meta["frames"] == before_full and meta["complete"] is False
    assert meta["stopped"] == "No space left on device" and meta["calibration"]


@on_linux
def test_a_disk_that_fills_keeps_a_sidecar_that_counts_the_rows(tmp_path):
    """A real full disk: ``record`` writes into a 256 kB tmpfs mounted in a mount namespace of
    its own (unshare -m), until the kernel says ENOSPC. The rows before are kept and replay,
    and the sidecar says how many there are and why it stopped, as docs/formats.md promises;
    before issue 32 its atomic rewrite found no room and it kept ``frames: 0`` and no reason."""
    from tests.helpers import require_mount_namespace

    require_mount_namespace()
    disk, out = tmp_path / "disk", tmp_path / "out"
    disk.mkdir()
    out.mkdir()
    bridge = " ".join(shlex.quote(a) for a in BRIDGE)
    script = (f"mount -t tmpfs -o size=256k tmpfs {disk} && "
              f"{bridge} record --source 'sim://walk_forward?paced=0&seconds=120' "
              f"{' '.join(QUIET)} {disk}/walk.csv; echo $? > {out}/rc; cp {disk}/* {out}/")
    r = subprocess.run(["unshare", "-m", "sh", "-c", script], capture_output=True, text=True,
                       timeout=120)
    assert (out / "rc").exists(), r.stderr
    assert "No space left on device" in r.stderr
    rows = list(read_load_csv(out / "walk.csv"))
    meta = json.loads((out / "walk.csv.meta.json").read_text())
    assert 100 < len(rows) < 12000            # it filled before the walk's end
    assert meta["frames"] == len(rows) and meta["complete"] is False
    assert meta["stopped"] == "No space left on device" and meta["calibration"]


@on_linux
def test_recording_onto_a_full_device_is_one_line_at_start(tmp_path):
    """A real process recording to a real full device: rec.csv is a link to /dev/full, so the
    recorder's own open() and write() meet ENOSPC. It cannot record at all, so it does not start:
    one line naming the file, exit 2."""
    rec = tmp_path / "rec.csv"
    rec.symlink_to("/dev/full")
    r = subprocess.run([*BRIDGE, "record", "--source", "sim://stand?paced=0&seconds=1", *QUIET,
                        str(rec)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and _one_line(r.stderr), r.stderr
    assert f"{rec}: cannot record there (No space left on device)" in r.stderr


@on_linux
def test_a_half_row_at_the_file_size_limit_is_cut_off_and_the_bridge_runs_on(tmp_path):
    """A real process, file, signal and mock VRChat on loopback. The process gets a real file-size
    limit (RLIMIT_FSIZE, 16 KiB) just after it starts: the kernel writes the row that crosses it
    only in part and refuses the rest (EFBIG; a full disk behaves the same, with ENOSPC). The
    recording stops with one error line naming the file, the half row is cut off, VRChat keeps
    receiving, and SIGTERM still ends the run cleanly with the recording replayable."""
    import resource

    limit = 16 * 1024
    rec = tmp_path / "walk.csv"
    with MockVRChat("127.0.0.1", 0) as mock:
        p = subprocess.Popen([*BRIDGE, "run", "--source", "sim://walk_forward", "--record",
                              str(rec), "--vrchat", f"127.0.0.1:{mock.port}", "--no-oscquery",
                              "--no-openvr", "--vrchat-listen", str(free_udp_port())],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            resource.prlimit(p.pid, resource.RLIMIT_FSIZE, (limit, limit))
            wait_for(lambda: meta_path(rec).exists() and "stopped" in meta_path(rec).read_text(),
                     30, "the recording to stop at the file-size limit")
            received = mock.packets
            wait_for(lambda: mock.packets >= received + 50, 30, "VRChat to go on receiving")
            assert p.poll() is None
        finally:
            p.send_signal(signal.SIGTERM)
            _, err = p.communicate(timeout=30)
    # stopped cleanly, and says so in its exit status: the recording asked for is incomplete
    assert p.returncode == EXIT_RECORDING_STOPPED, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len([ln for ln in lines if ln.startswith("ERROR")]) == 1, err
    assert f"{rec}: cannot write (File too large)" in err
    assert f"warning: the recording {rec} stopped after" in err
    data = rec.read_bytes()
    assert 0 < len(data) <= limit and data.endswith(b"\n")
    meta = json.loads(meta_path(rec).read_text())
    assert len(list(read_load_csv(rec))) == meta["frames"] > 10
    assert meta["complete"] is False and meta["stopped"] == "File too large"
