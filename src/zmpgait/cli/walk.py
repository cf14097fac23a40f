"""``zmpgait walk`` and ``zmpgait plan``: one gait's trial and its ZMP plan."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from zmpgait.cli.app import (
    FLOAT,
    JsonOut,
    app,
    user_errors,
)
from zmpgait.errors import ParameterError
from zmpgait.io.jsonio import dumps as strict_json


@app.command()
def walk(
    preset: Annotated[str | None, typer.Option(
        help="gait preset (see --list-presets; default: the planner's)")] = None,
    gait: Annotated[Path | None, typer.Option(help="gait TOML file", dir_okay=False)] = None,
    planner: Annotated[str | None, typer.Option(
        help="gait planner: kinematic or zmp (default: the gait's own)")] = None,
    speed: Annotated[float | None, typer.Option(parser=FLOAT,
        help="speed command [mm/s]; sets the step length")] = None,
    forward: Annotated[float | None, typer.Option(parser=FLOAT,
        help="forward speed command [mm/s]: the same as --speed")] = None,
    left: Annotated[float | None, typer.Option(parser=FLOAT,
        help="sideways speed command [mm/s], to the left (negative: right); sets the "
             "side step")] = None,
    turn: Annotated[float | None, typer.Option(parser=FLOAT,
        help="turn rate command [deg/s], counter-clockwise (negative: clockwise); sets "
             "the turn step")] = None,
    duration: Annotated[float, typer.Option(
        parser=FLOAT, help="walking time after the ramp [s]")] = 10.0,
    seed: Annotated[int, typer.Option(min=0, max=2**32 - 1,
                                      help="seed of the overhead-camera noise")] = 0,
    json_out: Annotated[bool, typer.Option("--json", help="print one JSON object")] = False,
    video: Annotated[Path | None, typer.Option(help="render the trial to FILE.mp4")] = None,
    out: Annotated[Path | None, typer.Option(
        help="write metrics.json, gait.toml, trace.npz, walk.png here: a new or empty "
             "folder, or one walk --out wrote")] = None,
    force: Annotated[bool, typer.Option(
        help="with --out: replace the files of a walk folder an older zmpgait wrote "
             "(no .zmpgait-walk marker)")] = False,
    list_presets: Annotated[bool, typer.Option(
        "--list-presets", help="print the preset names, one a line, and exit")] = False,
    beacon: Annotated[float | None, typer.Option(parser=FLOAT,
        help="steer at a beacon this far straight ahead [m], the turn command corrected "
             "every gait cycle, as the real robots' speeds were timed")] = None,
    motion: Annotated[Path | None, typer.Option(
        help="play this motion file (a Tekkotsu MotionSequence or a CSV of joint targets, "
             "as zmpgait export writes them) instead of planning the gait; its gait "
             "(in the file, or --gait / --preset) gives the planned figures",
        dir_okay=False)] = None,
    draws: Annotated[bool, typer.Option(
        "--draws", help="also walk the gait on each recorded posterior draw of the model's "
                        "constants and report the speed's 5-95 % range over them (the "
                        "model's own uncertainty)")] = False,
) -> None:
    """Walk a gait on the default carpet and print its metrics."""
    from zmpgait.experiments.walk import resolve_gait, run_walk, write_walk
    from zmpgait.outputs.render.video import write_walk_video
    from zmpgait.sim.trial import TrialConfig

    if list_presets:
        from zmpgait.gait.presets import preset_names

        typer.echo("\n".join(preset_names()))
        return
    with user_errors():
        if out is not None:  # before the work: a folder that is not the walk's is refused
            from zmpgait.experiments.walk import WALK_FOLDER
            from zmpgait.io.safefs import check_folder

            check_folder(out, **WALK_FOLDER, force=force)
        if video is not None:  # before the work: a bad path is said at once
            from zmpgait.outputs.render.video import check_video_path

            check_video_path(video)
        if forward is not None and speed is not None and forward != speed:
            raise ParameterError(f"--forward {forward:g} and --speed {speed:g} differ; they "
                                 "are the same command (forward speed [mm/s]): give one")
        if draws and motion is not None:
            raise ParameterError("--draws walks a planned gait on the model's draws; "
                                 "with --motion leave it out")
        if draws and beacon is not None:
            raise ParameterError("--draws walks the gait open loop; with --beacon leave "
                                 "it out")
        if motion is not None:
            result = _walk_motion(motion, preset, gait, duration, seed,
                                  {"--planner": planner, "--speed": speed, "--forward": forward,
                                   "--left": left, "--turn": turn, "--beacon": beacon})
        else:
            g = resolve_gait(preset, gait, forward if forward is not None else speed, planner,
                             left=left, turn=turn)
            from zmpgait.gait.steer import Beacon

            steer = None if beacon is None else Beacon(distance_m=beacon)
            result = run_walk(g, planner, TrialConfig(duration=duration, seed=seed),
                              beacon=steer)
        over = None
        if draws:
            from zmpgait.experiments.walk import walk_over_draws

            over = walk_over_draws(result.gait, result.planner,
                                   TrialConfig(duration=duration, seed=seed))
        if out is not None:
            write_walk(result, out, force=force)
        if video is not None:
            write_walk_video(result, video, progress=True)
    summary = result.summary()
    if over is not None:
        summary["over_draws"] = over
    if json_out:
        from zmpgait.io.provenance import provenance

        typer.echo(strict_json({**summary, "provenance": provenance()}))
        return
    typer.echo(format_metrics(summary, lateral=left is not None, turning=turn is not None))
    if over is not None:
        typer.echo(format_draws(over))
    if out is not None:
        typer.echo(f"wrote {out}/metrics.json, gait.toml, trace.npz, walk.png")
    if video is not None:
        typer.echo(f"wrote {video}")


def _walk_motion(motion: Path, preset: str | None, gait: Path | None, duration: float,
                 seed: int, refused: dict[str, object]):
    """``walk --motion``: the file played, its gait from the file or the options."""
    from zmpgait.experiments.walk import resolve_gait, run_motion
    from zmpgait.gait.motion_file import embedded_gait, read_motion

    given = [k for k, v in refused.items() if v is not None]
    if given:
        verb = "changes" if len(given) == 1 else "change"
        raise ParameterError(f"--motion plays the file's own targets; {', '.join(given)} "
                             f"{verb} a planned gait and cannot apply: leave them out")
    m = read_motion(motion)
    g = (resolve_gait(preset, gait) if preset is not None or gait is not None
         else embedded_gait(m))
    if g is None:
        raise ParameterError(f"--motion {motion}: the file carries no gait (zmpgait export "
                             "writes one in its header); give --gait FILE or --preset NAME "
                             "for its period and planned speed")
    return run_motion(m, g, duration, seed)


def format_draws(over: dict) -> str:
    """One line of ``walk --draws``: the speed's median and 5-95 % range."""
    sp, ra = over["speed_mm_s"], over["speed_over_planned"]
    if sp["median"] is None:
        return f"{'over the model draws':26s} every one of {over['draws']} draws fell"
    return (f"{'over the model draws':26s} {sp['median']:.1f} mm/s [{sp['p5']:.1f}, "
            f"{sp['p95']:.1f}] (5-95 %), path speed / planned {ra['median']:.2f} "
            f"[{ra['p5']:.2f}, {ra['p95']:.2f}]; {over['draws']} draws, "
            f"{over['falls']} fell")


