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
from zmpgait.io.readers import TOML_MAX, read_text

MAX_BYTES = TOML_MAX
"""Largest TOML file read [bytes]: this project's files are a few kB."""


def read_toml(path: str | Path, what: str, *, follow: bool = True) -> dict[str, Any]:
    """Parse a TOML file; :class:`ParameterError` says ``what`` is missing or broken.

    Only a regular file of at most :data:`MAX_BYTES` of UTF-8 text is read
    (:func:`~zmpgait.io.readers.read_text`: a FIFO, a device or a folder is
    refused without blocking); every way it can fail is one line naming the file.
    ``follow=False``: a file of a folder the project reads (a run's config), where
    a symbolic link is refused, not followed.
    """
    path = Path(path)
    text = read_text(path, what, MAX_BYTES, expected="a TOML file", follow=follow)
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
