"""Command line: ``zmpgait walk | plan | evolve | plot | experiment | report |
calibrate | bench | model``.

Each command parses its options, calls the library function that does the
work, and turns a user mistake into a one-line error (exit code 2).
"""

from __future__ import annotations

import contextlib
import math
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated, Any

import typer

from zmpgait.errors import ParameterError, ZmpgaitError
from zmpgait.jsonio import dumps as strict_json

app = typer.Typer(
    add_completion=False, pretty_exceptions_enable=False, no_args_is_help=True,
    rich_markup_mode=None,  # units like [mm/s] are text, not markup
    help="Evolve and measure ZMP-planned trot gaits of a simulated AIBO ERS-7.",
)


def _version(value: bool) -> None:
    if value:
        from zmpgait import __version__
        from zmpgait.provenance import git_commit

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
    and exit 2; any other exception is a bug and keeps its traceback."""
    try:
        yield
    except (ZmpgaitError, OSError) as exc:
        typer.echo(f"zmpgait: error: {exc}", err=True)
        raise typer.Exit(2) from None


@app.command()
def walk(
    preset: Annotated[str | None, typer.Option(
        help="gait preset (see --list-presets; default: the planner's)")] = None,
    gait: Annotated[Path | None, typer.Option(help="gait TOML file", dir_okay=False)] = None,
    planner: Annotated[str | None, typer.Option(
        help="gait planner: kinematic or zmp (default: the gait's own)")] = None,
    speed: Annotated[float | None, typer.Option(
        help="speed command [mm/s]; sets the step length")] = None,
    forward: Annotated[float | None, typer.Option(
        help="forward speed command [mm/s]: the same as --speed")] = None,
    left: Annotated[float | None, typer.Option(
        help="sideways speed command [mm/s], to the left (negative: right); sets the "
             "side step")] = None,
    turn: Annotated[float | None, typer.Option(
        help="turn rate command [deg/s], counter-clockwise (negative: clockwise); sets "
             "the turn step")] = None,
    duration: Annotated[float, typer.Option(help="walking time after the ramp [s]")] = 10.0,
    seed: Annotated[int, typer.Option(min=0, max=2**32 - 1,
                                      help="seed of the overhead-camera noise")] = 0,
    json_out: Annotated[bool, typer.Option("--json", help="print one JSON object")] = False,
    video: Annotated[Path | None, typer.Option(help="render the trial to FILE.mp4")] = None,
    out: Annotated[Path | None, typer.Option(
        help="write metrics.json, gait.toml, trace.npz, walk.png here")] = None,
    list_presets: Annotated[bool, typer.Option(
        "--list-presets", help="print the preset names, one a line, and exit")] = False,
    beacon: Annotated[float | None, typer.Option(
        help="steer at a beacon this far straight ahead [m], the turn command corrected "
             "every gait cycle, as the real robots' speeds were timed")] = None,
) -> None:
    """Walk a gait on the default carpet and print its metrics."""
    from zmpgait.sim.trial import TrialConfig
    from zmpgait.walking import resolve_gait, run_walk, write_video, write_walk

    if list_presets:
        from zmpgait.gait.presets import preset_names

        typer.echo("\n".join(preset_names()))
        return
    with user_errors():
        if video is not None:  # before the work: a bad path is said at once
            from zmpgait.render.video import check_video_path

            check_video_path(video)
        if forward is not None and speed is not None and forward != speed:
            raise ParameterError(f"--forward {forward:g} and --speed {speed:g} differ; they "
                                 "are the same command (forward speed [mm/s]): give one")
        g = resolve_gait(preset, gait, forward if forward is not None else speed, planner,
                         left=left, turn=turn)
        from zmpgait.gait.steer import Beacon

        steer = None if beacon is None else Beacon(distance_m=beacon)
        result = run_walk(g, planner, TrialConfig(duration=duration, seed=seed), beacon=steer)
        if out is not None:
            write_walk(result, out)
        if video is not None:
            write_video(result, video, progress=True)
    summary = result.summary()
    if json_out:
        from zmpgait.provenance import provenance

        typer.echo(strict_json({**summary, "provenance": provenance()}))
        return
    typer.echo(format_metrics(summary, lateral=left is not None, turning=turn is not None))
    if out is not None:
        typer.echo(f"wrote {out}/metrics.json, gait.toml, trace.npz, walk.png")
    if video is not None:
        typer.echo(f"wrote {video}")


def _num(value: float | None, fmt: str) -> str:
    """``fmt`` of a measured value, or "n/a" where it was not measured."""
    return "n/a" if value is None or value != value else fmt.format(value)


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
    ]
    if s.get("ik_limits") == "clip":
        rows.append(("clipped into joint limits", f"{100 * s['ik_clipped_fraction']:.0f} % of "
                     "leg targets"))
    lines = [f"{k:26s} {v}" for k, v in rows]
    lines.append("fitness terms:")
    for name, t in s["fitness_terms"].items():
        lines.append(f"  {name:24s} {_num(t['value'], '{:10.2f}'):>10s} {t['unit']:6s} x "
                     f"{t['weight']:<6g} -> {_num(t['contribution'], '{:+9.2f}'):>9s}")
    total = f"{s['fitness']:.2f}" if s["valid"] else f"invalid ({s['reason']})"
    lines.append(f"{'fitness':26s} {total}")
    return "\n".join(lines)


@app.command()
def plan(
    plot: Annotated[Path, typer.Option(help="PNG file for the figure")],
    preset: Annotated[str | None, typer.Option(help="gait preset (default: zmp-trot)")] = None,
    gait: Annotated[Path | None, typer.Option(help="gait TOML file", dir_okay=False)] = None,
    duration: Annotated[float, typer.Option(help="trial for the measured CoP [s]")] = 5.0,
    json_out: JsonOut = False,
) -> None:
    """Draw the ZMP plan of one gait cycle, with the measured CoP of a trial."""
    from zmpgait.gait.kinematic import InfeasibleGait
    from zmpgait.gait.zmp import ZmpTrot
    from zmpgait.plots import plot_plan
    from zmpgait.sim.trial import Simulator, TrialConfig, TrialFailure
    from zmpgait.walking import resolve_gait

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


EVOLVE_VIDEO = (480, 360)
"""Frame size [px] of evolve's video of the best gait: a preview that renders in
a tenth of the evolution's time (``zmpgait walk --video`` renders 640x480)."""


