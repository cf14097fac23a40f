"""``zmpgait evolve``: a gait evolution, its progress bar and summary."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from zmpgait.cli.app import (
    JsonOut,
    app,
    user_errors,
)
from zmpgait.errors import ParameterError
from zmpgait.io.jsonio import dumps as strict_json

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
        help="process, threaded, serial, ray, warp or command (the config\'s [robot] program)  "
             "[default: process, or --config\'s]"
    )] = None,
    address: Annotated[str | None, typer.Option(
        help="with --evaluator ray: the Ray cluster, HEAD:6379  [default: a local Ray]"
    )] = None,
    config: Annotated[Path | None, typer.Option(
        help="evolution config TOML  [default: the built-in config]", dir_okay=False)] = None,
    seed_gait: Annotated[Path | None, typer.Option(
        "--seed-gait", help="start from this gait file (a best_gait.toml, zmpgait walk "
        "--out's gait.toml)  [default: the genome's preset, or --config's]",
        dir_okay=False)] = None,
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
            from zmpgait.outputs.render.video import check_video_path

            if run_dir in video.resolve().parents:  # inside the run folder, made below
                if video.suffix.lower() != ".mp4":
                    check_video_path(video)
            else:
                check_video_path(video)
        if resume is not None:
            if any(v is not None for v in (genome, population, generations, seed, config,
                                           seed_gait)):
                raise ParameterError("--resume continues a run with its own config; "
                                     "give no --genome/--population/--generations/--seed/"
                                     "--config/--seed-gait with it (--evaluator and --address may "
                                     "change: the results do not depend on them)")
            evo = Evolution.resume(resume, evaluator=evaluator, address=address)
        else:
            cfg = load_config(config) if config is not None else EvolveConfig()
            cfg = cfg.with_overrides(genome=genome, population=population,
                                     generations=generations, seed=seed, evaluator=evaluator,
                                     address=address)
            if seed_gait is not None:  # its absolute path: --resume finds it from anywhere
                cfg = cfg.replace(**{"run.seed_gait": str(seed_gait.resolve()),
                                     "run.preset": ""})
            evo = Evolution(cfg, out, force=force)
        if video is not None:
            check_video_path(video)  # its folder exists now
        bar = _ProgressBar(evo.planned_generations, evo.ga.generation, enabled=progress)
        jobs: list = []

        def start_video(best) -> None:  # renders while the summary and figure are made
            from zmpgait.experiments.walk import run_walk
            from zmpgait.outputs.render.video import start_video as start
            from zmpgait.sim.world import scene_xml

            bar.close()
            t0 = time.perf_counter()
            r = run_walk(best)
            jobs.append((start(scene_xml(), r.trace.t, r.trace.qpos, video, progress=progress,
                               width=EVOLVE_VIDEO[0], height=EVOLVE_VIDEO[1]),
                         time.perf_counter() - t0))

        try:
            summary = evo.run(progress=bar.update,
                              on_best=start_video if video is not None else None)
        except KeyboardInterrupt as exc:  # Ctrl-C, SIGTERM, SIGHUP (zmpgait.io.signals)
            from zmpgait.io import signals

            for job, _ in jobs:  # a video of the best gait stops with the run
                job.cancel()
            bar.close()
            signals.announce(f"\n{signals.stopped_words(exc)} {_what_is_kept(evo)}")
            raise typer.Exit(signals.exit_status(exc)) from None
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
    typer.echo(format_summary(summary, evo.out, video))


def _what_is_kept(evo) -> str:
    """What a stopped run leaves, as it is: its checkpointed generations (resume),
    a folder with no generation yet (resume starts it from the beginning), or
    nothing (a new run stopped before its first checkpoint is undone)."""
    import os

    from zmpgait.evolution.runfolder import is_run_folder

    if os.path.lexists(evo.checkpoint):
        return (f"after generation {evo.ga.generation}: {evo.out} keeps every completed "
                f"generation; continue with: zmpgait evolve --resume {evo.out}")
    if is_run_folder(evo.out):
        return (f"before the run's first checkpoint: {evo.out} keeps its config and no "
                f"generation; start it from the beginning with: zmpgait evolve --resume "
                f"{evo.out}")
    return (f"before the run's first checkpoint: nothing of it is kept ({evo.out} is as it "
            "was before the command); run the same command again to start it")


class _ProgressBar:
    """tqdm bar over generations: best, median, mean, trials/s; tqdm gives time left.
    On a terminal only (a log file gets no carriage-return refreshes)."""

    def __init__(self, total: int, initial: int, enabled: bool) -> None:
        from tqdm import tqdm

        from zmpgait.io.progress import enabled as wanted

        # --no-progress hides it; else it shows on a terminal only, unless
        # ZMPGAIT_PROGRESS says otherwise (as every other bar of the tool)
        on = wanted()
        disable = True if not enabled else (None if on is None else not on)
        self.bar = tqdm(total=total, initial=initial, disable=disable, unit="gen",
                        desc="evolving", dynamic_ncols=True)

    def update(self, p) -> None:
        self.bar.n = p.generation
        self.bar.set_postfix(best=f"{p.best:.1f}", median=f"{p.median:.1f}",
                             mean=f"{p.mean:.1f}", trials_s=f"{p.trials_per_s:.1f}")
        self.bar.refresh()

    def close(self) -> None:
        self.bar.close()


def format_summary(s: dict, out: Path, video: Path | None = None) -> str:
    """Readable end-of-run report; its last line names every file written (``video``:
    the best gait's video, where one was asked for)."""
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
    wrote = (f"wrote {out}/best_gait.toml, summary.json, learning_curve.png, "
             "individuals.jsonl, generations.jsonl")
    if video is not None:
        inside = video.resolve().parent == out.resolve()
        wrote += f", {video.name if inside else video}"
    lines.append(wrote)
    return "\n".join(lines)
