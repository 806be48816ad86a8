"""Helpers shared by the tests: run a simulated scenario through the estimator, offline."""

from __future__ import annotations

import contextlib
import itertools
import math
import os
import subprocess
import sys
import time
from pathlib import Path

from bridge.core.calibration import Calibration
from bridge.core.frames import RigFrame
from bridge.estimator import DEFAULT_MODE
from bridge.estimator.params import EstimatorParams
from bridge.offline.replay import estimate_rows
from bridge.sources.sim import DEFAULT_RATE_HZ, SimSource, scenario_script, script_duration


def sim_frames(scenario: str, seconds: float | None = None, **kw: object) -> list:
    src = SimSource(scenario, seconds=seconds, paced=False, **kw)  # type: ignore[arg-type]
    out = []
    while (f := src.read()) is not None:
        out.append(f)
    return out


def sim_frame_count(scenario: str, seconds: float | None = None,
                    rate_hz: float = DEFAULT_RATE_HZ) -> int:
    """How many frames ``sim://SCENARIO?seconds=S`` gives: its script (a single activity has
    the stand-still lead-in first) at its rate."""
    duration = script_duration(scenario_script(scenario, seconds))
    assert duration is not None, "a scenario that lasts for ever has no frame count"
    return round(duration * rate_hz)


def baseline_ticks(rate_hz: float = DEFAULT_RATE_HZ) -> int:
    """The ticks of a run without a calibration that carry no estimate: the standing
    baseline's window but its last frame, whose tick carries the rows it held back
    (bridge/runtime/pipeline.py)."""
    from bridge.calibration.baseline import BASELINE_S

    return round(BASELINE_S * rate_hz)


def run_sim(scenario: str, seconds: float | None = 8.0, calibration: Calibration | None = None,
            params: EstimatorParams | None = None, mode: str = DEFAULT_MODE, **kw: object
            ) -> list[RigFrame]:
    frames = sim_frames(scenario, seconds, **kw)
    return list(estimate_rows(((f.t_s, f.values) for f in frames), calibration, mode,
                              params=params))


def travel_m(r: RigFrame) -> float:
    return math.hypot(r.travel.position[0], r.travel.position[2])