@app.command()
def evolve(
    genome: Annotated[str | None, typer.Option(
        help="zmp (all genes) or kinematic  [default: zmp, or --config\'s]")] = None,
    population: Annotated[int | None, typer.Option(
        help="population size M  [default: 24, or --config\'s]")] = None,
    generations: Annotated[int | None, typer.Option(
        help="generation limit  [default: 25, or --config\'s]")] = None,
    seed: Annotated[int | None, typer.Option(
        help="seed of the GA and the trials  [default: 0, or --config\'s]")] = None,
    evaluator: Annotated[str | None, typer.Option(
        help="process, threaded, serial, ray or warp  [default: process, or --config\'s]"
    )] = None,
    address: Annotated[str | None, typer.Option(
        help="with --evaluator ray: the Ray cluster, HEAD:6379  [default: a local Ray]"
    )] = None,
    config: Annotated[Path | None, typer.Option(
        help="evolution config TOML  [default: the built-in config]", dir_okay=False)] = None,
    out: Annotated[Path, typer.Option(help="run folder")] = Path("runs/evolve"),
    resume: Annotated[Path | None, typer.Option(help="continue the run in this folder")] = None,
    force: Annotated[bool, typer.Option(help="start over in an existing run folder")] = False,
    video: Annotated[Path | None, typer.Option(help="render the best gait to FILE.mp4")] = None,
    progress: Annotated[bool, typer.Option(help="show the live progress bar")] = True,
    json_out: JsonOut = False,
) -> None:
    """Evolve a gait with the paper's elitist GA; write the run folder."""
    import time

    from zmpgait.evolution.config import EvolveConfig, load_config
    from zmpgait.evolution.run import Evolution

    t_command = time.perf_counter()
    video_s = 0.0

    with user_errors():
        run_dir = (resume or out).resolve()
        if video is not None:  # before the work: a bad path is said at once
            from zmpgait.render.video import check_video_path

            if run_dir in video.resolve().parents:  # inside the run folder, made below
                if video.suffix.lower() != ".mp4":
                    check_video_path(video)
            else:
                check_video_path(video)
        if resume is not None:
            if any(v is not None for v in (genome, population, generations, seed, config)):
                raise ParameterError("--resume continues a run with its own config; "
                                     "give no --genome/--population/--generations/--seed/"
                                     "--config with it (--evaluator and --address may "
                                     "change: the results do not depend on them)")
            evo = Evolution.resume(resume, evaluator=evaluator, address=address)
        else:
            cfg = load_config(config) if config is not None else EvolveConfig()
            cfg = cfg.with_overrides(genome=genome, population=population,
                                     generations=generations, seed=seed, evaluator=evaluator,
                                     address=address)
            evo = Evolution(cfg, out, force=force)
        if video is not None:
            check_video_path(video)  # its folder exists now
        bar = _ProgressBar(evo.planned_generations, evo.ga.generation, enabled=progress)
        jobs: list = []

        def start_video(best) -> None:  # renders while the summary and figure are made
            from zmpgait.render.video import start_video as start
            from zmpgait.walking import run_walk
            from zmpgait.world import scene_xml

            bar.close()
            t0 = time.perf_counter()
            r = run_walk(best)
            jobs.append((start(scene_xml(), r.trace.t, r.trace.qpos, video, progress=progress,
                               width=EVOLVE_VIDEO[0], height=EVOLVE_VIDEO[1]),
                         time.perf_counter() - t0))

        try:
            summary = evo.run(progress=bar.update,
                              on_best=start_video if video is not None else None)
        except KeyboardInterrupt:
            bar.close()
            typer.echo(f"\ninterrupted after generation {evo.ga.generation}: {evo.out} keeps "
                       f"every completed generation; continue with: zmpgait evolve --resume "
                       f"{evo.out}", err=True)
            raise typer.Exit(130) from None
        bar.close()
        for job, started_s in jobs:  # the video's time: its trial, then what is left to wait
            t_wait = time.perf_counter()
            job.wait()
            video_s = started_s + time.perf_counter() - t_wait
    if json_out:
        import json

        s = json.loads((evo.out / "summary.json").read_text())
        s["phase_s"] = {**s.get("phase_s", {}), "video": video_s}
        s["command_s"] = time.perf_counter() - t_command
        typer.echo(strict_json(s))
        return
    typer.echo(format_summary(summary, evo.out))


class _ProgressBar:
    """tqdm bar over generations: best, median, mean, trials/s; tqdm gives time left."""

    def __init__(self, total: int, initial: int, enabled: bool) -> None:
        from tqdm import tqdm

        self.bar = tqdm(total=total, initial=initial, disable=not enabled, unit="gen",
                        desc="evolving", dynamic_ncols=True)

    def update(self, p) -> None:
        self.bar.n = p.generation
        self.bar.set_postfix(best=f"{p.best:.1f}", median=f"{p.median:.1f}",
                             mean=f"{p.mean:.1f}", trials_s=f"{p.trials_per_s:.1f}")
        self.bar.refresh()

    def close(self) -> None:
        self.bar.close()


