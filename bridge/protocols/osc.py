"""A small OSC 1.0 encoder for the hot path (messages of floats, ints and strings; bundles).

python-osc's builders are general but allocate heavily; at 100 ticks/s with a dozen messages a
tick the bridge encodes with this instead. Decoding (mock VRChat, receivers) uses python-osc, and
the tests check this encoder against python-osc's parser and against liblo's ``oscdump``.

Every argument is typed explicitly: a Python ``float`` is sent as an OSC float (``f``) and an
``int`` as an OSC int (``i``) -- VRChat ignores a tracker position sent as ints, so callers cast.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Sequence

BUNDLE_TAG = b"#bundle\x00"
IMMEDIATELY = b"\x00\x00\x00\x00\x00\x00\x00\x01"   # OSC time tag meaning "now"
MAX_DATAGRAM = 65507                                 # UDP over IPv4

_F = struct.Struct(">f")
_I = struct.Struct(">i")


def osc_string(s: str) -> bytes:
    """An OSC string: UTF-8 bytes, NUL-terminated, padded to a multiple of 4."""
    b = s.encode("utf-8")
    if b"\x00" in b:
        raise ValueError("OSC strings cannot contain NUL")
    return b + b"\x00" * (4 - len(b) % 4)


def encode_message(address: str | bytes, args: Sequence[float | int | str | bool] = ()) -> bytes:
    """One OSC message. ``address`` may be pre-encoded with ``osc_string`` for speed."""
    addr = address if isinstance(address, bytes) else osc_string(address)
    tags = [","]
    body = []
    for a in args:
        if isinstance(a, bool):          # before int: bool is an int subclass
            tags.append("T" if a else "F")
        elif isinstance(a, float):
            tags.append("f")
            body.append(_F.pack(a))
        elif isinstance(a, int):
            if not -(2**31) <= a < 2**31:
                raise ValueError(f"{a} does not fit an OSC int32")
            tags.append("i")
            body.append(_I.pack(a))
        elif isinstance(a, str):
            tags.append("s")
            body.append(osc_string(a))
        else:
            raise TypeError(f"cannot encode {type(a).__name__} as an OSC argument "
                            "(cast numpy values to float or int)")
    return addr + osc_string("".join(tags)) + b"".join(body)


_FLOAT_TAGS = [osc_string("," + "f" * n) for n in range(9)]
_FLOAT_STRUCTS = [struct.Struct(f">{n}f") for n in range(9)]


def encode_floats(address: bytes, values: Sequence[float]) -> bytes:
    """Fast path: a message of float32 arguments; ``address`` already ``osc_string``-encoded."""
    n = len(values)
    if n < len(_FLOAT_TAGS):
        return address + _FLOAT_TAGS[n] + _FLOAT_STRUCTS[n].pack(*values)
    return address + osc_string("," + "f" * n) + struct.pack(f">{n}f", *values)


class MessageTemplate:
    """A message whose address and leading arguments never change, followed by ``n_floats``
    float32 arguments: the fixed part is laid out once, by ``encode_message`` itself (so the
    bytes are the same), and each message only packs its floats."""

    __slots__ = ("_floats", "_head")

    def __init__(self, address: str, head: Sequence[float | int | str | bool] = (),
                 n_floats: int = 0) -> None:
        whole = encode_message(address, [*head, *([0.0] * n_floats)])
        self._head = whole[:len(whole) - 4 * n_floats]
        self._floats = struct.Struct(f">{n_floats}f")

    def encode(self, *values: float) -> bytes:
        return self._head + self._floats.pack(*values)


def encode_bundle(messages: Iterable[bytes], timetag: bytes = IMMEDIATELY) -> bytes:
    """A bundle of already-encoded messages (or bundles)."""
    parts = [BUNDLE_TAG, timetag]
    for m in messages:
        parts.append(_I.pack(len(m)))
        parts.append(m)
    return b"".join(parts)

