"""Start-up hook: register ``zmpgait/ERS7Walk-v0`` when Gymnasium is imported.

Gymnasium 1.x has no plugin entry points: ``gymnasium.make(id)`` finds only ids
registered in the running interpreter. So that
``python -c "import gymnasium; gymnasium.make('zmpgait/ERS7Walk-v0')"`` works with
no import of zmpgait, the build (setup.py) ships a copy of this file as the
top-level module ``_zmpgait_gymnasium`` and ``zmpgait-gymnasium.pth``, whose one
line ``import _zmpgait_gymnasium`` Python's ``site`` runs at every start-up, in
a wheel and in an editable install.

At start-up it imports nothing (``sys`` is loaded) and puts one finder first on
``sys.meta_path``. The finder answers only for ``gymnasium``: it takes the spec
the other finders give and wraps its loader, which removes the finder when it
runs (a look-up alone, ``importlib.util.find_spec``, leaves it in place). Once Gymnasium's
own ``__init__`` has run, the wrapped loader calls ``gymnasium.register`` with a
string entry point, so zmpgait and MuJoCo load only when an env is made. The
module's ``__loader__`` and ``__spec__.loader`` stay Gymnasium's own. A failure
to register is one line on stderr, never a failed ``import gymnasium``.

Keep it free of imports and cheap: it runs in every Python process of the
environment. ``zmpgait.envs`` registers the same id with the same entry point
and ``max_episode_steps`` (whichever runs first wins; the other sees the id and
does nothing).
"""

import sys

ENV_ID = "zmpgait/ERS7Walk-v0"
ENTRY_POINT = "zmpgait.envs.ers7_walk:ERS7WalkEnv"
MAX_EPISODE_STEPS = 1250  # the env's default episode: 10 s of 8 ms frames (zmpgait.envs)


def _register(gymnasium):
    try:
        if ENV_ID not in gymnasium.registry:
            gymnasium.register(id=ENV_ID, entry_point=ENTRY_POINT,
                               max_episode_steps=MAX_EPISODE_STEPS)
    except Exception as exc:  # never break Gymnasium's own import
        sys.stderr.write(f"zmpgait: could not register {ENV_ID} with Gymnasium: "
                         f"{type(exc).__name__}: {exc}\n")


class _RegisteringLoader:
    """Gymnasium's loader, registering the id once the module has executed (and
    taking ``finder`` off ``sys.meta_path`` then: its work is done)."""

    def __init__(self, loader, finder=None):
        self.loader = loader
        self.finder = finder

    def create_module(self, spec):
        create = getattr(self.loader, "create_module", None)
        return create(spec) if create is not None else None

    def exec_module(self, module):
        try:
            sys.meta_path.remove(self.finder)
        except ValueError:
            pass
        module.__loader__ = self.loader  # the module looks unhooked
        if getattr(module, "__spec__", None) is not None:
            module.__spec__.loader = self.loader
        self.loader.exec_module(module)
        _register(module)

    def __getattr__(self, name):
        return getattr(self.loader, name)


class _GymnasiumFinder:
    """First on ``sys.meta_path`` until ``gymnasium`` is imported, then gone; a
    look-up that imports nothing (``importlib.util.find_spec``) leaves it there."""

    def find_spec(self, fullname, path=None, target=None):
        if fullname != "gymnasium":
            return None
        for finder in sys.meta_path:
            if finder is self:
                continue
            find = getattr(finder, "find_spec", None)
            spec = find(fullname, path, target) if find is not None else None
            if spec is not None:
                break
        else:
            return None  # not installed: the import fails as it would without us
        if spec.loader is not None and hasattr(spec.loader, "exec_module"):
            spec.loader = _RegisteringLoader(spec.loader, self)
        return spec


def install():
    """Register now if Gymnasium is loaded, else wait for its import."""
    module = sys.modules.get("gymnasium")
    if module is not None:
        if hasattr(module, "register"):
            _register(module)
    elif not any(type(f).__name__ == "_GymnasiumFinder" for f in sys.meta_path):
        sys.meta_path.insert(0, _GymnasiumFinder())


install()
