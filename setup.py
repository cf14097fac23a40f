"""The one build step pyproject.toml cannot declare: the Gymnasium start-up hook.

Everything else about the build is in pyproject.toml. This ships the hook that
registers ``zmpgait/ERS7Walk-v0`` whenever Gymnasium is imported
(src/zmpgait/envs/_gymnasium_hook.py says how) as two files at the root of
site-packages, the pattern of virtualenv's ``_virtualenv.pth``:

- ``_zmpgait_gymnasium.py``: a copy of the hook (pip byte-compiles it on install);
- ``zmpgait-gymnasium.pth``: its one line, ``import _zmpgait_gymnasium``, which
  Python's ``site`` runs at every start-up.

Both go where the wheel's root is packed from:

- a wheel (``pip install .``, ``pip wheel .``): ``build_lib``;
- a PEP 660 editable install (``pip install -e .``): setuptools runs
  ``build_py`` in editable mode and packs the folder it points ``install_lib``
  at (the unpacked editable wheel) as the wheel's root.

The editable install holds a copy of the hook: after editing the hook,
reinstall (``pip install -e .``).
"""

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

HOOK = Path(__file__).resolve().parent / "src" / "zmpgait" / "envs" / "_gymnasium_hook.py"
MODULE = "_zmpgait_gymnasium"
PTH = "zmpgait-gymnasium.pth"


class BuildPyWithPth(build_py):
    """``build_py`` that also writes :data:`MODULE` and :data:`PTH` at the wheel's root."""

    def run(self) -> None:
        super().run()
        if getattr(self, "editable_mode", False):
            root = Path(self.get_finalized_command("install").install_lib)
        else:
            root = Path(self.build_lib)
        root.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(HOOK, root / f"{MODULE}.py")
        (root / PTH).write_text(f"import {MODULE}\n", encoding="utf-8")


setup(cmdclass={"build_py": BuildPyWithPth})
