"""The outputs the bridge can send to, by name: each output's ``[sinks.NAME]`` keys and factory.

Each sink module declares what it needs beside the sink itself: its section (a frozen dataclass
of ``opt`` keys, an ``OutputSection`` with the four keys every output has, as SlimeVR's
``OSCConfig`` gives each of its OSC outputs), the factory that opens its sinks from that section,
and both together as its ``KIND`` (a ``SinkKind``). This registry knows the built-in outputs by
module and finds more in installed packages through the ``slipper_bridge.sinks`` entry-point
group, as python-can finds interfaces through ``can.interface``::

    [project.entry-points."slipper_bridge.sinks"]
    myapp = "myapp_bridge.sink:KIND"       # read from [sinks.myapp]

``sink_kinds()`` imports them when first asked (so ``import bridge.config`` stays light), in
order: the built-in ones, then the installed ones by name. The configuration reads, checks and
writes each section it lists; ``bridge.runtime.app`` builds each in turn. A plugin that fails to
load, or takes a built-in's name, is skipped with one warning naming it; the bridge goes on.

Where an output sends can come from discovery: a kind that names one (``finds``) is handed the
target found before its sinks are built (``SinkContext.targets``), and its sinks' ``retarget``
is called when discovery finds the target again later.
"""

from __future__ import annotations

import importlib
import logging
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from bridge.core.i18n import N_
from bridge.core.keys import non_negative, opt, port_or_zero

if TYPE_CHECKING:
    from bridge.sinks.base import Sink
    from bridge.sinks.common import BodyConfig
    from bridge.sinks.locomotion import LocomotionParams

log = logging.getLogger(__name__)

ENTRY_POINT_GROUP = "slipper_bridge.sinks"
# the built-in outputs, by their [sinks.NAME], in the order they are built (the status lists
# them so): the module whose KIND declares each
BUILTIN: dict[str, str] = {
    "vrchat": "bridge.sinks.vrchat_osc",
    "vmt": "bridge.sinks.steamvr_driver_shim",
    "vmc": "bridge.sinks.vmc",
    "endpoint": "bridge.sinks.osc_endpoints",
}
OSCQUERY = "oscquery"          # the one discovery today: VRChat clients over OSCQuery (net/)


@dataclass(frozen=True)
class OutputSection:
    """The keys every output's ``[sinks.NAME]`` has. A section redefines a key to give it its
    own default, check or doc (the key keeps its place: these four come first)."""

    enabled: bool = opt(False)
    host: str = opt("127.0.0.1")
    port: int = opt(0, port_or_zero)
    rate_hz: float = opt(0.0, non_negative, N_("0: every frame"))


@dataclass(frozen=True)
class FoundTarget:
    """Where an output sends and how we know: ``note`` says it for the user (a message id of
    the catalogue, or a line already in the user's language)."""

    host: str
    port: int
    note: str


@dataclass
class SinkContext:
    """What a factory may use besides its own section: the shared ``[body]``, the locomotion
    settings, the targets given or found for outputs by name (the flags, the config, discovery:
    bridge.runtime.app) and ``notes``, a line per output for the user."""

    body: BodyConfig
    locomotion: LocomotionParams
    targets: dict[str, FoundTarget] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class SinkKind:
    """One output: ``build(section, context)`` opens its sinks (none when the section is off).

    Its keys are a ``section`` dataclass (``[sinks.NAME]``), or a list of ``[[sinks.NAME]]``
    tables that ``parse_list(items, file, key)`` checks and ``write_list(items, key)`` writes as
    TOML lines (``config show``). ``doc`` is its page in docs/, which names its keys (a test
    checks). ``finds`` names the discovery that may find its target (``OSCQUERY``), ``""`` for
    none. ``warn(sections)``, given every output's section by name, returns a line for the user
    when this output and another would get in each other's way (None otherwise)."""

    build: Callable[[Any, SinkContext], list[Sink]]
    section: type | None = None
    parse_list: Callable[[Any, str, str], tuple[Any, ...]] | None = None
    write_list: Callable[[Any, str], list[str]] | None = None
    doc: str = ""
    finds: str = ""
    warn: Callable[[Mapping[str, Any]], str | None] | None = None


_KINDS: dict[str, SinkKind] = {}


def sink_kinds() -> dict[str, SinkKind]:
    """Every output by name, built-in then installed: the one registry (a test adds one with
    ``monkeypatch.setitem(sink_kinds(), NAME, KIND)``)."""
    if not _KINDS:
        kinds = {name: _module_kind(module) for name, module in BUILTIN.items()}
        kinds.update(_installed(set(kinds)))
        _KINDS.update(kinds)
    return _KINDS


def _module_kind(module: str) -> SinkKind:
    kind = importlib.import_module(module).KIND
    assert isinstance(kind, SinkKind), module
    return kind


def _installed(taken: set[str]) -> dict[str, SinkKind]:
    """The outputs installed packages declare (``slipper_bridge.sinks``), by name."""
    from importlib.metadata import entry_points

    out: dict[str, SinkKind] = {}
    for ep in sorted(entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name):
        where = f"{ep.name} = {ep.value!r}"
        if ep.name in taken or ep.name in out:
            log.warning("output plugin %s: the name %s is taken; skipped", where, ep.name)
            continue
        try:
            kind = ep.load()
        except Exception as e:           # a broken plugin must not stop the bridge
            log.warning("output plugin %s failed to load (%s: %s); skipped", where,
                        type(e).__name__, e)
            continue
        if not isinstance(kind, SinkKind):
            log.warning("output plugin %s is not a SinkKind (it is a %s); skipped", where,
                        type(kind).__name__)
            continue
        out[ep.name] = kind
    return out
