"""The command line as a user meets it: real processes, a real pty for the live status line."""

import csv
import json
import os
import pty
import re
import select
import shutil
import signal
import subprocess
import sys
import time

import pytest

from bridge.protocols.csv_formats import INPUT_COLUMNS, OUTPUT_COLUMNS
from tests.helpers import free_udp_port, sim_frame_count, wait_for

BRIDGE = [sys.executable, "-m", "bridge"]
QUIET = ["--no-vrchat", "--no-oscquery"]     # runs that test something else than the outputs


def run(*args, timeout=60, **kw):
    return subprocess.run([*BRIDGE, *args], capture_output=True, text=True, timeout=timeout,
                          **kw)


def test_console_script_is_installed():
    exe = shutil.which("slipper-bridge")
    assert exe, "pip install should put 'slipper-bridge' on PATH"
    out = subprocess.run([exe, "--version"], capture_output=True, text=True, timeout=30)
    assert out.returncode == 0 and out.stdout.startswith("slipper-bridge ")


def test_record_then_replay(tmp_path):
    rec = tmp_path / "walk.csv"
    r = run("record", "--source", "sim://walk_forward?seconds=5&paced=0", *QUIET, str(rec))
    assert r.returncode == 0, r.stderr
    n = sim_frame_count("walk_forward", 5)
    rows = list(csv.reader(rec.open()))
    assert tuple(rows[0][:9]) == INPUT_COLUMNS and len(rows) == 1 + n
    meta = json.loads((tmp_path / "walk.csv.meta.json").read_text())
    assert meta["complete"] and meta["frames"] == n and meta["calibration"]["standing_kg"]

    out = tmp_path / "est.csv"
    r = run("replay", str(rec), "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert f"{n} rows" in r.stdout and "frames/s" in r.stdout
    assert "calibration: walk.csv.meta.json" in r.stdout   # the live run's baseline is reused
    est = list(csv.DictReader(out.open()))
    assert tuple(next(csv.reader(out.open()))[:16]) == OUTPUT_COLUMNS
    assert len(est) == n
    assert float(est[-1]["waist_z"]) > 1.5 > float(est[0]["waist_z"])
    assert {e["contact_r"] for e in est} == {"0", "1"}


def _travel_heading(stdout: str) -> tuple[float, float]:
    m = re.search(r"heading\s+([-+\d.]+) deg .* travel\s+([\d.]+) m", stdout)
    assert m, stdout
    return float(m.group(2)), float(m.group(1))


def test_calibrate_then_run_on_raw_counts_uses_the_saved_file(isolated_config):
    sim = "seed=3&mass_kg=80&paced=0"
    cal = isolated_config / "calibration.json"
    r = run("calibrate", "--source", f"sim://stand?units=counts&{sim}", "--mass", "80",
            "--cell-mass", "5", "--countdown", "0.5", "--out", str(cal))
    assert r.returncode == 0, r.stderr + r.stdout
    assert "[1/13] tare" in r.stdout and "Calibration complete." in r.stdout
    assert "[2/13] scale_0" in r.stdout
    assert json.loads(cal.read_text())["offset_counts"]
    # no --calibration: a raw-count source takes the file calibrate wrote
    counts = run("run", "--source", f"sim://walk_forward?units=counts&{sim}&seconds=6", *QUIET)
    kg = run("run", "--source", f"sim://walk_forward?{sim}&seconds=6", *QUIET)
    assert counts.returncode == 0 == kg.returncode, counts.stderr + kg.stderr
    travel_c, heading_c = _travel_heading(counts.stdout)
    travel_k, heading_k = _travel_heading(kg.stdout)
    assert travel_c == pytest.approx(travel_k, rel=0.1) and travel_k > 1.5
    assert abs(heading_c - heading_k) < 6.0
    # without any calibration the raw codes cannot be turned into kg (first_run=0: a simulated
    # user who skipped the calibration a new user takes)
    cal.unlink()
    r = run("run", "--source", f"sim://walk_forward?units=counts&{sim}&seconds=1&first_run=0",
            *QUIET)
    assert r.returncode == 2 and "calibrate" in r.stderr


def test_calibrate_sim_refuses_to_replace_the_real_calibration(isolated_config):
    r = run("calibrate", "--source", "sim://stand?paced=0", "--countdown", "0.2")
    assert r.returncode == 2 and "--out" in r.stderr
    assert not (isolated_config / "calibration.json").exists()


@pytest.mark.parametrize(("args", "words"), [
    (["run", "--source", "sim://moonwalk"], "unknown scenario"),
    (["run", "--source", "sim://tour?rate_hz=fast"], "rate_hz='fast' is not a number"),
    (["run", "--source", "sim://tour?colour=red"], "unknown option 'colour'"),
    (["run", "--source", "teleport://x"], "unknown source type"),
    (["run", "--source", "replay://nope.csv"], "nope.csv: no such file"),
    (["replay", "missing.csv", "--out", "x.csv"], "missing.csv: no such file"),
    (["run", "--calibration", "nope.json"], "no such file (named by --calibration)"),
    (["run", "--no-vrcht"], "did you mean --no-vrchat?"),
    (["run", "--dashbord-port", "3"], "did you mean --dashboard-port?"),
    (["run", "--vrchat", "localhost:99999"], "99999 is not a port"),
    (["run", "--config", "missing.toml"], "no such config file"),
    (["calibrate", "--source", "sim://stand", "--mass", "4000", "--out", "c.json"], "--mass"),
    (["calibrate", "--source", "sim://stand", "--mass", "400", "--out", "c.json"],
     "--mass 400: give your body mass in kg (15-300)"),
    (["calibrate", "--source", "sim://stand?paced=0", "--cell-mass", "5", "--out", "c.json"],
     "--cell-mass needs a source of raw HX711 codes; sim://stand"),
    (["record", "--source", "sim://stand?paced=0&seconds=1", *QUIET, "no/such/dir/r.csv"],
     "No such file or directory"),
])
def test_user_errors_are_one_clear_line(tmp_path, args, words):
    r = run(*args, cwd=tmp_path)
    assert r.returncode == 2
    assert words in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_the_small_mistakes_of_issue_32_each_get_their_own_line(tmp_path):
    """A folder that cannot take the output names the output, not the temporary file beside
    it; an unquoted text value in the config is told to quote it."""
    rec = tmp_path / "rec.csv"
    r = run("record", "--source", "sim://stand?paced=0&seconds=3", *QUIET, str(rec))
    assert r.returncode == 0, r.stderr
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        r = run("replay", str(rec), "--out", str(locked / "x.csv"))
    finally:
        locked.chmod(0o700)
    if os.geteuid() != 0:        # root writes anywhere; /sys refuses even root
        assert r.returncode == 2 and f"{locked / 'x.csv'}: Permission denied" in r.stderr
    r = run("replay", str(rec), "--out", "/sys/x.csv")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "/sys/x.csv: " in r.stderr and ".tmp" not in r.stderr
    bad = tmp_path / "c.toml"
    bad.write_text("version = 3\n[source]\nurl = COM3\n")
    r = run("run", "--config", str(bad))
    assert r.returncode == 2 and 'a text value needs quotes: url = "COM3"' in r.stderr


def test_replay_refuses_to_overwrite_its_input(tmp_path):
    rec = tmp_path / "walk.csv"
    assert run("record", "--source", "sim://step?seconds=1&paced=0", *QUIET,
               str(rec)).returncode == 0
    before = rec.read_bytes()
    r = run("replay", str(rec), "--out", str(rec))
    assert r.returncode == 2 and "overwrite" in r.stderr
    r = run("record", "--source", f"replay://{rec}?paced=0", *QUIET, str(rec))
    assert r.returncode == 2 and "destroy" in r.stderr
    assert rec.read_bytes() == before


def test_replay_of_a_spreadsheet_export_with_a_bom(tmp_path):
    rows = ["\ufefft,L0,L1,L2,L3,L4,L5,L6,L7"] + [
        f"{i / 100:.2f}," + ",".join(["8.75"] * 8) for i in range(300)]
    src = tmp_path / "excel.csv"
    src.write_text("\r\n".join(rows) + "\r\n", encoding="utf-8")
    r = run("replay", str(src), "--out", str(tmp_path / "o.csv"))
    assert r.returncode == 0, r.stderr
    # no warning about the file (the one saying it has no walk calibration is the estimator's)
    assert "300 rows" in r.stdout
    assert not [ln for ln in r.stderr.splitlines()
                if "warning" in ln and "no walk calibration" not in ln], r.stderr


def test_replay_warns_when_the_baseline_window_is_not_still(tmp_path, gaitpdb_dir):
    rec = tmp_path / "walk.csv"
    assert run("import-gaitpdb", str(gaitpdb_dir / "JuCo01_01.txt"), str(rec)).returncode == 0
    r = run("replay", str(rec), "--out", str(tmp_path / "o.csv"))
    assert r.returncode == 0 and "are not still" in r.stderr


def test_malformed_recording_names_the_line(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("t,L0,L1,L2,L3,L4,L5,L6,L7\n0,1,1,1,1,1,1,1,1\n0.01,1,1,one,1,1,1,1,1\n"
                   "0.02,1,1,1,1,1,1,1,1\n")     # not the last row: not a cut end
    r = run("replay", str(bad), "--out", str(tmp_path / "o.csv"))
    assert r.returncode == 2 and f"{bad}:3: L2 is 'one'" in r.stderr
    assert not (tmp_path / "o.csv").exists()          # no half-written output


def _read_pty(fd, seconds):
    buf = b""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        r, _, _ = select.select([fd], [], [], 0.2)
        if r:
            try:
                chunk = os.read(fd, 4096)
            except OSError:
                break
            if not chunk:
                break
            buf += chunk
    return buf.decode(errors="replace")


def test_live_status_line_on_a_terminal_quiet_otherwise():
    master, slave = pty.openpty()
    p = subprocess.Popen([*BRIDGE, "run", "--source", "sim://walk_forward", "--seconds", "4",
                          *QUIET],
                         stdout=slave, stderr=slave, stdin=subprocess.DEVNULL)
    os.close(slave)
    text = _read_pty(master, 30)
    p.wait(timeout=30)
    os.close(master)
    assert p.returncode == 0
    updates = [u for u in text.split("\r") if "Hz" in u]
    assert len(updates) >= 5                                  # rewritten several times a second
    # the simulated user calibrated first (no baseline to wait for), walk included
    assert not any("baseline: stand still" in u or "no walk calibration" in u for u in updates)
    assert any("feet R:" in u and "heading" in u for u in updates)
    # without a terminal only the one-line summary is printed
    r = run("run", "--source", "sim://stand?paced=0&seconds=3", *QUIET)
    assert r.returncode == 0 and "\r" not in r.stdout + r.stderr
    assert r.stdout.count("\n") == 1 and r.stdout.startswith("stopped after")


def test_sigterm_stops_cleanly_and_keeps_the_recording(tmp_path):
    rec = tmp_path / "r.csv"
    p = subprocess.Popen([*BRIDGE, "record", "--source", "sim://step", *QUIET, str(rec)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and (
            not rec.exists() or rec.read_text().count("\n") < 50):
        time.sleep(0.1)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=30)
    assert p.returncode == 0, err
    text = rec.read_text()
    assert text.endswith("\n") and len(text.splitlines()) > 20
    assert json.loads((tmp_path / "r.csv.meta.json").read_text())["complete"] is True


def test_demo_plays_the_tour_into_the_mock_vrchat():
    r = run("demo", "--seconds", "12", timeout=90)
    assert r.returncode == 0, r.stderr
    out = r.stdout
    assert "0 invalid" in out
    m = re.search(r"/input/Vertical\s+min ([-+\d.]+)\s+max ([-+\d.]+)\s+last ([-+\d.]+)", out)
    assert m and float(m.group(2)) > 0.2 and float(m.group(3)) == 0.0
    assert "/input/LookHorizontal" in out


def test_status_line_shows_what_goes_out_to_vrchat():
    master, slave = pty.openpty()
    p = subprocess.Popen([*BRIDGE, "run", "--source", "sim://walk_forward", "--seconds", "4",
                          "--no-oscquery", "--vrchat", "127.0.0.1:9",
                          "--vrchat-listen", str(free_udp_port())],
                         stdout=slave, stderr=slave, stdin=subprocess.DEVNULL)
    os.close(slave)
    text = _read_pty(master, 30)
    p.wait(timeout=30)
    os.close(master)
    assert p.returncode == 0
    last = [u for u in text.split("\r") if "vrchat:" in u][-1]
    assert "-> 127.0.0.1:9 (--vrchat)" in last and "/s V+" in last
    # nothing listens on port 9: said so, not an error (issue 18)
    assert "nothing listens" in last and "errors" not in last


def test_ctrl_c_or_sigterm_leaves_vrchat_standing_still():
    from bridge.devtools.mock_vrchat import MockVRChat

    with MockVRChat("127.0.0.1", 0, keep_history=True) as mock:
        p = subprocess.Popen([*BRIDGE, "run", "--source", "sim://walk_forward", "--vrchat",
                              f"127.0.0.1:{mock.port}", "--no-oscquery",
                              "--vrchat-listen", str(free_udp_port())],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        wait_for(lambda: (v := mock.last("/input/Vertical")) and v[0] > 0.2, 30,
                 "the bridge to walk (/input/Vertical above 0.2)")
        p.send_signal(signal.SIGINT)                   # what Ctrl-C sends
        _, err = p.communicate(timeout=30)
        assert p.returncode == 0, err
        axes = ("/input/Vertical", "/input/Horizontal", "/input/LookHorizontal")
        wait_for(lambda: all(mock.last(axis) == (0.0,) for axis in axes), 10,
                 "VRChat's axes zeroed at exit")
        assert mock.invalid == 0


def test_without_a_console_errors_go_to_the_log_file(tmp_path, isolated_config):
    """Under pythonw.exe (the tray started by SteamVR on Windows) there is no stdout or stderr:
    a start-up error must neither crash on them nor vanish; it lands in the log file."""
    import subprocess
    import sys

    bad = tmp_path / "bad.toml"
    bad.write_text("version = 2\n[sinks.vrchat]\nport = 70000\n")
    code = ("import sys; sys.stdout = sys.stderr = None; from bridge.ui.cli import main; "
            f"raise SystemExit(main(['run', '--config', {str(bad)!r}]))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert r.stdout == "" and r.stderr == ""
    log = (isolated_config / "logs" / "slipper-bridge.log").read_text()
    assert "sinks.vrchat.port: 70000 is not a port" in log


def test_replay_and_config_take_the_improved_mode(tmp_path):
    rec = tmp_path / "walk.csv"
    r = run("record", "--source",
            "sim://walk_forward?seconds=20&paced=0&rollover=1&asymmetry=0.3", *QUIET, str(rec))
    assert r.returncode == 0, r.stderr
    headings = {}
    for mode in ("paper", "improved"):
        out = tmp_path / f"{mode}.csv"
        r = run("replay", str(rec), "--out", str(out), "--mode", mode)
        assert r.returncode == 0, r.stderr
        m = re.search(r"heading ([-+\d.]+) deg", r.stdout)
        assert m, r.stdout
        headings[mode] = float(m.group(1))
    # straight walking with a real roll-over: the paper turns, the improved mode does not
    assert abs(headings["paper"]) > 20.0 and abs(headings["improved"]) < 3.0
    cfg = tmp_path / "config.toml"
    cfg.write_text('version = 2\n[estimator]\nmode = "improved"\n')
    r = run("config", "validate", "--config", str(cfg))
    assert r.returncode == 0, r.stderr
    cfg.write_text('version = 2\n[estimator]\nmode = "better"\n')
    r = run("config", "validate", "--config", str(cfg))
    assert r.returncode == 2 and "choose one of paper, improved" in r.stderr


# -- issue 18: a newcomer's mistakes get one line that names what to change -----------------------
@pytest.mark.parametrize(("args", "words"), [
    (["run", "--seconds", "-1"], "argument --seconds: -1: expected a duration above 0 seconds"),
    (["run", "--height", "17"], "argument --height: 17: not a plausible body height"),
    (["demo", "--seconds", "nan"], "argument --seconds: nan"),
    (["mock-vrchat", "--port", "99999"], "argument --port: 99999: not a port (1-65535)"),
    (["mock-vrchat", "--host", "nosuch.invalid", "--seconds", "1"],
     "'nosuch.invalid' is an unknown host name"),
    (["ports", "/dev/ttyNOPE-slipper"], "/dev/ttyNOPE-slipper"),
    (["config", "validate", "--config", "nope.toml"], "slipper-bridge config init"),
    (["import-gaitpdb", "nope.txt", "out.csv"], "nope.txt: no such file"),
    (["calibrate", "--source", "sim://stand?units=counts", "--out", "no/such/dir/cal.json",
      "--countdown", "0"], "the folder no/such/dir does not exist"),
])
def test_a_mistake_is_one_line_naming_the_option(tmp_path, args, words):
    r = run(*args, cwd=tmp_path, timeout=30)
    out = r.stdout + r.stderr
    assert r.returncode != 0, out
    assert words in out, out
    assert "Traceback" not in out
    if args[0] == "ports":
        assert "cannot open it: no such port" in out
    if args[0] == "calibrate":
        assert "hold" not in out          # refused before the capture, not after it


def test_openvr_without_steamvr_is_not_noise_on_the_console(tmp_path):
    pytest.importorskip("openvr")      # the test extra installs it; SteamVR is not here
    r = run("run", "--source", "sim://stand?seconds=1&paced=0", *QUIET, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "VR Path Registry" not in r.stdout + r.stderr


def test_record_only_records_and_keeps_an_existing_recording(tmp_path):
    """Issue 18: record sends nothing to VRChat, advertises nothing, serves no dashboard, and
    replaces an earlier recording only with --force."""
    from tests.osc_capture import OscCapture

    rec = tmp_path / "take.csv"
    with OscCapture(9000) if _free_udp(9000) else OscCapture() as vrchat:
        r = run("record", "--source", "sim://stand?seconds=3&paced=0", "--no-openvr",
                str(rec), cwd=tmp_path)
        vrchat.settle(0.5)
        assert r.returncode == 0, r.stderr
        assert vrchat.packets == 0 or vrchat.port != 9000
    assert "OSCQuery" not in r.stdout + r.stderr and "Dashboard" not in r.stdout + r.stderr
    assert "VRChat OSC ->" not in r.stdout + r.stderr
    first = rec.read_text()
    r = run("record", "--source", "sim://step?seconds=1&paced=0", "--no-openvr", str(rec))
    assert r.returncode == 2 and "--force replaces it" in r.stderr
    assert rec.read_text() == first
    r = run("record", "--source", "sim://step?seconds=1&paced=0", "--no-openvr", "--force",
            str(rec))
    assert r.returncode == 0 and rec.read_text() != first
    help_text = run("record", "--help").stdout
    for unrelated in ("--vmt", "--vmc", "--vrchat-mode", "--vrchat-listen", "--mode"):
        assert unrelated not in help_text


def _free_udp(port):
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def test_the_oscquery_start_says_it_is_looking_for_vrchat():
    """Issue 18: the start with OSCQuery waits for VRChat; on a terminal it says so first."""
    master, slave = pty.openpty()
    p = subprocess.Popen([*BRIDGE, "run", "--source", "sim://stand?seconds=1&paced=0",
                          "--no-openvr", "--vrchat", "127.0.0.1:9"],
                         stdout=slave, stderr=slave, stdin=subprocess.DEVNULL)
    os.close(slave)
    text = _read_pty(master, 30)
    p.wait(timeout=30)
    os.close(master)
    assert p.returncode == 0, text
    # --vrchat names the target: nothing to look for
    assert "looking for VRChat" not in text
    master, slave = pty.openpty()
    p = subprocess.Popen([*BRIDGE, "run", "--source", "sim://stand?seconds=1&paced=0",
                          "--no-openvr"], stdout=slave, stderr=slave, stdin=subprocess.DEVNULL)
    os.close(slave)
    text = _read_pty(master, 30)
    p.wait(timeout=30)
    os.close(master)
    assert p.returncode == 0, text
    first = next(line for line in text.replace("\r", "\n").splitlines() if line.strip())
    assert first.startswith("looking for VRChat with OSCQuery (up to 1 s)..."), text


def test_run_help_states_the_real_default_source(isolated_config):
    assert "(default: sim://tour (built in))" in " ".join(run("run", "--help").stdout.split())
    (isolated_config / "config.toml").write_text('version = 2\n[source]\nurl = "COM7"\n')
    text = " ".join(run("run", "--help").stdout.split())
    assert "default: COM7 from" in text and "config.toml" in text


def _run_on_pty(*args: str) -> tuple[int, str]:
    """A run on a terminal (its start-up notes go to a terminal only): (exit code, its text)."""
    master, slave = pty.openpty()
    p = subprocess.Popen([*BRIDGE, *args], stdout=slave, stderr=slave, stdin=subprocess.DEVNULL)
    os.close(slave)
    text = _read_pty(master, 30)
    p.wait(timeout=30)
    os.close(master)
    return p.returncode, text


def test_without_oscquery_no_port_is_held_for_poses_that_never_come():
    # VRChat sends its poses only to apps it finds with OSCQuery (issue 31): another OSC app
    # holding VRChat's output port 9001 does not stop a run without OSCQuery
    import socket

    holder = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        holder.bind(("127.0.0.1", 9001))
    except OSError:
        holder.close()
        pytest.skip("UDP 9001 is already held here: the case itself")
    try:
        code, text = _run_on_pty("run", "--source", "sim://stand?seconds=1&paced=0",
                                 "--no-openvr", "--no-oscquery", "--vrchat", "127.0.0.1:9")
    finally:
        holder.close()
    assert code == 0, text
    assert "VRChat's poses: off without OSCQuery" in text and "OSC in on" not in text, text


def test_vrchat_listen_port_0_is_any_free_port():
    code, text = _run_on_pty("run", "--source", "sim://stand?seconds=1&paced=0", "--no-openvr",
                             "--vrchat", "127.0.0.1:9", "--vrchat-listen", "127.0.0.1:0")
    assert code == 0, text
    m = re.search(r"OSC in on 127\.0\.0\.1:(\d+)", text)
    assert m and int(m.group(1)) > 0, text
    bad = run("run", "--source", "sim://stand?seconds=1&paced=0", "--vrchat-listen",
              "127.0.0.1:70000")
    assert bad.returncode != 0 and "70000 is not a port (0-65535)" in bad.stderr


def test_no_command_replaces_a_users_file_without_force(tmp_path):
    """Issue 32: ``run --record`` replaced an existing recording (501 frames became 101) and
    ``replay --out`` any file. Every command that writes a user's file refuses to replace one
    without --force, with the same one line, before anything starts."""
    notes = tmp_path / "notes.csv"
    notes.write_text("my notes\n")
    rec = tmp_path / "walk.csv"
    assert run("record", "--source", "sim://step?seconds=1&paced=0", *QUIET,
               str(rec)).returncode == 0
    line = f"{notes} is already there; --force replaces it, or choose another name"
    for argv in (["run", "--source", "sim://step?seconds=1&paced=0", *QUIET, "--record",
                  str(notes)],
                 ["replay", str(rec), "--out", str(notes)],
                 ["calibrate", "--source", "sim://stand?paced=0", "--countdown", "0.2",
                  "--out", str(notes)]):
        r = run(*argv)
        assert r.returncode == 2 and r.stderr.strip() == f"slipper-bridge: error: {line}", (
            argv, r.stderr)
        assert notes.read_text() == "my notes\n"
    r = run("replay", str(rec), "--out", str(notes), "--force")
    assert r.returncode == 0, r.stderr
    assert notes.read_text().startswith("t,")


def test_a_reader_that_goes_away_ends_a_listing_quietly():
    # issue 32: `scenarios | head -1` ended in "error: Broken pipe"; here the reader is gone
    # before a line is written
    p = subprocess.Popen([*BRIDGE, "scenarios"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.close()
    err = p.stderr.read()
    p.wait(timeout=60)
    p.stderr.close()
    assert err == b"" and p.returncode == 141, (p.returncode, err)


def test_without_a_terminal_the_notes_and_a_plain_status_line_still_come():
    """Issue 32: piped or as a service, ``run`` printed nothing until it stopped, not even the
    dashboard's address. The notes go to stderr without a terminal too, and the status line
    becomes one plain line every few seconds (here with a clock the test moves)."""
    import io

    from bridge.runtime.service import Service
    from bridge.sources.sim import SimSource
    from bridge.ui.status_line import StatusLine

    now = [0.0]
    out2 = io.StringIO()            # not a terminal
    line2 = StatusLine(out2)
    svc2 = Service(SimSource("stand", seconds=12.0, paced=False), [line2],
                   clock=lambda: now[0])
    line2.bind(svc2.status)
    ticks = 0
    while svc2.tick():
        ticks += 1
        now[0] = ticks * 0.01
    svc2.close()
    text = out2.getvalue()
    assert "\x1b" not in text and "\r" not in text          # plain lines, no redraws
    got = text.splitlines()
    assert len(got) == 2, got                               # at 5 s and 10 s of 12
    assert all(g.startswith("sim://stand") and " Hz" in g for g in got), got
    r = run("run", "--source", "sim://stand?seconds=1&paced=0", *QUIET, "--no-openvr")
    assert "the simulated user calibrated first" in r.stderr, r.stderr
