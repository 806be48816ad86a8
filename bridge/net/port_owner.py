"""Why we could not listen on a port, in one line: the port, what we wanted it for, and who holds
it.

On Linux the holder is found without extra packages: the socket's inode in /proc/net/udp (or
tcp) and the process whose /proc/PID/fd links to it. Elsewhere (psutil is not a dependency) the
line names the command that shows it: ``netstat -ano | findstr :PORT`` on Windows, ``lsof`` on
macOS. A well-known port adds who usually holds it (9001: an app reading VRChat's OSC output).
"""

from __future__ import annotations

import errno
import os
import socket
import sys
from pathlib import Path

from bridge.core.i18n import N_, _
from bridge.protocols import vmc, vmt, vrchat

PROC = Path("/proc")
TCP_LISTEN = "0A"                 # the st column of /proc/net/tcp for a listening socket
MAX_CMDLINE = 60                  # characters of the holder's command line shown
WSAEACCES = 10013                 # Windows: a port held exclusively, or in a reserved range
WSAEADDRINUSE = 10048
WSAEADDRNOTAVAIL = 10049

DASHBOARD_PORT = 8765   # the dashboard's port on 127.0.0.1 unless [dashboard] port says so

# who usually holds a port we may want
KNOWN_PORTS = {
    vrchat.DEFAULT_SEND_PORT: N_(
        "9000 is VRChat's OSC input: VRChat or a mock VRChat listens there"),
    vrchat.DEFAULT_RECEIVE_PORT: N_(
        "9001 is where VRChat sends its OSC output: another OSC app reading VRChat (an OSC "
        "router, VRCOSC, a face-tracking or chatbox tool) may be holding it"),
    vmt.DRIVER_PORT: N_("39570 is the VMT driver's own port (SteamVR with VMT holds it)"),
    vmt.OUT_PORT: N_("39571 is VMT's status port: VMT Manager listens there while it is open"),
    vmc.MARIONETTE_PORT: N_("39539 is the VMC marionette port: a VTuber app may be holding it"),
    vmc.PERFORMER_PORT: N_("39540 is the VMC performer port: a tracking app may be holding it"),
    5353: N_("5353 is mDNS: Bonjour, avahi or a browser may be holding it"),
    DASHBOARD_PORT: N_("8765 is the dashboard's port: another slipper-bridge may be running"),
}


def _proc_net_ports(proto: str, port: int) -> set[str]:
    """Inodes of the sockets bound to local ``port`` in /proc/net/PROTO{,6} (TCP: listening)."""
    inodes: set[str] = set()
    for name in (proto, proto + "6"):
        try:
            lines = (PROC / "net" / name).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            cols = line.split()
            if len(cols) < 10:
                continue
            try:
                local_port = int(cols[1].rsplit(":", 1)[1], 16)
            except (IndexError, ValueError):
                continue
            if local_port != port or cols[9] == "0":
                continue
            if proto == "tcp" and cols[3] != TCP_LISTEN:
                continue
            inodes.add(cols[9])
    return inodes


def _describe(pid: str) -> str:
    try:
        name = (PROC / pid / "comm").read_text().strip()
    except OSError:
        name = "?"
    try:
        # one line whatever the arguments hold (a ``python -c`` script has newlines)
        cmd = " ".join((PROC / pid / "cmdline").read_bytes().replace(b"\x00", b" ").decode(
            errors="replace").split())
    except OSError:
        cmd = ""
    if len(cmd) > MAX_CMDLINE:
        cmd = cmd[: MAX_CMDLINE - 3] + "..."
    who = f"{name} (pid {pid}: {cmd})" if cmd else f"{name} (pid {pid})"
    return _("this very process, {who}").format(who=who) if pid == str(os.getpid()) else who


