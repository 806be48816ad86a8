"""A configuration key (``opt``: its default, its check, a line of doc), the checks keys name,
and ``check_value``, which applies a key's type and check and names the key in the one-line
error.

It sits in ``core`` so that any layer can declare its own keys: an output's section lives in
its sink module (``bridge.sinks``), the configuration (``bridge.config``) reads and writes every
section it is given."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import MISSING, Field, field
from typing import Any

from bridge.core.errors import ConfigError
from bridge.core.i18n import N_, _


def opt(default: Any, check: Any = None, doc: str = "") -> Any:
    """A config key: its default, a check returning a problem (or None), a line of doc."""
    meta = {"check": check, "doc": doc}
    if isinstance(default, list):
        return field(default_factory=lambda: list(default), metadata=meta)
    return field(default=default, metadata=meta)


def field_default(f: Field[Any]) -> Any:
    """A key's default value."""
    if f.default is not MISSING:
        return f.default
    assert f.default_factory is not MISSING, f.name
    return f.default_factory()


def port_number(v: int) -> str | None:
    return None if 1 <= v <= 65535 else _("{value} is not a port (1-65535)").format(value=v)


def port_or_zero(v: int) -> str | None:
    return None if 0 <= v <= 65535 else _(
        "{value} is not a port (0-65535, 0 = any free port)").format(value=v)


def ipv4_or_empty(v: str) -> str | None:
    import ipaddress

    if not v:
        return None
    try:
        ipaddress.IPv4Address(v)
    except ValueError:
        return _("{value!r} is not an IPv4 address (like 192.168.1.20), nor empty").format(
            value=v)
    return None


def vrchat_name_or_empty(v: str) -> str | None:
    """A VRChat's name as discovery lists it (``VRChat-Client-`` and its id), or empty."""
    if not v or (v.startswith("VRChat-Client-") and len(v) <= 64 and v.isprintable()
                 and " " not in v):
        return None
    return _("{value!r} is not a VRChat's name (VRChat-Client-..., as the tray and the "
             "dashboard list them), nor empty").format(value=v)


def port_or_default(v: int) -> str | None:
    return None if 0 <= v <= 65535 else _(
        "{value} is not a port (1-65535, or 0 for the default)").format(value=v)


def positive(v: float) -> str | None:
    return None if v > 0 else _("{value} must be greater than 0").format(value=v)


def non_negative(v: float) -> str | None:
    return None if v >= 0 else _("{value} must not be negative").format(value=v)


def fraction(v: float) -> str | None:
    return None if 0 <= v < 1 else _("{value} must be within [0, 1)").format(value=v)


def height(v: float) -> str | None:
    return None if 0.8 <= v <= 2.5 else _(
        "{value} m is not a plausible body height (0.8-2.5 m)").format(value=v)


def one_of(*choices: str) -> Callable[[str], str | None]:
    def check(v: str) -> str | None:
        return None if v in choices else _("{value!r}; choose one of {choices}").format(
            value=v, choices=", ".join(choices))
    return check


def three_roles(lo: int, hi: int, out_of_range: str) -> Callable[[list[Any]], str | None]:
    """A check of three different whole numbers from ``lo`` to ``hi``, one per tracker role
    (hip, left foot, right foot); ``out_of_range`` (a message id with ``{value}``) says what
    they must be."""
    def check(v: list[Any]) -> str | None:
        if len(v) != 3 or not all(isinstance(i, int) and not isinstance(i, bool) for i in v):
            return _("expected three whole numbers [hip, left foot, right foot]")
        if any(not lo <= i <= hi for i in v) or len(set(v)) != 3:
            return _(out_of_range).format(value=v)
        return None
    return check


def vector3(v: list[Any]) -> str | None:
    if len(v) != 3 or not all(isinstance(x, int | float) and not isinstance(x, bool)
                              and math.isfinite(x) and abs(x) < 1.0 for x in v):
        return _("expected three numbers in metres (x right, y up, z forward), each within "
                 "1 m")
    return None


def gains3(v: list[Any]) -> str | None:
    if len(v) != 3 or not all(isinstance(x, int | float) and not isinstance(x, bool)
                              and math.isfinite(x) and 0 <= x <= 100 for x in v):
        return _("expected three gains [x, y, z], each from 0 to 100")
    return None


def within(lo: float, hi: float, unit: str = "") -> Callable[[float], str | None]:
    def check(v: float) -> str | None:
        return None if lo <= v <= hi else f"{v}{unit} is outside {lo:g}-{hi:g}{unit}"
    return check


def check_value(where: str, f: Field[Any], value: Any) -> Any:
    default = field_default(f)
    want = type(default)
    if want is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if want is float and isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(f"{where}: " + _("{value} is not a finite number").format(value=value))
    if not isinstance(value, want) or (want is int and isinstance(value, bool)):
        wrong = {bool: N_("{value!r} is not true or false"),
                 int: N_("{value!r} is not a whole number"), float: N_("{value!r} is not a number"),
                 str: N_("{value!r} is not a string"), list: N_("{value!r} is not a list")}
        raise ConfigError(f"{where}: " + _(wrong.get(want, "{value!r}")).format(value=value))
    check = f.metadata.get("check")
    if check is not None:
        problem = check(value)
        if problem:
            raise ConfigError(f"{where}: {problem}")
    return value
