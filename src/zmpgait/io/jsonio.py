"""Strict JSON out: a number that is not finite is written as ``null``.

Python's ``json`` writes ``NaN`` and ``Infinity``, which are not JSON; a
metric that could not be measured (a trial too short, no two-leg stance) is
NaN inside the project and ``null`` in what it prints or writes.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any


def finite(obj: Any) -> Any:
    """``obj`` with every non-finite float replaced by None (recursively)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [finite(v) for v in obj]
    return obj


def dumps(obj: Any, **kw: Any) -> str:
    """Strict JSON text of ``obj`` (see module doc)."""
    return json.dumps(finite(obj), allow_nan=False, **kw)


def atomic_write(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` so that a crash leaves old or new, never half,
    and nothing but ``path`` is touched (:func:`zmpgait.io.safefs.write_text`: a
    temporary file of its own, never through a link)."""
    from zmpgait.io.safefs import write_text

    write_text(path, text)


def write_json(path: str | Path, obj: dict[str, Any], indent: int = 1) -> Path:
    """Write ``obj`` as strict JSON with its :func:`~zmpgait.io.provenance.provenance`
    (key ``provenance``), atomically; returns the path."""
    from zmpgait.io.provenance import provenance

    atomic_write(path, dumps({**obj, "provenance": provenance()}, indent=indent) + "\n")
    return Path(path)
