"""``zmpgait plot`` and ``zmpgait runs``: a run's figure and the run folders."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from zmpgait.cli.app import (
    app,
    user_errors,
)
from zmpgait.errors import shown
from zmpgait.io.jsonio import dumps as strict_json


@app.command("plot")
def plot_run(
    run_dir: Annotated[Path, typer.Argument(help="an evolution run folder")],
    out: Annotated[Path | None, typer.Option(help="PNG (default RUN_DIR/learning_curve.png)")]
    = None,
) -> None:
    """Redraw a run's learning curve from its files."""
    from zmpgait.evolution.run import plot_run

    with user_errors():
        path = plot_run(run_dir, out)
    typer.echo(f"wrote {path}")


@app.command()
def runs(
    root: Annotated[Path, typer.Argument(help="folder searched for run folders")] = Path("runs"),
    compare: Annotated[tuple[Path, Path] | None, typer.Option(
        help="compare two run folders: config differences and results")] = None,
    json_out: Annotated[bool, typer.Option("--json", help="print one JSON object")] = False,
) -> None:
    """List the run folders under ROOT (config, status, best fitness and speed),
    or compare two."""
    from zmpgait.evolution.runs import compare as compare_runs
    from zmpgait.evolution.runs import find_runs, format_compare, format_runs, read_run

    with user_errors():
        if compare is not None:
            c = compare_runs(read_run(compare[0]), read_run(compare[1]))
            typer.echo(strict_json(c, indent=1) if json_out else shown(format_compare(c)))
            return
        found = find_runs(root)
    if json_out:
        typer.echo(strict_json({"root": str(root), "runs": [r.row() for r in found]}, indent=1))
    else:
        typer.echo(shown(format_runs(found, root)))  # a file's escapes stay text
