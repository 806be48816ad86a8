"""Values written as TOML text (``config show``, ``config init``): the one place that spells
them, for the sections (config/edit.py) and the outputs kept as lists of tables
(sinks/osc_endpoints.py)."""

from __future__ import annotations

from typing import Any


def toml_value(v: Any) -> str:
    """``v`` as a TOML value (a bool, a number, a list of them, a string)."""
    import json

    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    # a TOML basic string: JSON's escapes are TOML's, but not its surrogate pairs
    return json.dumps(str(v), ensure_ascii=False)