def format_summary(s: dict, out: Path) -> str:
    """Readable end-of-run report."""
    def num(v, fmt=".1f"):
        return "n/a" if v is None else format(v, fmt)

    lines = [
        f"{'genome':26s} {s['genome']} (seed gait {s['seed_gait']})",
        f"{'generations, trials':26s} {s['generations']}, {s['trials']} "
        f"({s['trials_per_s']:.1f} trials/s, {s['wall_s']:.1f} s)",
        f"{'seed gait':26s} fitness {num(s['seed_fitness'])}, "
        f"{num(s['seed_speed_mm_s'])} mm/s",
        f"{'best gait':26s} fitness {num(s['best_fitness'])}, "
        f"{num(s['best_speed_mm_s'])} mm/s",
    ]
    m = s.get("best_metrics") or {}
    if m:
        lines.append(f"{'best: δ, σ, μ':26s} {num(m.get('direction_deviation_deg'), '.2f')} deg, "
                     f"{num(m.get('accel_change'))} m/s² per reading, "
                     f"{num(m.get('frame_loss'), '.3f')}")
    c = s.get("check")
    if c:
        verdict = "stable" if c["stable"] else f"not stable: {c['reason']}"
        lines.append(f"{'check (perturbed trials)':26s} {c['trials']} trials, {c['falls']} falls, "
                     f"{num(c['speed_mm_s_mean'])} mm/s, δ "
                     f"{num(c['direction_deviation_deg_mean'], '.1f')} deg, in the lane "
                     f"{num(100 * c['in_lane_fraction'], '.0f')} %: {verdict}")
    lines.append(f"wrote {out}/best_gait.toml, summary.json, learning_curve.png, "
                 "individuals.jsonl, generations.jsonl")
    return "\n".join(lines)


experiment_app = typer.Typer(no_args_is_help=True, rich_markup_mode=None,
                             help="The paper's experiments, one run folder each.")
app.add_typer(experiment_app, name="experiment")


def _experiment_gaits(gaits_from: Path | None) -> dict:
    """The ZMP and kinematic gaits of an experiment: a learning folder's best, or presets."""
    from zmpgait.gait.io import load_gait
    from zmpgait.gait.presets import preset as get_preset

    if gaits_from is None:
        return {"zmp": get_preset("zmp-trot"), "kinematic": get_preset("trot")}
    return {g: load_gait(gaits_from / f"best_{g}.toml") for g in ("zmp", "kinematic")}


@experiment_app.command("learning")
def experiment_learning(
    out: Annotated[Path, typer.Option(help="experiment folder")] = Path("runs/learning"),
    seeds: Annotated[int, typer.Option(min=1, help="seeds 0..N-1 per genome")] = 5,
    population: Annotated[int, typer.Option(help="population size M")] = 24,
    generations: Annotated[int, typer.Option(help="generation limit")] = 25,
    force: Annotated[bool, typer.Option(help="start every run over")] = False,
    evaluator: EvaluatorOpt = None,
    address: AddressOpt = None,
    json_out: JsonOut = False,
) -> None:
    """Fig. 4: ZMP and kinematic genomes, same GA and budget, several seeds."""
    from zmpgait.experiments.learning import LearningConfig, run_learning

    with user_errors():
        d = run_learning(LearningConfig(seeds=tuple(range(seeds)), population=population,
                                        generations=generations,
                                        evolve=_execution(evaluator, address)), out,
                         force=force)
    if json_out:
        _echo_json_file(out / "learning.json")
        return
    for genome, g in d["genomes"].items():
        typer.echo(f"{genome:10s} best fitness over {seeds} seeds: median "
                   f"{g['best_fitness_median']:.1f} (range {g['best_fitness_min']:.1f} to "
                   f"{g['best_fitness_max']:.1f}); best gait -> {out}/best_{genome}.toml")
    typer.echo(f"wrote {out}/learning.json and learning_curves.png")


@experiment_app.command("optimizers")
def experiment_optimizers(
    out: Annotated[Path, typer.Option(help="experiment folder")] = Path("runs/optimizers"),
    budget: Annotated[int, typer.Option(help="trials per run, every optimiser")] = 420,
    seeds: Annotated[int, typer.Option(min=1, help="seeds 0..N-1 per optimiser")] = 3,
    population: Annotated[int, typer.Option(
        help="the GA's population M (its generations follow from --budget)")] = 24,
    optimizers: Annotated[str | None, typer.Option(
        "--optimizers", help="comma list of ga, cmaes, policy-gradient  [default: all]")]
    = None,
    genomes: Annotated[str | None, typer.Option(
        "--genomes", help="comma list of zmp, kinematic: one comparison each, in "
                          "OUT/GENOME  [default: the config's genome, in OUT]")] = None,
    config: Annotated[Path | None, typer.Option(
        help="evolution config TOML for everything else (trial, weights, [optimizer] "
             "settings)  [default: the built-in config]", dir_okay=False)] = None,
    force: Annotated[bool, typer.Option(help="start every run over")] = False,
    evaluator: EvaluatorOpt = None,
    address: AddressOpt = None,
    json_out: JsonOut = False,
) -> None:
    """The GA, CMA-ES and policy gradient on equal trial budgets, several seeds."""
    from zmpgait.evolution.config import EvolveConfig, load_config
    from zmpgait.evolution.optimizers import OPTIMIZERS
    from zmpgait.experiments.optimizers import OptimizersConfig, run_optimizers

    with user_errors():
        base = _execution(evaluator, address,
                          load_config(config) if config is not None else EvolveConfig())
        kinds = tuple(_csv([optimizers], "--optimizers")) if optimizers else OPTIMIZERS
        run_optimizers(OptimizersConfig(budget=budget, seeds=tuple(range(seeds)),
                                        population=population, optimizers=kinds,
                                        evolve=base,
                                        genomes=tuple(_csv([genomes], "--genomes"))
                                        if genomes else ()), out, force=force)
    if json_out:
        _echo_json_file(out / "optimizers.json")
        return
    typer.echo((out / "optimizers.md").read_text())
    typer.echo(f"wrote {out}/optimizers.json, optimizers.md, optimizers.png")


