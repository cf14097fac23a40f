"""zmpgait: ZMP-planned, GA-evolved trot gaits for a simulated Sony AIBO ERS-7.

The Python API (:mod:`zmpgait.api`, loaded on first use so that ``import
zmpgait`` stays cheap)::

    import zmpgait

    result = zmpgait.walk("zmp-trot", speed=250.0, duration=5.0)
    summary = zmpgait.evolve(out="runs/mine", population=12, generations=5)
    gait = zmpgait.load_gait("runs/mine/best_gait.toml").replace(**{"timing.period": 0.45})
"""

__version__ = "0.4.0"

_API = {
    "walk": "zmpgait.api", "evolve": "zmpgait.api", "load_gait": "zmpgait.api",
    "save_gait": "zmpgait.api", "preset": "zmpgait.api", "presets": "zmpgait.api",
    "load_config": "zmpgait.api",
    "GaitParams": "zmpgait.gait.params", "TrialConfig": "zmpgait.sim.trial",
    "EvolveConfig": "zmpgait.evolution.config", "World": "zmpgait.sim.world",
    "StickField": "zmpgait.sim.terrain", "ParameterError": "zmpgait.errors",
    "ZmpgaitError": "zmpgait.errors",
}
__all__ = ["__version__", *_API]


def __getattr__(name: str):
    """The API's names, imported when first used."""
    if name in _API:
        import importlib

        return getattr(importlib.import_module(_API[name]), name)
    raise AttributeError(f"module 'zmpgait' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_API])

PARENT_ENV = "ZMPGAIT_PARENT_PID"
"""Set by a process that spawns evaluation workers: its PID."""


def _follow_parent() -> None:
    """In an evaluation worker being spawned, end with the parent from the start.

    A spawned worker imports this package before anything heavy (the parent's
    main module, or the unpickled worker function); if the parent dies while
    the worker is still importing, the worker must not live on, and a Ctrl-C
    or a hang-up of the terminal is the parent's alone (the worker ignores
    SIGINT and SIGHUP). On Linux the
    kernel then sends SIGKILL (``prctl(PR_SET_PDEATHSIG)``); a parent already
    gone by now ends the worker at once. :mod:`zmpgait.evolution.evaluate` adds a
    watchdog thread once the worker runs.
    """
    import multiprocessing.process
    import os

    parent = os.environ.get(PARENT_ENV, "")
    if not parent.isdigit() or not getattr(multiprocessing.process.current_process(),
                                           "_inheriting", False):
        return
    import signal

    # Ctrl-C and a closed terminal (SIGHUP) are the parent's to handle: it stops the
    # pool; SIGTERM keeps its default (the pool ends a broken pool's workers with it)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGHUP, signal.SIG_IGN)
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL, 0, 0, 0)  # PDEATHSIG
    except (OSError, AttributeError):
        pass
    if os.getppid() != int(parent):
        os._exit(0)


_follow_parent()
