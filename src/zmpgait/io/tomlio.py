"""TOML files: strict reading with one-line errors, and writing (tomli-w).

The standard library reads TOML but does not write it; tomli-w does, with
strings escaped so that any value reads back as written.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

import tomli_w

from zmpgait.errors import ParameterError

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
    except ValueError as exc:  # e.g. an integer of more than 4300 digits
        raise ParameterError(f"{what} {path} is not valid TOML: {exc}") from None
    except RecursionError:
        raise ParameterError(f"{what} {path} is nested too deeply to be a gait or config "
                             "file") from None


def dumps(data: dict[str, Any]) -> str:
    """TOML text of ``data`` (scalars first, then tables), written by tomli-w.

    ``None`` values inside tables are left out (TOML has no null); floats are
    written so that a value read back is bit-identical.
    """
    clean = {k: ({kk: vv for kk, vv in v.items() if vv is not None}
                 if isinstance(v, dict) else v) for k, v in data.items()}
    return tomli_w.dumps(clean)