@experiment_app.command("weights")
def experiment_weights(
    out: Annotated[Path, typer.Option(help="experiment folder")] = Path("runs/weights"),
    weightings: Annotated[list[str] | None, typer.Option(
        "--weighting", help="robot (the default), per-second, per-second-0.3, per-second-0.1 or "
             "normalised; repeat the "
                            "option for several (default: all four)")] = None,
    seeds: Annotated[int, typer.Option(min=2, help="seeds 0..N-1 per genome")] = 5,
    population: Annotated[int, typer.Option(help="population size M")] = 24,
    generations: Annotated[int, typer.Option(help="generation limit")] = 25,
    force: Annotated[bool, typer.Option(help="start every run over")] = False,
    learning: Annotated[Path | None, typer.Option(
        help="a learning experiment folder of the same scale: the weighting equal to its "
             "weights (robot, the default) takes its runs")] = None,
    evaluator: EvaluatorOpt = None,
    address: AddressOpt = None,
    json_out: JsonOut = False,
) -> None:
    """Fig. 4 under several fitness weightings: which genome wins, with intervals."""
    from zmpgait.experiments.weights import (
        WeightStudyConfig,
        format_weights,
        run_weights,
    )

    with user_errors():
        cfg = WeightStudyConfig(weightings=tuple(weightings or WeightStudyConfig().weightings),
                                seeds=tuple(range(seeds)), population=population,
                                generations=generations,
                                evolve=_execution(evaluator, address))
        if learning is not None and not (learning / "learning.json").exists():
            raise ParameterError(f"--learning {learning}: no learning.json there; run "
                                 "zmpgait experiment learning --out it first")
        d = run_weights(cfg, out, force=force, learning=learning)
    if json_out:
        _echo_json_file(out / "weights.json")
        return
    typer.echo(format_weights(d))
    typer.echo(f"wrote {out}/weights.json, weights.md, weights.png")


@experiment_app.command("start")
def experiment_start(
    out: Annotated[Path, typer.Option(help="experiment folder")] = Path("runs/start"),
    gaits_from: Annotated[Path | None, typer.Option(
        "--from", help="a learning experiment folder (its best gaits); default: presets")]
    = None,
    trials: Annotated[int, typer.Option(min=1, help="seeded trials per variant")] = 20,
    json_out: JsonOut = False,
) -> None:
    """The start transient: heading change while the gait ramps in, both planners."""
    from zmpgait.experiments.start import StartConfig, run_start

    with user_errors():
        gaits = _experiment_gaits(gaits_from)
        run_start(gaits, StartConfig(trials=trials), out)
    if json_out:
        _echo_json_file(out / "start.json")
        return
    typer.echo((out / "start.md").read_text())
    typer.echo(f"wrote {out}/start.json, start.md, start.png")


@experiment_app.command("psd")
def experiment_psd(
    out: Annotated[Path, typer.Option(help="experiment folder")] = Path("runs/psd"),
    speed: Annotated[float, typer.Option(help="target measured speed [mm/s]")] = 310.0,
    gaits_from: Annotated[Path | None, typer.Option(
        "--from", help="a learning experiment folder (its best_zmp.toml and "
        "best_kinematic.toml); default: the zmp-trot and trot presets")] = None,
    trials: Annotated[int, typer.Option(min=1, help="repeated trials per gait")] = 10,
    duration: Annotated[float, typer.Option(help="walking time per trial [s]")] = 10.0,
    periods: Annotated[list[str] | None, typer.Option(
        help="also compare both gaits at each of these common periods [s], "
             "comma-separated: --periods 0.28,0.32,0.36,0.40,0.45")] = None,
    json_out: JsonOut = False,
) -> None:
    """Fig. 5: accelerometer spectra of both gaits at one measured speed."""
    from zmpgait.experiments.psd import PsdConfig, run_psd

    with user_errors():
        cfg = PsdConfig(speed=speed, trials=trials, duration=duration,
                        periods=tuple(_numbers(periods, "--periods", "s")))
        gaits = _experiment_gaits(gaits_from)
        r = run_psd(gaits, cfg, out)
    if json_out:
        _echo_json_file(out / "psd.json")
        return
    for name, g in r["gaits"].items():
        typer.echo(f"{name:10s} at {g['matched_speed_mm_s']:.1f} mm/s "
                   f"(command search: {len(g['search'])} trials); band power "
                   f"{r['config']['band'][0]:g}-{r['config']['band'][1]:g} Hz, magnitude: "
                   f"{g['band_mean'][3]:.3f} ± {g['band_std'][3]:.3f} (m/s²)²; total "
                   f"{g['total_mean'][3]:.3f} ± {g['total_std'][3]:.3f}")
    if "ratio" in r:
        typer.echo(f"band-power ratio {r['ratio']['of']} (x, y, z, magnitude): "
                   + ", ".join(f"{v:.2f}" for v in r["ratio"]["band_of_means"]))
    typer.echo((out / "psd.md").read_text())
    typer.echo(f"wrote {out}/psd.json, psd.md, psd.npz, psd.png"
               + (", psd_periods.png" if r.get("periods") else ""))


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


