"""Shared by the benchmarks that run the real sinks: the config that points the VRChat, VMT and
VMC sinks at loopback receivers (everything else that would listen or discover turned off), and
the calibration of the synthetic raw frames they feed."""

from __future__ import annotations

from bridge.core.calibration import Calibration

# raw codes of 100,000 read as 8.75 kg a cell: a 70 kg user standing still
RAW_CALIBRATION = Calibration(standing_kg=(8.75,) * 8, twist_right_kg=(7.0, 7.0),
                              twist_left_kg=(-7.0, -7.0), offset_counts=(0.0,) * 8,
                              scale_kg_per_count=(8.75e-5,) * 8)


def config_toml(source_lines: str, ports: dict[str, int],
                enabled: tuple[str, ...] = ("vrchat", "vmt", "vmc")) -> str:
    """A version-2 config: ``source_lines`` for [source], the sinks in ``enabled`` sending to
    ``ports[name]`` on 127.0.0.1, every frame (no rate limit), no listeners."""
    def on(name: str) -> str:
        return str(name in enabled).lower()

    return f"""version = 2
[source]
{source_lines}
[sinks.vrchat]
enabled = {on('vrchat')}
host = "127.0.0.1"
port = {ports['vrchat']}
head_yaw = "off"
[sinks.vmt]
enabled = {on('vmt')}
port = {ports['vmt']}
listen_port = 0
[sinks.vmc]
enabled = {on('vmc')}
port = {ports['vmc']}
rate_hz = 0.0
[poses]
openvr = "off"
vrchat = false
[oscquery]
enabled = false
[dashboard]
enabled = false
"""
