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
        field = deepest_field(text)
        where = f": field {field} holds arrays or tables" if field else " is"
        raise ParameterError(f"{what} {path}{where} nested too deeply to be a gait or config "
                             "file (a field is a number, a string, or a flat list of them)"
                             ) from None


def deepest_field(text: str) -> str | None:
    """The dotted name of the TOML field whose value is nested deepest in ``text``
    (arrays or inline tables), for a message on a file too deep to parse; None if
    none is nested. A scan of the text (quoted strings and comments passed over),
    not a parse: it needs no recursion, however deep the nesting."""
    table, key, field = "", "", None
    depth = best = 0
    i, n = 0, len(text)
    at_line_start = True
    while i < n:
        ch = text[i]
        if ch == "\n":
            at_line_start = True
            i += 1
            continue
        if ch in " \t\r":
            i += 1
            continue
        if ch == "#":
            i = text.find("\n", i)
            i = n if i < 0 else i
            continue
        if ch in "\"'":  # a string: to its closing quote (a basic one's escapes skipped)
            j = i + 1
            while j < n and text[j] != ch and text[j] != "\n":
                j += 2 if ch == '"' and text[j] == "\\" else 1
            i = j + 1
            at_line_start = False
            continue
        if depth == 0 and at_line_start and ch == "[":  # a table header
            end = text.find("\n", i)
            end = n if end < 0 else end
            table = text[i:end].strip().strip("[]").strip()
            i = end
            continue
        if depth == 0 and at_line_start:  # a key, up to its '='
            eq = text.find("=", i)
            end = text.find("\n", i)
            if eq < 0 or (0 <= end < eq):
                i = n if end < 0 else end
                continue
            key = text[i:eq].strip()
            i = eq + 1
            at_line_start = False
            continue
        at_line_start = False
        if ch in "[{":
            depth += 1
            if depth > best:
                best, field = depth, f"{table}.{key}" if table else key
        elif ch in "]}":
            depth = max(depth - 1, 0)
        i += 1
    return field if best > 1 else None


def dumps(data: dict[str, Any]) -> str:
    """TOML text of ``data`` (scalars first, then tables), written by tomli-w.

    ``None`` values inside tables are left out (TOML has no null); floats are
    written so that a value read back is bit-identical.
    """
    clean = {k: ({kk: vv for kk, vv in v.items() if vv is not None}
                 if isinstance(v, dict) else v) for k, v in data.items()}
    return tomli_w.dumps(clean)