@experiment_app.command("terrain")
def experiment_terrain(
    out: Annotated[Path, typer.Option(help="experiment folder")] = Path("runs/terrain"),
    speeds: Annotated[list[str] | None, typer.Option(
        help="speeds [mm/s], comma-separated: --speeds 200,300,400")] = None,
    trials: Annotated[int, typer.Option(min=1, help="trials per gait, speed and stick kind")] = 30,
    gaits_from: Annotated[Path | None, typer.Option(
        "--from", help="a learning experiment folder (its best gaits); default: presets")]
    = None,
    diameter_trials: Annotated[int, typer.Option(min=0, help="trials per diameter (0: skip)")]
    = 10,
    sticks: Annotated[list[str] | None, typer.Option(
        help="stick kinds of Table 1, comma-separated: --sticks loose,fixed (default: both; "
        "loose are the main rows, fixed a sensitivity row)")]
    = None,
    sweep_sticks: Annotated[str, typer.Option(
        help="stick kind of the sparse-to-dense table and the diameter sweep")] = "fixed",
    matched_clearance: Annotated[bool, typer.Option(
        "--matched-clearance", help="also cross the loose sticks at matched forearm "
        "clearance: raise the front lift of the gait whose swinging forearm passes lower "
        "until both mean swing forearm clearances on flat carpet match")] = False,
    json_out: JsonOut = False,
) -> None:
    """Table 1: crossing stick fields, full and partial successes with Wilson intervals.

    Each trial has a flat-ground control (same gait, seed and start); the
    tables judge every trial by the absolute lane, the lane around the
    control's path and the heading change, on loose sticks (the main rows)
    and on fixed ones (sensitivity), with each gait's swing clearance.
    """
    from zmpgait.experiments.terrain import TerrainConfig, run_terrain
    from zmpgait.terrain import STICK_KINDS

    with user_errors():
        allowed = ", ".join(STICK_KINDS)
        chosen = tuple(_numbers(speeds, "--speeds", "mm/s")) or (200.0, 300.0, 400.0)
        kinds = tuple(_csv(sticks, "--sticks")) or TerrainConfig().sticks
        for opt, kind in [*(("--sticks", k) for k in kinds), ("--sweep-sticks", sweep_sticks)]:
            if kind not in STICK_KINDS:
                raise ParameterError(f"{opt}: {kind!r} is not a stick kind; allowed: {allowed}")
        if len(set(kinds)) != len(kinds):
            raise ParameterError(f"--sticks names a kind twice: {' '.join(kinds)}")
        gaits = _experiment_gaits(gaits_from)
        cfg = TerrainConfig(speeds=chosen, trials=trials, diameter_trials=diameter_trials,
                            diameters=TerrainConfig().diameters if diameter_trials else (),
                            sticks=kinds, sweep_sticks=sweep_sticks,
                            matched_clearance=matched_clearance)
        run_terrain(gaits, cfg, out)
    if json_out:
        _echo_json_file(out / "terrain.json")
        return
    typer.echo((out / "terrain.md").read_text())
    typer.echo(f"wrote {out}/terrain.json, terrain.md"
               + (", terrain_diameter.png" if diameter_trials else ""))


@experiment_app.command("topspeed")
def experiment_topspeed(
    out: Annotated[Path, typer.Option(help="experiment folder")] = Path("runs/topspeed"),
    gaits_from: Annotated[Path | None, typer.Option(
        "--from", help="a learning experiment folder: start from its best ZMP gait, take "
        "its best kinematic gait as the reference (sigma-mu-310); default: the presets")] = None,
    population: Annotated[int, typer.Option(help="population size M")] = 24,
    generations: Annotated[int, typer.Option(help="generation limit")] = 25,
    repeats: Annotated[int, typer.Option(min=1, help="seeded trials per individual")] = 3,
    check_trials: Annotated[int, typer.Option(
        min=5, help="perturbed trials of the stability check: of the final check, of each "
        "step of the band search and of each preset (at least 5)")] = 10,
    criterion: Annotated[str, typer.Option(
        help="the stability criterion: paper (the paper's, above), paper+fastforward "
        "(and mean σ and μ no worse than the rUNSWift FastForward walk's, "
        "runswift-skelliptical, in this simulator) or sigma-mu-310 (sensitivity variant, "
        "the former criterion: no fall, mean σ and μ no worse than the kinematic trot's at "
        "310 mm/s; no δ or lane rule)")] = "paper",
    presets: Annotated[bool, typer.Option(
        "--presets/--no-presets", help="list every preset as passing or failing the "
        "criterion (about a second each)")] = True,
    presets_only: Annotated[bool, typer.Option(
        "--presets-only", help="only the presets' table, into OUT's topspeed.json (added "
        "to a finished run's, or a file of its own); no evolution, no band")] = False,
    band: Annotated[bool, typer.Option(
        "--band/--no-band", help="measure the top stable speed on the calibrated servo "
        "constants' band edges (about 1-2 min)")] = True,
    calibration: Annotated[Path | None, typer.Option(
        help="take the bands from this calibration.json of `zmpgait calibrate` "
        "(default: the recorded ones, docs/calibration.md)", dir_okay=False)] = None,
    band_limits: Annotated[str, typer.Option(
        help="for a criterion with σ and μ limits, the band's: reference (re-measured on "
        "each robot) or fit (the experiment's own, from the fit robot)")] = "reference",
    band_only: Annotated[bool, typer.Option(
        "--band-only", help="only the band, on OUT's finished run (its topspeed.json: best "
        "gait, trial settings; judged again if --criterion differs); --from, "
        "--population, --generations, --repeats and --check-trials are then not "
        "used")] = False,
    evaluator: EvaluatorOpt = None,
    address: AddressOpt = None,
    json_out: JsonOut = False,
) -> None:
    """The fastest stable gait, against the paper's 455 mm/s.

    Stable as the paper judged it (--criterion paper): over --check-trials (at
    least 5) seeded trials, each from a perturbed start (heading std 1°, joint
    offsets std 0.5°), 10 s each, the gait never falls (and every trial walks),
    its mean direction deviation δ is at most 10°, and in at least 80 % of the
    trials the body stays in the ±0.25 m lane around the start line until it
    reaches x = 2.1 m (the stick field's end: start 0.6 m + 1.5 m); a trial that
    does not get there in its time is out of the lane. The top stable speed is
    the fastest gait that passes. The evolution for speed scores the mean speed
    over --repeats perturbed trials, valid only if none falls and the mean δ is
    at most 10°. Every preset is listed as passing or failing (--presets-only:
    that table alone).
    """
    from zmpgait.experiments.topspeed import (
        TopSpeedConfig,
        run_topspeed,
        run_topspeed_band,
        run_topspeed_presets,
    )

    def say(line: str) -> None:
        typer.echo(line, err=True)

    with user_errors():
        if band_only and presets_only:
            raise ParameterError("--band-only and --presets-only: choose one")
        if band_only:
            if not band:
                raise ParameterError("--band-only and --no-band: nothing to do")
            run_topspeed_band(out, TopSpeedConfig(band_limits=band_limits, criterion=criterion),
                              calibration, progress=say)
        elif presets_only:
            gaits = _experiment_gaits(gaits_from)
            run_topspeed_presets(out, TopSpeedConfig(check_trials=check_trials,
                                                     criterion=criterion),
                                 gaits["kinematic"], progress=say)
        else:
            gaits = _experiment_gaits(gaits_from)
            run_topspeed(gaits["zmp"], gaits["kinematic"],
                         TopSpeedConfig(population=population, generations=generations,
                                        repeats=repeats, check_trials=check_trials,
                                        criterion=criterion, presets=presets,
                                        band=band, band_limits=band_limits,
                                        evaluator=evaluator or "process",
                                        address=address or ""), out,
                         calibration, progress=say)
    if json_out:
        _echo_json_file(out / "topspeed.json")
        return
    typer.echo((out / "topspeed.md").read_text())
    extra = "" if presets_only else ((", topspeed_band.png" if band else "")
                                     + ("" if band_only else ", evolve/"))
    typer.echo(f"wrote {out}/topspeed.json, topspeed.md{extra}")


