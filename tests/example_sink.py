"""The worked example of docs/architecture.md, "Adding things: a sink": a whole new output in
one module (the sink, its ``[sinks.example]`` keys, its factory and its ``KIND``), installed as
a package installs one (the ``slipper_bridge.sinks`` entry point: tests/test_architecture.py)
and run through the shared sink suite (tests/test_sink_suite.py). It imports nothing above the
sinks' layer, so it could be one of bridge/sinks/ as it is.

It sends the in-place hip and feet as three OSC messages, ``/example/hip``, ``/example/left_foot``
and ``/example/right_foot`` (x y z, metres, Unity axes), one bundle per estimated tick: the shape
of a bridge for an app that takes plain OSC positions.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

from bridge.core.keys import opt, port_number
from bridge.net.udp import UdpSender
from bridge.protocols.osc import encode_bundle, encode_message
from bridge.sinks.base import Sink, Tick
from bridge.sinks.common import sendable
from bridge.sinks.registry import OutputSection, SinkContext, SinkKind

DEFAULT_PORT = 9100


class ExampleSink(Sink):
    name = "example"
    receiver_hint = "is the example receiver running?"

    def __init__(self, host: str = "127.0.0.1", port: int = DEFAULT_PORT,
                 rate_hz: float | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        super().__init__(rate_hz, clock)
        self._sender = UdpSender(host, port)

    @property
    def target(self) -> str:
        return str(self._sender)

    def datagrams_sent(self) -> int | None:     # the health's sign that a receiver is back
        return self._sender.sent

    def _write(self, tick: Tick) -> None:
        body = tick.body                     # computed once per tick, shared by the sinks
        if body is None:
            return
        poses = {"hip": body.hip, "left_foot": body.left_foot, "right_foot": body.right_foot}
        msgs = [encode_message(f"/example/{role}", list(p.position))
                for role, p in poses.items() if sendable(p)]
        if msgs:
            self._sender.send(encode_bundle(msgs))

    def close(self) -> None:
        self._sender.close()


@dataclass(frozen=True)
class ExampleConfig(OutputSection):          # [sinks.example]: enabled, host, port, rate_hz
    enabled: bool = opt(False, doc="the worked example's OSC positions")
    port: int = opt(DEFAULT_PORT, port_number)


def build(section: ExampleConfig, ctx: SinkContext) -> list[Sink]:
    if not section.enabled:
        return []
    sink = ExampleSink(section.host, section.port, rate_hz=section.rate_hz or None)
    ctx.notes.append(f"example -> {sink.target}")
    return [sink]


KIND = SinkKind(build, ExampleConfig, doc="docs/architecture.md")
