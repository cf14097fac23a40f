"""Stop signals: SIGTERM and SIGHUP stop a command as Ctrl-C does.

A service manager (systemd, ``docker stop``, a batch scheduler) stops a
process with SIGTERM; a closed terminal sends SIGHUP. By default either ends
the process at once, with no clean-up: a run's lock names a dead process and
``multiprocessing`` warns of leaked semaphores. :func:`install` makes each
raise :class:`Stopped` in the main thread instead: a
:class:`KeyboardInterrupt`, so every path that stops cleanly on Ctrl-C
(checkpoint kept, workers shut down, lock released) serves them too, and the
command line exits with status 128 + the signal's number (143, 129), as a
shell reports a process that the signal ended.

A second stop signal while the first one's clean-up runs is ignored
(``kill -9`` still ends a process at once). A signal the process was started
with ignored (``nohup``) stays ignored.
"""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Iterator

STOP_SIGNALS: tuple[signal.Signals, ...] = (signal.SIGTERM, signal.SIGHUP)
"""The signals :func:`install` turns into :class:`Stopped`."""

_received: list[int] = []  # the stop signal being handled (at most one)
_state = {"interrupted": False, "announced": False, "done": False}


class Stopped(KeyboardInterrupt):
    """A stop signal arrived (its number: :attr:`signum`)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = int(signum)

    def __str__(self) -> str:
        return f"stopped by {signal_name(self.signum)}"


def signal_name(signum: int) -> str:
    """``SIGTERM`` for 15, and so on."""
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


def _stop(signum: int, frame: object) -> None:
    if _received or _state["done"]:  # already stopping, or exiting: let that finish
        return
    _received.append(signum)
    raise Stopped(signum)


def _interrupt(signum: int, frame: object) -> None:
    _state["interrupted"] = True
    raise KeyboardInterrupt


def install() -> None:
    """Make SIGTERM and SIGHUP raise :class:`Stopped` in the main thread (call it
    there, once, at the start of a command); one that is ignored stays ignored.
    Ctrl-C raises :class:`KeyboardInterrupt` as ever, and is recorded
    (:func:`stop_signal`)."""
    _received.clear()
    _state.update(interrupted=False, announced=False, done=False)
    for sig in STOP_SIGNALS:
        if signal.getsignal(sig) is signal.SIG_DFL:
            signal.signal(sig, _stop)
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, _interrupt)


def done() -> None:
    """The command has ended: a stop signal from now on is ignored (the process
    is exiting; a stop raised in its exit handlers would only print a traceback)."""
    _state["done"] = True


def stop_signal() -> int | None:
    """The signal that is stopping the process since :func:`install`: the stop
    signal, else SIGINT after a Ctrl-C, else None."""
    if _received:
        return _received[0]
    return int(signal.SIGINT) if _state["interrupted"] else None


def announce(message: str) -> None:
    """Print the one line that says the command stopped (stderr); the command
    line then adds none of its own (:func:`announced`)."""
    import sys

    print(message, file=sys.stderr, flush=True)
    _state["announced"] = True


def announced() -> bool:
    """Whether a command has printed its stop line (:func:`announce`)."""
    return _state["announced"]


@contextlib.contextmanager
def hangup_blocked() -> Iterator[None]:
    """Block SIGHUP in this thread while child processes start (a worker pool and
    ``multiprocessing``'s resource tracker): they inherit the blocked signal, so a
    closed terminal, which hangs up the whole process group, stops only the parent,
    which then shuts them down (the resource tracker ignores SIGINT and SIGTERM
    itself, not SIGHUP: killed by it, it would report leaks it cannot clean). A
    SIGHUP that arrives meanwhile is delivered when the block ends."""
    import multiprocessing.resource_tracker as tracker

    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGHUP})
    try:
        tracker.ensure_running()
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def received(exc: BaseException | None = None) -> int:
    """The number of the signal that stops the process: that of ``exc`` (a
    :class:`Stopped`, or an exception raised while handling one), else the first
    stop signal received, else SIGINT's (a Ctrl-C)."""
    seen: set[int] = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, Stopped):
            return exc.signum
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return _received[0] if _received else int(signal.SIGINT)


def exit_status(exc: BaseException | None = None) -> int:
    """The exit status of a process stopped by :func:`received`'s signal: 128 + its number."""
    return 128 + received(exc)


def stopped_words(exc: BaseException | None = None) -> str:
    """``interrupted`` (Ctrl-C) or ``stopped by SIGTERM`` / ``SIGHUP``, for the message."""
    signum = received(exc)
    return "interrupted" if signum == signal.SIGINT else f"stopped by {signal_name(signum)}"


__all__ = ["STOP_SIGNALS", "Stopped", "announce", "announced", "done", "exit_status",
           "hangup_blocked", "install", "received", "signal_name", "stop_signal",
           "stopped_words"]