@experiment_app.command("robust")
def experiment_robust(
    out: Annotated[Path, typer.Option(help="experiment folder")] = Path("runs/robust"),
    budget: Annotated[int, typer.Option(min=1, help="trials of each evolution")] = 600,
    population: Annotated[int, typer.Option(min=2, help="population size M")] = 12,
    trials: Annotated[int, typer.Option(
        min=1, help="randomised trials K per robust individual")] = 4,
    test_trials: Annotated[int, typer.Option(
        min=2, help="unseen randomisations each gait is tested on")] = 40,
    stick_trials: Annotated[int, typer.Option(
        min=0, help="stick-field crossings each gait is tested on (0: none)")] = 20,
    sensitivity_trials: Annotated[int, typer.Option(
        min=0, help="test robots per randomised component alone (0: no sensitivity "
                    "analysis)")] = 20,
    genome: Annotated[str, typer.Option(help="zmp (all genes) or kinematic")] = "zmp",
    aggregate: Annotated[str, typer.Option(
        help="mean or quantile of the K randomised fitnesses")] = "mean",
    quantile: Annotated[float, typer.Option(help="q of --aggregate quantile")] = 0.25,
    seed: Annotated[int, typer.Option(min=0, help="GA seed and trial streams")] = 0,
    seeds: Annotated[int, typer.Option(
        min=1, help="GA seeds SEED..SEED+N-1, one pair each in OUT/seedN, compared across "
                    "seeds")] = 1,
    evaluator: Annotated[str, typer.Option(
        help="the evolutions' backend: process, threaded, serial, ray or warp")] = "process",
    threads: Annotated[int, typer.Option(min=0, help="cores of the evolutions (0: all)")] = 0,
    smoke: Annotated[bool, typer.Option(help="tiny settings (a test, not a result)")] = False,
    json_out: JsonOut = False,
) -> None:
    """Robust fitness: a gait evolved on domain-randomised trials against the plain one,
    tested on unseen randomisations and on sticks (docs/robust.md)."""
    from zmpgait.experiments import robust as rb
    from zmpgait.randomize import RandomizationConfig

    def say(line: str) -> None:
        typer.echo(line, err=True)

    with user_errors():
        if smoke:
            r = rb.robust_smoke(out)
        else:
            rand = RandomizationConfig(trials=trials, aggregate=aggregate, quantile=quantile)
            cfg = rb.RobustConfig(genome=genome, budget=budget, population=population,
                                  rand=rand, test_trials=test_trials,
                                  stick_trials=stick_trials, seed=seed,
                                  sensitivity_trials=sensitivity_trials,
                                  evaluator=evaluator, threads=threads)
            if seeds > 1:
                r = rb.run_robust_seeds(cfg, tuple(range(seed, seed + seeds)), out,
                                        progress=say)
                if json_out:
                    _echo_json_file(out / "robust_seeds.json")
                    return
                typer.echo(rb.format_robust_seeds(r))
                typer.echo(f"wrote {out}/robust_seeds.json, robust_seeds.md and "
                           f"{out}/seed*/robust.json")
                return
            r = rb.run_robust(cfg, out, progress=say)
    if json_out:
        _echo_json_file(out / "robust.json")
        return
    typer.echo(rb.format_robust(r))
    typer.echo(f"wrote {out}/robust.json, robust.md")


