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

MAX_BYTES = 1 << 20
"""Largest TOML file read [bytes]: this project's files are a few kB."""


def read_toml(path: str | Path, what: str) -> dict[str, Any]:
    """Parse a TOML file; :class:`ParameterError` says ``what`` is missing or broken.

    Only a regular file of at most :data:`MAX_BYTES` of UTF-8 text is read (a
    FIFO, a device or a folder would hang or fail later); every way it can
    fail is one line naming the file.
    """
    import stat

    path = Path(path)
    try:
        st = path.stat()
    except FileNotFoundError:
        raise ParameterError(f"{what} {path} does not exist") from None
    except OSError as exc:
        raise ParameterError(f"{what} {path} cannot be read ({exc.strerror})") from None
    if not stat.S_ISREG(st.st_mode):
        kind = "a folder" if stat.S_ISDIR(st.st_mode) else "not a regular file"
        raise ParameterError(f"{what} {path} is {kind}; a TOML file is expected")
    if st.st_size > MAX_BYTES:
        raise ParameterError(f"{what} {path} is {st.st_size} bytes; at most {MAX_BYTES} "
                             "are read (a TOML file of a few kB is expected)")
    try:
        with open(path, "rb") as f:
            text = f.read(MAX_BYTES + 1).decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ParameterError(f"{what} {path} is not UTF-8 text (byte {exc.start}); a TOML "
                             "file is expected") from None
    except OSError as exc:
        raise ParameterError(f"{what} {path} cannot be read ({exc.strerror})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{what} {path} is not valid TOML: {exc}") from None
    except RecursionError:
        raise ParameterError(f"{what} {path} is nested too deeply to be a gait or config "
                             "file") from None


_ESCAPES = {"\\": "\\\\", '"': '\\"', "\n": "\\n", "\t": "\\t", "\r": "\\r",
            "\b": "\\b", "\f": "\\f"}


def _string(v: str) -> str:
    """A TOML basic string: escapes and control characters written so that it
    reads back as ``v``."""
    out = []
    for ch in v:
        if ch in _ESCAPES:
            out.append(_ESCAPES[ch])
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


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
        return _string(v)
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
