"""Whether a listener is reachable from other machines, and the one warning line that says so.

Every listener binds 127.0.0.1 by default; any other address is the user's explicit choice
(docs/security.md). Anything but 127.0.0.1 or localhost counts as exposed, other loopback
addresses too: a warning too many costs less than one missing.
"""

from __future__ import annotations

from bridge.core.i18n import _, warning_line

LOCAL_HOSTS = ("127.0.0.1", "localhost")
ANY_HOSTS = ("", "0.0.0.0")


def exposed(host: str) -> bool:
    return host not in LOCAL_HOSTS


def exposure_warning(listener: str, host: str, port: int, key: str) -> str | None:
    """``warning: LISTENER listens on HOST:PORT, not only on this machine (KEY); ...``, or
    None for a loopback address. ``key`` names the setting that chose the address."""
    if not exposed(host):
        return None
    where = (_("every network interface ({address})").format(address=f"0.0.0.0:{port}")
             if host in ANY_HOSTS else f"{host}:{port}")
    return warning_line(_("{listener} listens on {where}, not only on this machine ({key}); "
                          "anyone on that network can send to it").format(
                              listener=listener, where=where, key=key))
