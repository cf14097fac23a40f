"""zmpgait: ZMP-planned, GA-evolved trot gaits for a simulated Sony AIBO ERS-7."""

__version__ = "0.3.0"

PARENT_ENV = "ZMPGAIT_PARENT_PID"
"""Set by a process that spawns evaluation workers: its PID."""


def _follow_parent() -> None:
    """In an evaluation worker being spawned, end with the parent from the start.

    A spawned worker imports this package before anything heavy (the parent's
    main module, or the unpickled worker function); if the parent dies while
    the worker is still importing, the worker must not live on, and a Ctrl-C
    in the terminal is the parent's alone (the worker ignores SIGINT). On Linux the
    kernel then sends SIGKILL (``prctl(PR_SET_PDEATHSIG)``); a parent already
    gone by now ends the worker at once. :mod:`zmpgait.evolve.evaluate` adds a
    watchdog thread once the worker runs.
    """
    import multiprocessing.process
    import os

    parent = os.environ.get(PARENT_ENV, "")
    if not parent.isdigit() or not getattr(multiprocessing.process.current_process(),
                                           "_inheriting", False):
        return
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL, 0, 0, 0)  # PDEATHSIG
    except (OSError, AttributeError):
        pass
    if os.getppid() != int(parent):
        os._exit(0)


_follow_parent()
