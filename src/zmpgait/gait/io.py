"""Gait files (TOML): read with strict validation, write loadable files.

Layout::

    name = "my-gait"            # optional
    planner = "zmp"             # optional: kinematic (default) or zmp
    [posture]  front_height = 110.0 ...
    [timing]   period = 0.4 ...
    [locus]    step_length = 120.0 ...
    [zmp]      degree = 3, x_genes = [...], y_genes = [...]

A missing key takes the default preset's value; an unknown key, a wrong type
or an out-of-bounds value is refused with :class:`ParameterError`.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from zmpgait.gait.params import GaitParams, Locus, ParameterError, Posture, Timing, ZmpParams
from zmpgait.tomlio import dumps, read_toml

_GROUP_TYPES = {"posture": Posture, "timing": Timing, "locus": Locus, "zmp": ZmpParams}


def gait_from_dict(data: dict[str, Any], base: GaitParams | None = None) -> GaitParams:
    """Build a gait from a nested dict, filling gaps from ``base``."""
    base = base or GaitParams()
    unknown = sorted(set(data) - {"name", "planner", *_GROUP_TYPES})
    if unknown:
        raise ParameterError(
            f"unknown key {unknown[0]!r}; allowed top-level keys: name, planner, "
            + ", ".join(_GROUP_TYPES)
        )
    groups = {}
    for section, cls in _GROUP_TYPES.items():
        values = data.get(section, {})
        if not isinstance(values, dict):
            raise ParameterError(f"{section} must be a table, got {values!r}")
        names = [f.name for f in dataclasses.fields(cls)]
        for key in values:
            if key not in names:
                raise ParameterError(
                    f"unknown key {section}.{key!r}; allowed: {', '.join(names)}"
                )
        groups[section] = dataclasses.replace(getattr(base, section), **values)
    name = data.get("name", base.name)
    if not isinstance(name, str):
        raise ParameterError(f"name = {name!r} must be a string")
    planner = data.get("planner", base.planner)
    if not isinstance(planner, str):
        raise ParameterError(f"planner = {planner!r} must be a string")
    return GaitParams(name=name, planner=planner, **groups)


def load_gait(path: str | Path, base: GaitParams | None = None) -> GaitParams:
    """Read a gait TOML file (see module doc)."""
    data = read_toml(path, "gait file")
    try:
        return gait_from_dict(data, base)
    except ParameterError as exc:
        raise ParameterError(f"{path}: {exc}") from None


def dump_gait(gait: GaitParams) -> str:
    """TOML text of a gait, loadable by :func:`load_gait`."""
    return dumps(gait.to_dict())
