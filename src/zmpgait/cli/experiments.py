"""``zmpgait experiment ...``, ``zmpgait paper`` and ``zmpgait report``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from zmpgait.cli.app import (
    FLOAT,
    AddressOpt,
    EvaluatorOpt,
    JsonOut,
    _csv,
    _echo_json_file,
    _execution,
    _numbers,
    app,
    own_out,
    user_errors,
)
from zmpgait.errors import ParameterError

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
        with own_out(out, "learning", "learning.json"):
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
        with own_out(out, "optimizers", "optimizers.json"):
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
        with own_out(out, "weights", "weights.json"):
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
        with own_out(out, "start", "start.json"):
            run_start(gaits, StartConfig(trials=trials), out)
    if json_out:
        _echo_json_file(out / "start.json")
        return
    typer.echo((out / "start.md").read_text())
    typer.echo(f"wrote {out}/start.json, start.md, start.png")


@experiment_app.command("psd")
def experiment_psd(
    out: Annotated[Path, typer.Option(help="experiment folder")] = Path("runs/psd"),
    speed: Annotated[float, typer.Option(
        parser=FLOAT, help="target measured speed [mm/s]")] = 310.0,
    gaits_from: Annotated[Path | None, typer.Option(
        "--from", help="a learning experiment folder (its best_zmp.toml and "
        "best_kinematic.toml); default: the zmp-trot and trot presets")] = None,
    trials: Annotated[int, typer.Option(min=1, help="repeated trials per gait")] = 10,
    duration: Annotated[float, typer.Option(
        parser=FLOAT, help="walking time per trial [s]")] = 10.0,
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
        with own_out(out, "psd", "psd.json"):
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
    from zmpgait.sim.terrain import STICK_KINDS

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
        with own_out(out, "terrain", "terrain.json"):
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
        with own_out(out, "topspeed", "topspeed.json"):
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
    quantile: Annotated[float, typer.Option(
        parser=FLOAT, help="q of --aggregate quantile")] = 0.25,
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
    from zmpgait.sim.randomize import RandomizationConfig

    def say(line: str) -> None:
        typer.echo(line, err=True)

    with user_errors():
        with own_out(out, "robust", "robust.json", "robust_seeds.json"):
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
    from zmpgait.outputs.paper import STEPS, PaperConfig, run_paper

    with user_errors():
        cfg = PaperConfig(scale=scale, steps=tuple(step or STEPS), videos=videos,
                          evaluator=evaluator or "process", address=address or "")
        with own_out(out, "paper", "paper.json", *(f"{s}/{s}.json" for s in STEPS[:-1])):
            r = run_paper(cfg, out, log=typer.echo)
    wall = r.get("last_call", r)["wall_s"]
    typer.echo(f"{wall / 60:.1f} min; wrote {out}/paper.json and {out}/report/report.html")


@app.command()
def report(
    run_dirs: Annotated[list[Path], typer.Argument(
        help="an evolve run folder, a walk folder (walk --out), a paper folder or "
             "experiment folders")],
    out: Annotated[Path | None, typer.Option(
        help="report folder (default: RUN/report for one folder, else runs/report)")] = None,
    videos: Annotated[bool, typer.Option(help="render the best gaits' videos")] = True,
    force: Annotated[bool, typer.Option(
        help="replace the files of a report folder an older zmpgait wrote (no "
             ".zmpgait-report marker)")] = False,
) -> None:
    """One self-contained HTML page (and Markdown) of a run or of experiments, into a
    new or empty folder or one report wrote before."""
    from zmpgait.outputs.report import build_report

    with user_errors():
        md, page = build_report(run_dirs, out, videos=videos, log=typer.echo, force=force)
    typer.echo(f"wrote {md} and {page}")