@app.command()
def paper(
    out: Annotated[Path, typer.Option(help="folder of every experiment and the report")]
    = Path("runs/paper"),
    scale: Annotated[str, typer.Option(help="paper (make paper, about 25 min on 2 cores) "
                                             "or smoke (a minute or two)")] = "paper",
    step: Annotated[list[str] | None, typer.Option(
        help="run only this step (repeatable): learning, weights, start, psd, terrain, "
             "topspeed, report")] = None,
    videos: Annotated[bool, typer.Option(help="render the best gaits' videos")] = True,
    evaluator: EvaluatorOpt = None,
    address: AddressOpt = None,
) -> None:
    """Every experiment of the paper in order, then the report with the verdicts."""
    from zmpgait.experiments.paper import STEPS, PaperConfig, run_paper

    with user_errors():
        cfg = PaperConfig(scale=scale, steps=tuple(step or STEPS), videos=videos,
                          evaluator=evaluator or "process", address=address or "")
        r = run_paper(cfg, out, log=typer.echo)
    wall = r.get("last_call", r)["wall_s"]
    typer.echo(f"{wall / 60:.1f} min; wrote {out}/paper.json and {out}/report/report.html")


@app.command()
def report(
    run_dirs: Annotated[list[Path], typer.Argument(help="experiment folders")],
    out: Annotated[Path, typer.Option(help="report folder")] = Path("runs/report"),
    videos: Annotated[bool, typer.Option(help="render the best gaits' videos")] = True,
) -> None:
    """One HTML page (and Markdown) with every experiment's figures and tables."""
    from zmpgait.report import build_report

    with user_errors():
        md, page = build_report(run_dirs, out, videos=videos)
    typer.echo(f"wrote {md} and {page}")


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
    from zmpgait.runs import compare as compare_runs
    from zmpgait.runs import find_runs, format_compare, format_runs, read_run

    with user_errors():
        if compare is not None:
            c = compare_runs(read_run(compare[0]), read_run(compare[1]))
            typer.echo(strict_json(c, indent=1) if json_out else format_compare(c))
            return
        found = find_runs(root)
    if json_out:
        typer.echo(strict_json({"root": str(root), "runs": [r.row() for r in found]}, indent=1))
    else:
        typer.echo(format_runs(found, root))


@app.command()
def bench(
    evolve_bench: Annotated[bool, typer.Option(
        "--evolve", help="time a GA population's evaluation instead")] = False,
    json_out: Annotated[bool, typer.Option("--json", help="print one JSON object")] = False,
    repeats: Annotated[int, typer.Option(min=1, help="rounds; medians are reported")] = 9,
    duration: Annotated[float, typer.Option(help="walking time per trial [s]")] = 10.0,
    threads: Annotated[int | None, typer.Option(help="batch threads (default: all cores)")] = None,
    evaluator: Annotated[str | None, typer.Option(
        help="with --evolve: process, threaded, serial, ray or warp (default: evolve's; "
             "ray and warp are measured next to process, warp's agreement with it too)")] = None,
    trials: Annotated[int | None, typer.Option(
        min=1, help="with --evolve: trials per population (warp: worlds per batch)  "
                    "[default: 16 per thread]")] = None,
    main_job: Annotated[bool, typer.Option(
        "--main-job", help="time the phases of the main job (make evolve: evolution, plot, "
        "video) in fresh processes; --repeats runs (use 3)")] = False,
    nodes: Annotated[int | None, typer.Option(
        help="with --evolve --evaluator ray: local Ray clusters of 1..N nodes (threads/N "
             "CPUs each), each beside the process evaluator")] = None,
) -> None:
    """Time a bare mj_step loop, one trial, and a batch of trials, side by side.

    With --evolve: a GA population's evaluation against bare loops on all cores.
    With --main-job: where the time of make evolve goes, and its ratio to the evaluation.
    """
    if main_job:
        from zmpgait.bench_mainjob import format_main_job, run_main_job_bench

        with user_errors():
            if evolve_bench:
                raise ParameterError("--main-job and --evolve are two benchmarks; give one")
            mj = run_main_job_bench(repeats=repeats)
        typer.echo(strict_json(mj.as_dict()) if json_out else format_main_job(mj))
        return
    from zmpgait import bench as b

    if nodes is not None:
        from zmpgait.bench_ray import format_node_scaling, run_node_scaling

        with user_errors():
            if not evolve_bench or evaluator != "ray":
                raise ParameterError(f"--nodes {nodes} is for --evolve --evaluator ray")
            ns = run_node_scaling(nodes=nodes, threads=threads, duration=duration,
                                  repeats=repeats)
        typer.echo(strict_json(ns.as_dict()) if json_out else format_node_scaling(ns))
        return
    with user_errors():
        if evolve_bench:
            r = b.run_evolve_bench(duration=duration, repeats=repeats, threads=threads,
                                   evaluator=evaluator, trials=trials)
            text = b.format_evolve_bench(r)
        else:
            if trials is not None:
                raise ParameterError(f"--trials {trials} is for --evolve")
            r = b.run_bench(duration=duration, repeats=repeats, threads=threads)
            text = b.format_bench(r)
    typer.echo(strict_json(r.as_dict()) if json_out else text)


