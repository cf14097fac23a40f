"""TOML files: strict reading with one-line errors, and minimal writing.

The standard library reads TOML but does not write it.

Enough for this project's files: top-level scalars, then one level of tables
of scalars and lists of scalars. Floats are written with ``repr`` so that a
value read back is bit-identical; infinities as ``inf``.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

from zmpgait.gait.params import ParameterError


def read_toml(path: str | Path, what: str) -> dict[str, Any]:
    """Parse a TOML file; :class:`ParameterError` says ``what`` is missing or broken."""
    path = Path(path)
    try:
        return tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ParameterError(f"{what} {path} does not exist") from None
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{what} {path} is not valid TOML: {exc}") from None


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        if math.isnan(v):
            return "nan"
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} {v!r} to TOML")


def dumps(data: dict[str, Any]) -> str:
    """TOML text of ``data`` (scalars first, then tables)."""
    lines = [f"{k} = {_value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    for k, v in data.items():
        if isinstance(v, dict):
            lines += ["", f"[{k}]"]
            lines += [f"{kk} = {_value(vv)}" for kk, vv in v.items() if vv is not None]
    return "\n".join(lines).lstrip("\n") + "\n"
