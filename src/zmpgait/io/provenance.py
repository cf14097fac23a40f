"""Where a result came from: software versions, commit, platform, command, time.

Every JSON file the project writes carries :func:`provenance` under the key
``provenance`` (see :func:`zmpgait.io.jsonio.write_json`), and the report shows
it, so that a number can be traced to the code and libraries that made it.
"""

from __future__ import annotations

import functools
import platform
import shlex
import subprocess
import sys
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import Any

LIBRARIES = ("mujoco", "numpy", "scipy", "matplotlib")
"""Libraries whose versions decide the numbers (simulation, maths, figures)."""


def _version(dist: str) -> str | None:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


@functools.cache
def git_commit() -> str | None:
    """Commit of the checkout the package runs from (``+dirty`` with local
    changes), or None when it is not run from a git checkout."""
    import zmpgait

    root = Path(zmpgait.__file__).resolve().parents[2]  # src/zmpgait/__init__.py -> checkout
    if not (root / ".git").exists():
        return None
    try:
        def git(*args: str) -> str:
            return subprocess.run(["git", "-C", str(root), *args], capture_output=True,
                                  text=True, check=True, timeout=10).stdout.strip()

        commit = git("rev-parse", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no", "--", "src")
    except (OSError, subprocess.SubprocessError):
        return None
    return commit + ("+dirty" if dirty else "")


@functools.cache
def _static() -> dict[str, Any]:
    from zmpgait import __version__

    return {"zmpgait_version": __version__, "git_commit": git_commit(),
            **{f"{lib}_version": _version(lib) for lib in LIBRARIES},
            "python_version": platform.python_version(),
            "platform": platform.platform()}


def provenance() -> dict[str, Any]:
    """Versions, commit, platform, this process's command line and the UTC time."""
    argv = [Path(sys.argv[0]).name, *sys.argv[1:]] if sys.argv and sys.argv[0] else []
    return {**_static(), "command": shlex.join(argv),
            "utc_time": datetime.now(UTC).isoformat(timespec="seconds")}


def describe(p: dict[str, Any]) -> str:
    """One line of a provenance record, for reports and ``zmpgait runs``; a field of
    another kind than the record's own (a file's, not trusted) is shown as it is."""
    def get(key: str) -> Any:
        v = p.get(key) if isinstance(p, dict) else None
        return v if isinstance(v, str) or v is None else repr(v)

    commit = get("git_commit")
    return (f"zmpgait {get('zmpgait_version')}"
            + (f" ({commit[:12]}{'+dirty' if commit.endswith('+dirty') else ''})"
               if commit else "")
            + f", MuJoCo {get('mujoco_version')}, NumPy {get('numpy_version')}, "
              f"SciPy {get('scipy_version')}, Python {get('python_version')} on "
              f"{get('platform')}, {get('utc_time')}: {get('command')}")


def made_by_zmpgait(path: str | Path) -> bool:
    """Whether ``path`` is a JSON record zmpgait wrote: a regular file of its folder
    (no link) holding an object whose ``provenance`` names a zmpgait version (what
    :func:`~zmpgait.io.jsonio.write_json` adds); an output folder of an older
    zmpgait, which wrote no marker, is recognised by it."""
    from zmpgait.errors import ZmpgaitError
    from zmpgait.io.readers import read_json

    try:
        record = read_json(path, "record", follow=False)
    except ZmpgaitError:
        return False
    prov = record.get("provenance")
    return isinstance(prov, dict) and isinstance(prov.get("zmpgait_version"), str)