def linux_owners(port: int, proto: str = "udp") -> list[str] | None:
    """The processes holding local ``port`` ("python3 (pid 12: python3 app.py)"), found through
    /proc; an empty list when the socket is there but its process cannot be seen (another
    user's), None when /proc tells nothing (not Linux, or no such socket)."""
    inodes = _proc_net_ports(proto, port)
    if not inodes:
        return None
    targets = {f"socket:[{i}]" for i in inodes}
    owners: list[str] = []
    for entry in PROC.iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fds = list((entry / "fd").iterdir())
        except OSError:                 # gone, or another user's
            continue
        for fd in fds:
            try:
                link = os.readlink(fd)
            except OSError:
                continue
            if link in targets:
                owners.append(_describe(entry.name))
                break
    return owners


def finder_hint(port: int, proto: str = "udp", platform: str = sys.platform) -> str:
    """The command that shows which program holds ``port`` on this platform."""
    if platform == "win32":
        return _("{command} shows which (the last column is the PID; Task Manager's Details tab "
                 "names it)").format(command=f"`netstat -ano -p {proto.upper()} | findstr :{port}`")
    if platform == "darwin":
        flag = f"-iUDP:{port}" if proto == "udp" else f"-iTCP:{port} -sTCP:LISTEN"
        return _("{command} shows which").format(command=f"`lsof -nP {flag}`")
    flags = "-lunp" if proto == "udp" else "-ltnp"
    return _("{command} shows which").format(command=f"`sudo ss {flags} 'sport = :{port}'`")


def holder(port: int, proto: str = "udp", platform: str = sys.platform) -> str:
    """Who holds ``port``: the process on Linux when it can be seen, else a hint and the
    command to find it."""
    owners = linux_owners(port, proto) if platform.startswith("linux") else None
    known = KNOWN_PORTS.get(port)
    if owners:
        return _("held by {owners}").format(owners=", ".join(owners[:3]))
    parts = []
    if owners is not None:
        parts.append(_("held by a process of another user"))
    elif known is None:
        parts.append(_("another program holds it (another OSC app, e.g. VRChat's OSC router or "
                       "VMT Manager, or another slipper-bridge?)"))
    if known is not None:
        parts.append(_(known))
    parts.append(finder_hint(port, proto, platform))
    return "; ".join(parts)


def _in_use(e: OSError) -> bool:
    return e.errno in (errno.EADDRINUSE, WSAEADDRINUSE) or _win_denied(e)


def _win_denied(e: OSError) -> bool:
    """Windows says "access denied" for a port another program holds exclusively, and for one
    in a range it reserves (Hyper-V, WSL)."""
    return getattr(e, "winerror", None) == WSAEACCES


LISTEN_ON = N_("cannot listen on {where}")


def bind_failure(host: str, port: int, proto: str, error: OSError, fix: str, purpose: str = "",
                 lead: str = LISTEN_ON, platform: str = sys.platform) -> str:
    """One line for a failed bind of ``host:port``: what it was for, why, who holds it, and
    ``fix``, e.g. "cannot listen for OSC on 127.0.0.1:9001 (UDP, VRChat's pose output):
    Address already in use; held by python3 (pid 12: ...); choose another port". ``lead`` is
    an N_-marked sentence around ``{where}``; ``fix`` and ``purpose`` come translated."""
    reason = error.strerror or str(error)
    where = f"{host}:{port} ({proto.upper()}{', ' + purpose if purpose else ''})"
    head = _(lead).format(where=where)
    if isinstance(error, socket.gaierror):
        # the name does not resolve: no port would help
        return f"{head}: " + _("{host} is an unknown host name; give an address of this machine "
                               "(127.0.0.1, or its network address)").format(host=repr(host))
    if error.errno in (errno.EADDRNOTAVAIL, WSAEADDRNOTAVAIL):
        why = _("{host} is not an address of this machine").format(host=host)
    elif _in_use(error) and port:
        why = holder(port, proto, platform)
        if _win_denied(error):
            why += "; " + _("or Windows reserves the port ({command})").format(
                command=f"`netsh int ipv4 show excludedportrange protocol={proto}`")
    elif error.errno == errno.EACCES:
        why = _("the system does not let this user open it (a port below 1024 needs root)")
    else:
        why = ""
    return f"{head}: {reason}" + (f"; {why}" if why else "") + (f"; {fix}" if fix else "")
