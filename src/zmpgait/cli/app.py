"""The command line's application object and what every command shares: the
one-line user errors, ``--json`` output, the evaluator options, list parsers."""

from __future__ import annotations

import contextlib
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated, Any

import typer

from zmpgait.errors import ParameterError, ZmpgaitError, shown
from zmpgait.io.jsonio import dumps as strict_json

app = typer.Typer(
    add_completion=False, pretty_exceptions_enable=False, no_args_is_help=True,
    rich_markup_mode=None,  # units like [mm/s] are text, not markup
    help="Evolve and measure ZMP-planned trot gaits of a simulated AIBO ERS-7.",
)


def _version(value: bool) -> None:
    if value:
        from zmpgait import __version__
        from zmpgait.io.provenance import git_commit

        commit = git_commit()
        typer.echo(f"zmpgait {__version__}" + (f" (commit {commit})" if commit else ""))
        raise typer.Exit()


@app.callback()
def _main(
    version: Annotated[bool, typer.Option(
        "--version", callback=_version, is_eager=True,
        help="print the version (and the git commit of a checkout) and exit")] = False,
) -> None:
    """Evolve and measure ZMP-planned trot gaits of a simulated AIBO ERS-7."""


_NUMBER = re.compile(r"[+-]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?"
                     r"|[+-]?(inf|infinity|nan)", re.IGNORECASE)


def _plain_float(value: Any) -> float:
    """A number as a person writes it: ASCII digits, one ``.``, an exponent, a sign
    (or ``inf``, ``nan``). Python's ``float()`` also takes ``1_0`` (10) and other
    scripts' digits; a number option refuses them, naming the value and what is
    allowed."""
    if isinstance(value, str) and not _NUMBER.fullmatch(value.strip()):
        raise typer.BadParameter(f"{value!r} is not a number: digits with one '.', an "
                                 "exponent such as 'e-3' and a sign are allowed (no '_', "
                                 "no spaces inside)")
    return float(value)


_plain_float.__name__ = "float"  # the metavar --help shows: FLOAT
FLOAT = _plain_float
"""The parser of every number option (``typer.Option(parser=FLOAT)``)."""


JsonOut = Annotated[bool, typer.Option(
    "--json", help="print the result as one JSON object instead of the summary")]
EvaluatorOpt = Annotated[str | None, typer.Option(
    help="the evolutions' backend: process, threaded, serial or ray (all give the same "
         "fitnesses), or warp (one MuJoCo Warp batch; agrees within the trial noise)  "
         "[default: process]")]
AddressOpt = Annotated[str | None, typer.Option(
    help="with --evaluator ray: the Ray cluster, HEAD:6379  [default: a local Ray]")]


def _echo_json_file(path: Path) -> None:
    """Print a result file the command wrote as one line of JSON."""
    import json

    typer.echo(strict_json(json.loads(path.read_text())))


@contextlib.contextmanager
def user_errors() -> Iterator[None]:
    """Print a user error (the project's own, or the file system's) as one line
    (control characters from files shown escaped, :func:`zmpgait.errors.shown`)
    and exit 2; any other exception is a bug and keeps its traceback."""
    try:
        yield
    except ZmpgaitError as exc:
        typer.echo(f"zmpgait: error: {shown(str(exc))}", err=True)
        raise typer.Exit(2) from None
    except OSError as exc:  # the file it was about, and the errno's name (ENOSPC, ...)
        from zmpgait.io.readers import os_error_text

        typer.echo(f"zmpgait: error: {shown(os_error_text(exc))}", err=True)
        raise typer.Exit(2) from None


@contextlib.contextmanager
def own_out(out: Path, kind: str, *records: str) -> Iterator[Path]:
    """The command's own ``kind`` folder ``out`` while the block writes there
    (:func:`~zmpgait.io.safefs.claim_folder`): new, empty, one it wrote (its
    ``.zmpgait-<kind>`` marker), or an older zmpgait's, recognised by one of its
    ``records`` (written with zmpgait's provenance) being there; else refused
    before the block. A block that ends having written nothing (its input refused)
    leaves the folder as it was: no marker, no folder it made."""
    from zmpgait.io.provenance import made_by_zmpgait
    from zmpgait.io.safefs import claim_folder, has_marker, marker_path

    existed, marked = out.exists(), has_marker(out, kind)
    claim_folder(out, kind, older=lambda d: any(made_by_zmpgait(d / r) for r in records))
    try:
        yield out
    finally:
        marker = marker_path(out, kind)
        with contextlib.suppress(OSError):
            if not marked and [p.name for p in out.iterdir()] == [marker.name]:
                marker.unlink()
                if not existed:
                    out.rmdir()


def _execution(evaluator: str | None, address: str | None, base: Any = None) -> Any:
    """``base`` (default: the built-in config) evaluated by ``--evaluator`` at
    ``--address``, each checked as a config file's would be."""
    from zmpgait.evolution.config import EvolveConfig

    cfg = base if base is not None else EvolveConfig()
    return cfg.with_overrides(evaluator=evaluator, address=address)


def _csv(values: list[str] | None, option: str) -> list[str]:
    """Items of a list option given as ``--opt a,b`` and/or ``--opt a --opt b``."""
    items = [x.strip() for v in values or [] for x in v.split(",")]
    if any(not x for x in items):
        raise ParameterError(f"{option}: an empty item in {','.join(values or [])!r}")
    return items


def _numbers(values: list[str] | None, option: str, unit: str) -> list[float]:
    out = []
    for x in _csv(values, option):
        try:
            out.append(float(x))
        except ValueError:
            raise ParameterError(f"{option}: {x!r} is not a number [{unit}]") from None
    return out
