"""``zmpgait model`` and ``zmpgait view``: the model folder and the viewer."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from zmpgait.cli.app import (
    FLOAT,
    app,
    user_errors,
)
from zmpgait.errors import ParameterError


@app.command()
def model(
    out: Annotated[Path, typer.Option(
        help="folder for ers7.xml, scene.xml, assets/, ers7.png, README.md, CHANGELOG.md "
             "and LICENSE")] = Path("model"),
    thumbnail: Annotated[bool, typer.Option(
        help="render the thumbnail ers7.png (needs offscreen OpenGL)")] = True,
) -> None:
    """Write the model folder, laid out as in MuJoCo Menagerie.

    ers7.xml (the robot alone, with the standing keyframe "home"), scene.xml
    (includes ers7.xml, adds the carpet, light and sky), assets/ (the visual
    meshes), ers7.png (a thumbnail), README.md and CHANGELOG.md. View it with:
    python -m mujoco.viewer --mjcf=OUT/scene.xml
    """
    import warnings

    from zmpgait.outputs.export import write_model_folder

    with user_errors(), warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RuntimeWarning)
        files = write_model_folder(out, thumbnail=thumbnail)
    for w in caught:  # the thumbnail could not be rendered: the rest is written
        typer.echo(f"zmpgait: warning: {w.message}", err=True)
    typer.echo("wrote " + ", ".join(str(f) for f in files))


@app.command()
def view(
    gait: Annotated[Path | None, typer.Option(help="gait TOML file to walk", dir_okay=False)]
    = None,
    preset: Annotated[str | None, typer.Option(
        help="gait preset to walk (see zmpgait walk --list-presets)")] = None,
    trace: Annotated[Path | None, typer.Option(
        help="replay this trace.npz (from zmpgait walk --out) instead", dir_okay=False)] = None,
    speed: Annotated[float, typer.Option(
        parser=FLOAT, help="replay speed (1: real time)")] = 1.0,
    loop: Annotated[bool, typer.Option("--loop", help="replay until the window is closed")]
    = False,
    duration: Annotated[float, typer.Option(
        parser=FLOAT, help="walking time after the ramp [s]")] = 10.0,
) -> None:
    """Replay a walk in MuJoCo's viewer (needs a display).

    With --gait or --preset (default: the default preset) the trial runs first;
    with --trace a saved trace is replayed. The window stays open at the last
    frame until it is closed.
    """
    from zmpgait.outputs import view as v

    with user_errors():
        if trace is not None and (gait is not None or preset is not None):
            raise ParameterError("give either --trace or a gait (--gait/--preset), not both")
        if not speed > 0:
            raise ParameterError(f"--speed must be > 0, got {speed}")
        if trace is not None:
            from zmpgait.sim.world import build_model

            t, qpos = v.load_trace(trace)
            v.check_replay(build_model(), t, qpos, source=trace)
            v.check_display()
        else:
            from zmpgait.experiments.walk import resolve_gait, run_walk
            from zmpgait.sim.trial import TrialConfig

            g = resolve_gait(preset, gait)
            v.check_display()  # before the trial, not after it
            result = run_walk(g, trial=TrialConfig(duration=duration))
            t, qpos = result.trace.t, result.trace.qpos
        v.view(t, qpos, speed=speed, loop=loop)