def _num(value: float | None, fmt: str) -> str:
    """``fmt`` of a measured value, or "n/a" where it was not measured."""
    return "n/a" if value is None or value != value else fmt.format(value)


def _percent(share: float | None) -> float | None:
    """A share in per cent, or None where it was not measured."""
    return None if share is None else 100 * share


def _unsigned_zero(v: float | None, places: int = 2) -> float | None:
    """``v``, or +0.0 where it rounds to zero at ``places`` decimals (no "-0.00")."""
    return v if v is None or round(v, places) != 0 else 0.0


def _contribution(v: float | None) -> str:
    """A fitness term's contribution with its sign (none for a zero), or "n/a"."""
    v = _unsigned_zero(v)
    return _num(v, "{:9.2f}" if v == 0 else "{:+9.2f}")


def format_metrics(s: dict, lateral: bool = False, turning: bool = False) -> str:
    """Readable table of a walk summary; the sideways speed and the turn rate,
    planned and measured, where the gait has them or ``lateral`` / ``turning``
    (commanded)."""
    rows = [
        ("gait", f"{s['gait']} ({s['planner']})"),
        ("planned speed", f"{s['planned_speed_mm_s']:.1f} mm/s"),
        ("speed v", _num(s["speed_mm_s"], "{:.1f} mm/s")),
    ]
    if lateral or s.get("planned_lateral_speed_mm_s"):
        rows += [("planned left speed", f"{s['planned_lateral_speed_mm_s']:.1f} mm/s"),
                 ("left speed", _num(s["lateral_speed_mm_s"],
                                     "{:.1f} mm/s (in the heading frame)"))]
    if turning or s.get("planned_turn_rate_deg_s"):
        rows += [("planned turn rate", f"{s['planned_turn_rate_deg_s']:.1f} deg/s"),
                 ("turn rate", _num(s["turn_rate_deg_s"], "{:.1f} deg/s (counter-clockwise)"))]
    rows += [
        ("direction deviation δ", _num(s["direction_deviation_deg"], "{:.2f} deg")),
        ("accelerometer change σ", _num(s["accel_change"], "{:.2f} m/s² per reading")),
        ("camera frame loss μ", _num(s["frame_loss"], "{:.3f}")),
        ("CoM sway vs ZMP plan", "n/a" if s.get("sway_gain") is None else
         f"{s['sway_lag_ms']:.1f} ms late, {s['sway_gain']:.2f} of its size"),
        ("CoP vs planned ZMP", "n/a" if s.get("cop_gain") is None else
         f"{s['cop_lag_ms']:.1f} ms late, {s['cop_gain']:.2f} of its size"),
        ("fell", "yes, at {:.2f} s".format(s["fall_time_s"]) if s["fell"] else "no"),
        ("path speed", _num(s["path_speed_mm_s"], "{:.1f} mm/s (whatever the heading)")),
        ("forearm on the ground", _num(s["forearm_contact_fraction"] and
                                       100 * s["forearm_contact_fraction"],
                                       "{:.0f} % of fore-stance frames")),
        ("peak joint speed", ", ".join(f"{k.upper()} {_num(v, '{:.1f}')}" for k, v in
                                       s["peak_joint_speed_rad_s"].items()) + " rad/s"),
        ("path speed / planned", _num(s.get("speed_over_planned"), "{:.2f}")),
        ("skid (loaded contacts)", _num(s.get("skid_mm_s"), "{:+.1f} mm/s forward")),
        ("no leg on the ground", _num(_percent(s.get("airborne_fraction")),
                                      "{:.1f} % of the time")),
        ("peak paw force", "n/a" if s.get("peak_paw_force_bw", {}).get("max") is None else
         "{p99:.1f} (99th percentile), {max:.1f} (max) body weights".format(
             **s["peak_paw_force_bw"])),
        ("servo at full duty", _num(_percent(s.get("torque_limited_fraction")),
                                    "{:.0f} % of the time (any leg motor)")),
    ]
    if s.get("ik_limits") == "clip":
        rows.append(("clipped into joint limits", f"{100 * s['ik_clipped_fraction']:.0f} % of "
                     "leg targets"))
    if s.get("kinematics", "exact") != "exact":
        rows.append(("joint commands", f"{s['kinematics']}'s, which keeps "
                     f"{100 * s['engine_trim']:.1f} % of the command"))
    lines = [f"{k:26s} {v}" for k, v in rows]
    lines.append("fitness terms:")
    terms = s["fitness_terms"]
    unit_w = max((len(t["unit"]) for t in terms.values()), default=0)
    for name, t in terms.items():
        lines.append(f"  {name:24s} {_num(_unsigned_zero(t['value']), '{:10.2f}'):>10s} "
                     f"{t['unit']:{unit_w}s} x {t['weight']:<6g} -> "
                     f"{_contribution(t['contribution']):>9s}")
    total = f"{s['fitness']:.2f}" if s["valid"] else f"invalid ({s['reason']})"
    lines.append(f"{'fitness':26s} {total}")
    return "\n".join(lines)


