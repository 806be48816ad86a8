"""Parsing of source URLs such as ``sim://walk_forward?rate_hz=80`` (never evaluated as code)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from urllib.parse import parse_qsl

from bridge.core.errors import ConfigError
from bridge.core.i18n import _


@dataclass(frozen=True)
class SourceUrl:
    scheme: str
    target: str
    params: dict[str, str]
    text: str

    def take_float(self, name: str, default: float, lo: float, hi: float) -> float:
        raw = self.params.pop(name, None)
        if raw is None:
            return default
        try:
            v = float(raw)
        except ValueError:
            raise ConfigError(f"{self.text}: " + _("{option} is not a number").format(
                option=f"{name}={raw!r}")) from None
        if not (math.isfinite(v) and lo <= v <= hi):
            raise ConfigError(f"{self.text}: " + _("{option} is outside {lo:g}..{hi:g}").format(
                option=f"{name}={raw}", lo=lo, hi=hi))
        return v

    def take_int(self, name: str, default: int, lo: int, hi: int) -> int:
        raw = self.params.pop(name, None)
        if raw is None:
            return default
        try:
            v = int(raw)
        except ValueError:
            raise ConfigError(f"{self.text}: " + _("{option} is not a whole number").format(
                option=f"{name}={raw!r}")) from None
        if not lo <= v <= hi:
            raise ConfigError(f"{self.text}: " + _("{option} is outside {lo}..{hi}").format(
                option=f"{name}={raw}", lo=lo, hi=hi))
        return v

    def take_bool(self, name: str, default: bool) -> bool:
        raw = self.params.pop(name, None)
        if raw is None:
            return default
        low = raw.lower()
        if low in ("1", "true", "yes", "on"):
            return True
        if low in ("0", "false", "no", "off"):
            return False
        raise ConfigError(f"{self.text}: " + _("{option} is not one of 1/0/true/false").format(
            option=f"{name}={raw!r}"))

    def take_choice(self, name: str, default: str, choices: tuple[str, ...]) -> str:
        raw = self.params.pop(name, None)
        if raw is None:
            return default
        if raw not in choices:
            raise ConfigError(f"{self.text}: " + _("{option}; choose one of {choices}").format(
                option=f"{name}={raw!r}", choices=", ".join(choices)))
        return raw

    def reject_unused(self) -> None:
        if self.params:
            name = sorted(self.params)[0]
            raise ConfigError(f"{self.text}: " + _("unknown option {name}").format(name=repr(name)))


def parse_source_url(text: str) -> SourceUrl:
    """Split ``scheme://target?k=v&...``. The target keeps Windows drive letters intact."""
    if "://" not in text:
        raise ConfigError(_("{text} is not a source URL (expected e.g. sim://tour, "
                            "replay://FILE.csv or a serial port)").format(text=repr(text)))
    scheme, rest = text.split("://", 1)
    target, _sep, query = rest.partition("?")
    params: dict[str, str] = {}
    for k, v in parse_qsl(query, keep_blank_values=True, strict_parsing=False):
        if k in params:
            raise ConfigError(f"{text}: " + _("option {name} is given twice").format(name=repr(k)))
        params[k] = v
    return SourceUrl(scheme.lower(), target, params, text)
