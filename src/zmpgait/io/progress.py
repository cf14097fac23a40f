"""Progress bars (tqdm) for every step that can take more than a few seconds.

Bars go to stderr and show only on a terminal (tqdm's ``disable=None``), so
logs and tests stay clean; ``ZMPGAIT_PROGRESS=1`` forces them on, ``0`` off.
"""

from __future__ import annotations

import os
from typing import Any


def enabled() -> bool | None:
    """True/False when ``ZMPGAIT_PROGRESS`` says so, else None (on a terminal only)."""
    v = os.environ.get("ZMPGAIT_PROGRESS", "").strip().lower()
    if v in ("1", "true", "yes", "on"):
        return True
    if v in ("0", "false", "no", "off"):
        return False
    return None


def bar(total: int | None, desc: str, unit: str = "it", **kw: Any):
    """A tqdm bar of ``total`` steps, shown as :func:`enabled` says."""
    from tqdm import tqdm

    on = enabled()
    return tqdm(total=total, desc=desc, unit=unit, dynamic_ncols=True, leave=False,
                disable=(None if on is None else not on), **kw)