@app.command()
def plan(
    plot: Annotated[Path, typer.Option(help="PNG file for the figure")],
    preset: Annotated[str | None, typer.Option(help="gait preset (default: zmp-trot)")] = None,
    gait: Annotated[Path | None, typer.Option(help="gait TOML file", dir_okay=False)] = None,
    duration: Annotated[float, typer.Option(
        parser=FLOAT, help="trial for the measured CoP [s]")] = 5.0,
    json_out: JsonOut = False,
) -> None:
    """Draw the ZMP plan of one gait cycle, with the measured CoP of a trial."""
    from zmpgait.experiments.figures import plot_plan
    from zmpgait.experiments.walk import resolve_gait
    from zmpgait.gait.kinematic import InfeasibleGait
    from zmpgait.gait.zmp import ZmpTrot
    from zmpgait.sim.trial import Simulator, TrialConfig, TrialFailure

    with user_errors():
        if plot.suffix.lower() != ".png":
            raise ParameterError(f"--plot must name a .png file, got {str(plot)!r}")
        g = resolve_gait(preset, gait, planner="zmp")
        with Simulator(nthread=0) as sim:
            planner = ZmpTrot(g, sim.robot)
            trace = sim.run_one(planner, TrialConfig(duration=duration))
        if isinstance(trace, TrialFailure):
            raise InfeasibleGait(trace.reason)
        for note in planner.plan.notes:
            typer.echo(f"note: {note}", err=True)
        plot_plan(planner, trace, plot, title=f"{g.name}:")
    if json_out:
        p = planner.plan
        typer.echo(strict_json({
            "gait": g.name, "plot": str(plot), "notes": list(p.notes),
            "com_height_m": p.com_height, "period_s": p.period, "speed_m_s": p.speed,
            "dt_s": p.dt, "mid_stance_s": list(p.mid),
            "zmp_cycle_m": p.zmp.tolist(), "cog_states": p.states.tolist()}))
        return
    typer.echo(f"wrote {plot}")