@app.command()
def calibrate(
    out: Annotated[Path, typer.Option(help="folder for calibration.json, grid.csv, "
                                      "calibration.png")] = Path("runs/calibrate"),
    json_out: Annotated[bool, typer.Option("--json", help="print one JSON object")] = False,
    quick: Annotated[bool, typer.Option(
        help="two grid values per constant, 3 s walks, 4 draws, no plausibility check (a "
             "smoke run, not a calibration)")] = False,
    duration: Annotated[float, typer.Option(help="walking time per trial [s]")] = 10.0,
    check: Annotated[bool, typer.Option(
        "--check/--no-check", help="the plausibility check: the published walks' "
        "families at growing strides, checked for stability")] = True,
    grid: Annotated[Path | None, typer.Option(
        help="an earlier run's grid.csv: identify from it instead of walking the grid "
             "again (same constants, walks and duration)", dir_okay=False)] = None,
) -> None:
    """Identify the servo and casing constants jointly from published real-robot walks.

    Walks the fitted walks of the calibration set, as published, on a full grid
    of the unknown constants; computes their joint posterior (each constant's
    fit, 5-95 % interval, whether the data identify it, their correlations);
    predicts the held-out walks at the posterior's draws and each fitted walk
    from the others (leave-one-out); strides the published walks out to find
    the fastest stable gait the identified robot allows.
    """
    import dataclasses as dc

    from zmpgait.experiments.calibrate import CalibrationConfig, write_calibration
    from zmpgait.experiments.calibrate import calibrate as run_calibration
    from zmpgait.experiments.calibrate_format import format_calibration

    with user_errors():
        if not (0.5 <= duration <= 60):
            raise ParameterError(f"--duration = {duration:g} s; allowed: 0.5 to 60 s")
        cfg = CalibrationConfig(duration=duration)
        if quick:
            cfg = dc.replace(cfg, constants=tuple(
                dc.replace(c, grid=(c.grid[1], c.grid[-2])) if not c.held else c
                for c in cfg.constants), duration=min(duration, 3.0), draws=4, refine=9)
        if quick or not check:
            cfg = dc.replace(cfg, check=None)
        n = math.prod(len(a.values) for a in cfg.axes)
        say = (lambda m: None) if json_out else (lambda m: typer.echo(f"  {m}", err=True))
        typer.echo(f"calibrating on {sum(w.fitted for w in cfg.walks)} fitted and "
                   f"{sum(not w.fitted for w in cfg.walks)} held-out walks, {n} grid "
                   "points ...", err=True)
        cal = run_calibration(cfg, progress=say, grid_file=grid)
        files = write_calibration(cal, out)
    d = cal.as_dict()
    if json_out:
        typer.echo(strict_json(d))
        return
    typer.echo(format_calibration(d))
    typer.echo("wrote " + ", ".join(str(f) for f in files))


@app.command()
def model(
    out: Annotated[Path, typer.Option(help="folder for robot.xml, scene.xml and README.md")]
    = Path("model"),
) -> None:
    """Write the model folder, laid out as in MuJoCo Menagerie.

    robot.xml (the robot alone, with the standing keyframe "home"), scene.xml
    (includes robot.xml, adds the carpet, light and sky) and README.md. View
    it with: python -m mujoco.viewer --mjcf=OUT/scene.xml
    """
    from zmpgait.robot.export import write_model_folder

    with user_errors():
        files = write_model_folder(out)
    typer.echo("wrote " + ", ".join(str(f) for f in files))


@app.command()
def view(
    gait: Annotated[Path | None, typer.Option(help="gait TOML file to walk", dir_okay=False)]
    = None,
    preset: Annotated[str | None, typer.Option(
        help="gait preset to walk (see zmpgait walk --list-presets)")] = None,
    trace: Annotated[Path | None, typer.Option(
        help="replay this trace.npz (from zmpgait walk --out) instead", dir_okay=False)] = None,
    speed: Annotated[float, typer.Option(help="replay speed (1: real time)")] = 1.0,
    loop: Annotated[bool, typer.Option("--loop", help="replay until the window is closed")]
    = False,
    duration: Annotated[float, typer.Option(help="walking time after the ramp [s]")] = 10.0,
) -> None:
    """Replay a walk in MuJoCo's viewer (needs a display).

    With --gait or --preset (default: the default preset) the trial runs first;
    with --trace a saved trace is replayed. The window stays open at the last
    frame until it is closed.
    """
    from zmpgait import view as v

    with user_errors():
        if trace is not None and (gait is not None or preset is not None):
            raise ParameterError("give either --trace or a gait (--gait/--preset), not both")
        if not speed > 0:
            raise ParameterError(f"--speed must be > 0, got {speed}")
        if trace is not None:
            from zmpgait.world import build_model

            t, qpos = v.load_trace(trace)
            v.check_replay(build_model(), t, qpos)
            v.check_display()
        else:
            from zmpgait.sim.trial import TrialConfig
            from zmpgait.walking import resolve_gait, run_walk

            g = resolve_gait(preset, gait)
            v.check_display()  # before the trial, not after it
            result = run_walk(g, trial=TrialConfig(duration=duration))
            t, qpos = result.trace.t, result.trace.qpos
        v.view(t, qpos, speed=speed, loop=loop)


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
    Ctrl-C exits 130 with one line.

    The command-line library's own errors (Click's, vendored by newer Typer)
    are recognised by what they offer (``format_message`` and ``exit_code``),
    not by their module, which differs between Typer versions.
    """
    try:
        rc = app(prog_name="zmpgait", standalone_mode=False)
    except KeyboardInterrupt:
        typer.echo("zmpgait: interrupted", err=True)
        return 130
    except Exception as exc:
        kind = type(exc).__name__
        if kind == "Abort":
            typer.echo("zmpgait: interrupted", err=True)
            return 130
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
        typer.echo(f"zmpgait: error: {message}{hint}", err=True)
        return int(exc.exit_code)
    return rc if isinstance(rc, int) else 0


if __name__ == "__main__":
    sys.exit(main())
