"""``zmpgait export`` and ``zmpgait robot-sim``: a gait as a file a real ERS-7 plays, and
the simulator answering as a robot over the robot-loop protocol."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import typer

from zmpgait.cli.app import FLOAT, app, user_errors
from zmpgait.errors import ParameterError

FORMATS = ("tekkotsu", "csv")


@app.command()
def export(
    gait: Annotated[Path | None, typer.Argument(
        help="gait TOML file (e.g. runs/default/best_gait.toml)", dir_okay=False)] = None,
    preset: Annotated[str | None, typer.Option(
        help="a gait preset instead of a file (see zmpgait walk --list-presets)")] = None,
    fmt: Annotated[str, typer.Option(
        "--format", help="tekkotsu (a MotionSequence, .mot) or csv (time_s and the 12 "
        "leg targets per 8 ms frame)")] = "tekkotsu",
    out: Annotated[Path | None, typer.Option(help="file to write", dir_okay=False)] = None,
    cycles: Annotated[int | None, typer.Option(
        help="whole gait cycles between the ramps (default: 10 s of walking)")] = None,
    ramp: Annotated[float, typer.Option(parser=FLOAT,
        help="ramp-in from the standing pose and ramp-out back to it [s]")] = 1.0,
    allow_fast: Annotated[bool, typer.Option(
        "--allow-fast", help="write it although a joint steps faster than a published "
        "walk commanded the real robot (says by how much)")] = False,
) -> None:
    """Write a gait as joint targets every 8 ms motion frame, played from rest.

    Ramp-in from the gait's standing pose, whole cycles, ramp-out back to it.
    Refused where a target lies past a joint's software limit, or a
    frame-to-frame step is faster than the fastest a published walk commanded
    the real robot (--allow-fast writes it anyway); Sony's recommended joint
    speeds are reported beside. Play it back with zmpgait walk --motion FILE.
    """
    from zmpgait import __version__
    from zmpgait.experiments.walk import resolve_gait
    from zmpgait.gait.motion import SONY_MAX_SPEED, check_motion, motion_of_gait
    from zmpgait.gait.motion_file import write_csv, write_tekkotsu
    from zmpgait.io.provenance import provenance
    from zmpgait.io.safefs import write_text
    from zmpgait.robot.ers7 import ers7

    with user_errors():
        if fmt not in FORMATS:
            raise ParameterError(f"--format = {fmt!r}; allowed: {', '.join(FORMATS)}")
        if (gait is None) == (preset is None):
            raise ParameterError("give a gait file or --preset NAME (one of them)")
        if out is None:
            raise ParameterError("--out FILE is needed: where to write the motion")
        if not (0.0 <= ramp <= 10.0):
            raise ParameterError(f"--ramp = {ramp:g} s; allowed: 0 to 10 s")
        g = resolve_gait(preset, gait)
        n = cycles if cycles is not None else math.ceil(10.0 / g.timing.period - 1e-9)
        if not (1 <= n <= 10000):
            raise ParameterError(f"--cycles = {n}; allowed: 1 to 10000")
        robot = ers7()
        motion = motion_of_gait(g, robot, n, ramp)
        check = check_motion(motion, robot)
        if check.limits:
            raise ParameterError("a target past a joint limit, which the robot would clip: "
                                 + "; ".join(str(f) for f in check.limits))
        if check.fast and not allow_fast:
            raise ParameterError(
                "a joint steps faster than any published walk commanded the real robot "
                f"(J1 {check.speed_limit[0]:.1f}, J2 {check.speed_limit[1]:.1f}, "
                f"J3 {check.speed_limit[2]:.1f} rad/s): "
                + "; ".join(str(f) for f in check.fast) + " (--allow-fast writes it)")
        p = provenance()
        worst = max(check.over_sony.items(), key=lambda kv: kv[1][1])
        comments = [
            f"{g.name}: {n} cycles of {g.timing.period:g} s between {ramp:g} s ramps, "
            f"{len(motion.frames)} frames of 8 ms ({motion.duration:.3f} s)",
            f"written by zmpgait {__version__} (commit {p.get('git_commit') or 'unknown'}) "
            f"at {p['utc_time']}",
            "joint order and signs: Tekkotsu ERS7Info.h outputNames (rotor J1, elvtr J2, "
            "knee J3), radians",
            f"fastest step {worst[0]} {worst[1][1]:.1f} x Sony's recommended "
            f"{SONY_MAX_SPEED[0 if 'rotor' in worst[0] else 1]:.2f} rad/s (ERS7Info.h "
            "MaxOutputSpeed, not enforced)"]
        if check.fast:
            comments.append("written with --allow-fast: " + "; ".join(str(f) for f in check.fast))
        text = (write_tekkotsu if fmt == "tekkotsu" else write_csv)(motion, comments, g)
        write_text(out, text)
    for f in check.fast:
        typer.echo(f"zmpgait: warning: {f}", err=True)
    typer.echo(f"wrote {out}: {g.name}, {len(motion.frames)} frames of 8 ms "
               f"({motion.duration:.2f} s: {ramp:g} s ramp, {n} cycles, {ramp:g} s ramp), "
               f"fastest step {worst[0]} {worst[1][1]:.1f} x Sony's recommended joint speed")


@app.command(name="robot-sim")
def robot_sim(
    noise: Annotated[float, typer.Option(parser=FLOAT,
        help="relative standard deviation of the noise on each measured term")] = 0.0,
    delay: Annotated[float, typer.Option(parser=FLOAT, help="seconds before each reply")] = 0.0,
    lose: Annotated[int, typer.Option(help="do not answer this trial (1-based; 0: none)")] = 0,
    crash: Annotated[int, typer.Option(
        help="exit instead of answering this trial (1-based; 0: none)")] = 0,
    pause: Annotated[str, typer.Option(
        help="TRIAL:SECONDS: ask for a pause before answering this trial")] = "",
    once_file: Annotated[Path | None, typer.Option(
        help="record the faults done here, so that each happens once over restarts",
        dir_okay=False)] = None,
    logs: Annotated[bool, typer.Option(
        "--logs", help="answer with the raw logs (accelerometer, head gyro, positions) "
        "instead of the measured terms")] = False,
) -> None:
    """A simulated robot behind the robot-loop protocol (docs/robot-loop.md).

    Reads zmpgait-robot/1 messages on standard input, walks each trial in the
    simulator and answers with the measured terms on standard output, as a
    program driving a real robot would; with measurement noise, delays, a lost
    reply, a crash or a pause on request. Run by zmpgait evolve with
    run.evaluator = "command" and [robot] command = ["zmpgait", "robot-sim"].
    """
    import sys

    from zmpgait.evolution.robot_sim import Faults, serve

    with user_errors():
        if not (0.0 <= noise <= 1.0):
            raise ParameterError(f"--noise = {noise:g}; allowed: 0 to 1")
        if not (0.0 <= delay <= 3600.0):
            raise ParameterError(f"--delay = {delay:g} s; allowed: 0 to 3600 s")
        if lose < 0 or crash < 0:
            raise ParameterError("--lose and --crash: a trial number, 1 or more (0: none)")
        at = None
        if pause:
            n, sep, secs = pause.partition(":")
            try:
                at = (int(n), float(secs))
            except ValueError:
                at = None
            if not sep or at is None or at[0] < 1 or not (0 <= at[1] <= 3600):
                raise ParameterError(f"--pause {pause!r}; allowed: TRIAL:SECONDS, e.g. 3:1.5")
        faults = Faults(noise, delay, lose, crash, at,
                        None if once_file is None else str(once_file), logs)
    raise typer.Exit(serve(faults, sys.stdin, sys.stdout))
