"""Gait files (TOML): read with strict validation, write loadable files.

Layout::

    name = "my-gait"            # optional
    planner = "zmp"             # optional: kinematic (default) or zmp
    ik_limits = "clip"          # optional: refuse (default) or clip
    kinematics = "exact"        # optional: exact (default) or runswift-quadwalk
    [posture]  front_height = 110.0 ...
    [timing]   period = 0.4 ...
    [locus]    step_length = 120.0 ...
    [zmp]      degree = 3, x_genes = [...], y_genes = [...]

A missing key takes the default preset's value; an unknown key, a wrong type
or an out-of-bounds value is refused with :class:`ParameterError`.

Files of zmpgait 0.1 still load: ``timing.duty_factor`` sets both
``fore_duty_factor`` and ``hind_duty_factor``, and ``locus.swing_shape`` is the
``cycloid`` locus's exponent for fore and hind legs (what 0.1 walked).
:func:`dump_gait` writes the current layout.
"""

from __future__ import annotations

from pathlib import Path

from zmpgait.gait.params import GaitParams, ParameterError, gait_from_dict
from zmpgait.io.tomlio import dumps, read_toml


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
