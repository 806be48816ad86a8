"""Logs: repeated errors are throttled with a count, and long runs write a rotating file."""

from __future__ import annotations

import contextlib
import logging
import subprocess
import sys

from bridge.core.logs import ThrottleFilter
from tests.helpers import free_udp_port


def test_repeats_are_held_back_and_counted():
    now = [0.0]
    f = ThrottleFilter(60.0, clock=lambda: now[0])

    def rec(msg="serial read failed"):
        return logging.LogRecord("bridge.x", logging.ERROR, __file__, 1, msg, None, None)

    assert f.filter(rec())
    for i in range(239):
        now[0] = 0.1 * (i + 1)
        assert not f.filter(rec())
    assert f.filter(rec("another problem"))          # other messages are not held back
    now[0] = 61.0
    r = rec()
    assert f.filter(r)
    assert r.getMessage() == "serial read failed (x240 in the last 60 s)"


def test_different_sinks_are_throttled_separately():
    f = ThrottleFilter(60.0, clock=lambda: 0.0)

    def rec(sink, detail):
        return logging.LogRecord("bridge.sinks.base", logging.ERROR, __file__, 1, "%s: %s",
                                 (sink, detail), None)

    assert f.filter(rec("vrchat", "refused"))
    assert f.filter(rec("steamvr", "refused"))          # another sink: not held back
    assert not f.filter(rec("vrchat", "refused again"))  # the same sink again: held back


def test_a_run_writes_the_log_file(isolated_config):
    r = subprocess.run([sys.executable, "-m", "bridge", "run", "--source",
                        "sim://stand?seconds=3&paced=0&first_run=0", "--vrchat", "127.0.0.1:9",
                        "--no-oscquery", "--no-openvr", "--vrchat-listen",
                        str(free_udp_port())], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0, r.stderr
    log = (isolated_config / "logs" / "slipper-bridge.log").read_text()
    assert "standing baseline taken" in log                  # INFO goes to the file
    assert "standing baseline taken" not in r.stderr         # the console stays quiet
    # nothing listens on port 9: said once, not one line per tick (and not as an error)
    assert log.count("nothing listens on 127.0.0.1:9") == 1, log


def test_warnings_and_errors_reach_the_file_with_a_console_attached(isolated_config):
    """Issue 18: one throttle serves the console and the file; it must judge each record once,
    or the file takes the console's copy for a repeat and drops it."""
    with _logging_set_up() as (path, flush):
        logging.getLogger("bridge.test").warning("a warning for %s", "both")
        logging.getLogger("bridge.test").error("an error", extra={"file_only": True})
        flush()
        text = path.read_text()
        assert text.count("a warning for both") == 1
        assert text.count("an error") == 1


@contextlib.contextmanager
def _logging_set_up():
    """``setup_logging`` for real, the test run's own handlers put back afterwards: (the log
    file, a flush of every handler)."""
    from bridge.core.logs import setup_logging

    root = logging.getLogger()
    saved = list(root.handlers)
    try:
        yield setup_logging(0), lambda: [h.flush() for h in root.handlers]
    finally:
        for h in list(root.handlers):
            root.removeHandler(h)
            h.close()
        for h in saved:
            root.addHandler(h)


def test_a_start_up_error_is_in_the_log_file(isolated_config):
    r = subprocess.run([sys.executable, "-m", "bridge", "run", "--source", "nosuch://x"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode != 0 and "error:" in r.stderr
    log = (isolated_config / "logs" / "slipper-bridge.log").read_text()
    assert "nosuch" in log


def test_a_link_going_and_coming_back_is_always_said_and_what_is_held_is_said_at_the_end():
    # issue 32: within a minute a second unplug and every reconnect were held back, and
    # nothing said so at exit
    from bridge.core.logs import report_held

    f = ThrottleFilter(60.0, clock=lambda: 0.0)

    def rec(msg, always=False):
        r = logging.LogRecord("bridge.x", logging.WARNING, __file__, 1, msg, ("COM3",), None)
        if always:
            r.always = True
        return r

    assert all(f.filter(rec("slippers on %s: connection lost", always=True)) for _ in range(5))
    assert f.filter(rec("read failed on %s"))
    assert not any(f.filter(rec("read failed on %s")) for _ in range(3))
    assert f.held() == [("bridge.x", "read failed on COM3", 3)]
    with _logging_set_up() as (path, flush):
        log = logging.getLogger("bridge.test")
        for _ in range(4):
            log.warning("serial read failed on %s", "COM3")
        report_held()
        flush()
        text = path.read_text()
        assert text.count("serial read failed on COM3") == 2
        assert "serial read failed on COM3 (x3 more, held back; the process ends)" in text


def test_a_log_file_that_cannot_be_written_is_one_warning_and_the_bridge_goes_on(tmp_path,
                                                                                  capsys):
    # issue 32: with the log disk full every record became ~35 lines of "--- Logging error ---".
    # A full disk cannot be made here cheaply: the file's stream refuses every write as a full
    # disk does (ENOSPC), under the real handler
    import errno

    from bridge.core.logs import _FileHandler

    now = [0.0]
    h = _FileHandler(tmp_path / "b.log", maxBytes=1 << 20, backupCount=1, encoding="utf-8",
                     clock=lambda: now[0])

    class Full:                         # what a file on a full disk does
        def write(self, _s):
            raise OSError(errno.ENOSPC, "No space left on device")

        def seek(self, *_a):
            return 0

        def tell(self):
            return 0

        def flush(self):
            pass

        def close(self):
            pass

    h.stream = Full()
    rec = logging.LogRecord("bridge.x", logging.INFO, __file__, 1, "a line", None, None)
    for _ in range(20):
        h.handle(rec)
    now[0] = 61.0                       # a minute later it tries again, and says nothing more
    h.handle(rec)
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Logging error" not in err and "Traceback" not in err
    assert err.startswith(f"warning: the log file {tmp_path / 'b.log'} cannot be written "
                          "(No space left on device); the bridge goes on"), err
    h.stream = None
