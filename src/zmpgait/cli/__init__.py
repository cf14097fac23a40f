"""Command line: ``zmpgait walk | plan | evolve | paper | report | plot | runs |
bench | calibrate | model | view | experiment``.

Each command parses its options, calls the library function that does the
work, and turns a user mistake into a one-line error (exit code 2). One
module a command group; they register their commands on :data:`app` in the
order ``--help`` lists them.
"""

from __future__ import annotations

import importlib
import sys

import typer

from zmpgait.cli.app import _csv, _numbers, app, user_errors

__all__ = ["_csv", "_numbers", "app", "main", "user_errors"]
# The command groups register their commands on import, in this order, which
# is the order ``zmpgait --help`` lists them in.
_COMMANDS = tuple(importlib.import_module(f"zmpgait.cli.{name}")
                  for name in ("walk", "evolve", "experiments", "runs", "tools", "model",
                                       "export"))


def _given_value(param, argv: list[str]) -> str | None:
    """The value the command line gave an option whose value was refused."""
    for opt in getattr(param, "opts", None) or []:
        if not opt.startswith("-"):
            continue
        for k, arg in enumerate(argv):
            if arg == opt and k + 1 < len(argv):
                return argv[k + 1]
            if arg.startswith(opt + "="):
                return arg[len(opt) + 1:]
    return None


def main() -> int:
    """Console-script entry point: argument errors on one line, exit status 2;
    Ctrl-C, SIGTERM and SIGHUP stop a command cleanly with one line and exit
    status 128 + the signal's number (130, 143, 129; :mod:`zmpgait.io.signals`).

    The command-line library's own errors (Click's, vendored by newer Typer)
    are recognised by what they offer (``format_message`` and ``exit_code``),
    not by their module, which differs between Typer versions.
    """
    from zmpgait.io import signals

    def stopped(exc: BaseException | None) -> int:
        if not signals.announced():  # a command may have said more (evolve: how to resume)
            typer.echo(f"zmpgait: {signals.stopped_words(exc)}", err=True)
        return signals.exit_status(exc)

    from zmpgait.errors import SetupError, shown
    from zmpgait.io.mujoco_gl import check_mujoco_gl

    if not {"--help", "--version"} & set(sys.argv[1:]):
        try:  # before any command imports MuJoCo, which reads it
            check_mujoco_gl()
        except SetupError as exc:
            typer.echo(f"zmpgait: error: {shown(str(exc))}", err=True)
            return 2
    signals.install()
    try:
        rc = app(prog_name="zmpgait", standalone_mode=False)
    except KeyboardInterrupt as exc:
        signals.done()
        return stopped(exc)
    except Exception as exc:
        signals.done()
        if signals.stop_signal() is not None:
            # the stop was raised inside an extension module that turned it into
            # its own error (MuJoCo's import: "ImportError: initialization failed")
            return stopped(None)
        kind = type(exc).__name__
        if kind == "Abort":  # the command-line library's Ctrl-C (or stop signal)
            return stopped(exc)
        if not (hasattr(exc, "format_message") and hasattr(exc, "exit_code")):
            raise
        if kind == "NoArgsIsHelpError":  # a bare command group: its help
            typer.echo(exc.format_message())
            return 0
        message = " ".join(exc.format_message().split())
        given = _given_value(getattr(exc, "param", None), sys.argv[1:])
        if given is not None and repr(given) not in message:
            message += f" (got {given!r})"
        ctx = getattr(exc, "ctx", None)
        hint = f" (see {ctx.command_path} --help)" if ctx is not None else ""
        typer.echo(f"zmpgait: error: {shown(message + hint)}", err=True)
        return int(exc.exit_code)
    signals.done()
    if rc == 130 and signals.stop_signal() is not None:  # Typer's exit for a KeyboardInterrupt
        return stopped(None)
    return rc if isinstance(rc, int) else 0