def onsets(flags: list[bool]) -> int:
    return sum(1 for a, b in itertools.pairwise(flags) if b and not a)


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that nothing listens on right now."""
    import socket

    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def closed_udp_port() -> int:
    """A UDP port nothing listens on, below the ephemeral range: no socket's automatic bind
    (a sender's connect) can take it, so a datagram sent there is refused, as a user's would
    be with VRChat not running. (A port from ``free_udp_port`` can come back as a sender's own
    local port, which then receives its own datagrams.)"""
    import random
    import socket

    rng = random.Random()
    for _ in range(200):
        port = rng.randrange(20000, 32000)
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            continue
        finally:
            s.close()
        return port
    raise RuntimeError("no closed UDP port found in 20000-32000")


def free_tcp_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(pred, timeout_s: float = 15.0, what: str = "condition"):
    """Poll ``pred`` until it returns something true (returned), or fail after ``timeout_s``."""
    import time

    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        got = pred()
        if got:
            return got
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def read_n(src, n: int, timeout_s: float = 10.0, poll_s: float = 0.2) -> list:
    """Up to ``n`` frames from ``src``, reading as a service would, for at most ``timeout_s``."""
    out = []
    end = time.monotonic() + timeout_s
    while len(out) < n and time.monotonic() < end:
        f = src.read(poll_s)
        if f is not None:
            out.append(f)
    return out


def udp_bound_by(pid: int, port: int) -> bool:
    """Whether process ``pid`` holds a UDP socket bound to ``port`` (from Linux's /proc)."""
    try:
        fds = list(Path(f"/proc/{pid}/fd").iterdir())
    except OSError:
        return False                     # not there yet, or gone
    inodes = set()
    for fd in fds:
        with contextlib.suppress(OSError):
            link = os.readlink(fd)
            if link.startswith("socket:["):
                inodes.add(link[len("socket:["):-1])
    for table in ("/proc/net/udp", "/proc/net/udp6"):
        with contextlib.suppress(OSError):
            for row in Path(table).read_text().splitlines()[1:]:
                cols = row.split()
                if int(cols[1].rsplit(":", 1)[1], 16) == port and cols[9] in inodes:
                    return True
    return False


def wait_until_listening(proc: subprocess.Popen, port: int, what: str) -> None:
    """Until ``proc`` has bound UDP ``port``; without Linux's /proc to ask, a fixed wait."""
    if not sys.platform.startswith("linux"):
        time.sleep(1.0)
        return
    wait_for(lambda: udp_bound_by(proc.pid, port), 15, what)


def _require_root_and(tool: str, package: str, needs_root: str) -> None:
    """Skip (fail in CI) unless ``tool`` is installed and we are root."""
    import shutil

    import pytest

    from tests.conftest import in_ci

    problem = None
    if shutil.which(tool) is None:
        problem = f"missing {tool} (apt-get install {package})"
    elif os.geteuid() != 0:
        problem = needs_root
    if problem:
        if in_ci():
            pytest.fail("CI needs " + problem)
        pytest.skip(problem)


def require_netns() -> None:
    """Skip (fail in CI) unless network namespaces can be made here: ``ip`` and root."""
    _require_root_and("ip", "iproute2", "network namespaces need root")


def require_mount_namespace() -> None:
    """Skip (fail in CI) unless a tmpfs can be mounted in a mount namespace of its own:
    ``unshare`` (util-linux) and root."""
    _require_root_and("unshare", "util-linux", "mounting a tmpfs needs root")


@contextlib.contextmanager
def other_host_link(tag: str, subnet: int):
    """A network namespace joined to this one by a veth pair (iproute2), as another machine
    on the home network: yields (namespace, this side's address, its address) on
    10.<subnet>.<pid>.0/24, and removes it all afterwards. Needs root and ``ip`` (the callers
    skip or fail first)."""
    def ip(*args: str) -> None:
        subprocess.run(["ip", *args], check=True, capture_output=True, timeout=30)

    pid = f"{os.getpid() % 100000}"
    ns, host_if, peer_if = f"sb{tag}{pid}", f"sb{tag}h{pid}", f"sb{tag}p{pid}"
    net = f"10.{subnet}.{os.getpid() % 250}"
    mine, theirs = f"{net}.1", f"{net}.2"
    ip("netns", "add", ns)
    try:
        ip("link", "add", host_if, "type", "veth", "peer", "name", peer_if)
        ip("link", "set", peer_if, "netns", ns)
        ip("addr", "add", f"{mine}/24", "dev", host_if)
        ip("link", "set", host_if, "up")
        ip("-n", ns, "addr", "add", f"{theirs}/24", "dev", peer_if)
        ip("-n", ns, "link", "set", peer_if, "up")
        ip("-n", ns, "link", "set", "lo", "up")
        yield ns, mine, theirs
    finally:
        subprocess.run(["ip", "link", "del", host_if], capture_output=True, timeout=30)
        subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=30)


def vrchat_record(tag: str, address: str, port: int):
    """A VRChat-Client's _osc._udp record as VRChat's mDNS announces it (python-zeroconf)."""
    import socket

    from zeroconf import ServiceInfo

    from bridge.net.mdns import OSC_UDP, VRCHAT_PREFIX

    return ServiceInfo(OSC_UDP, f"{VRCHAT_PREFIX}{tag}.{OSC_UDP}",
                       addresses=[socket.inet_aton(address)], port=port,
                       server=f"vrchat-{tag.lower()}.local.")


def vrchat_at(port: int, host: str = "127.0.0.1") -> dict:
    """build_session's ``targets`` for a VRChat (a mock one) at ``host:port``, as ``--vrchat``
    gives it."""
    from bridge.sinks.registry import FoundTarget

    return {"vrchat": FoundTarget(host, port, "--vrchat")}


def read_frames(src, n: int, timeout_s: float = 3.0) -> list:
    """Up to ``n`` frames read from ``src`` within ``timeout_s`` of wall time."""
    out, end = [], time.monotonic() + timeout_s
    while len(out) < n and time.monotonic() < end:
        f = src.read(0.05)
        if f is not None:
            out.append(f)
    return out
