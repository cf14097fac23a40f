"""One walking trial of a gait, end to end: plan, simulate, measure, write.

:func:`run_walk` is what ``zmpgait walk`` calls and what tests call.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from zmpgait.gait.io import dump_gait, load_gait
from zmpgait.gait.kinematic import InfeasibleGait
from zmpgait.gait.motion import FRAME, Motion, MotionPlayer
from zmpgait.gait.params import GaitParams, ParameterError
from zmpgait.gait.planners import make_planner
from zmpgait.gait.presets import DEFAULT_PRESET, preset
from zmpgait.gait.steer import Beacon, steered_trial
from zmpgait.gait.zmp import ZmpTrot
from zmpgait.io.jsonio import write_json
from zmpgait.io.safefs import atomic_file, check_folder, check_targets, claim_folder, write_text
from zmpgait.measure.metrics import Metrics, MetricsConfig, measure
from zmpgait.robot.ers7 import RobotDescription
from zmpgait.sim.trace import Trace
from zmpgait.sim.trial import Simulator, TrialConfig, TrialFailure
from zmpgait.zmp.tracking import PlanTracking, lateral, plan_tracking


@dataclass(frozen=True)
class WalkResult:
    """A gait, its trace and its metrics."""

    gait: GaitParams
    planner: str
    trace: Trace
    metrics: Metrics
    ik_clipped_fraction: float = 0.0
    tracking: PlanTracking | None = None
    engine_trim: float = 1.0
    """The share of the gait's command its walk engine kept (``kinematics =
    "runswift-quadwalk"``: the QuadWalk engine's stride trim); 1: the whole."""

    def summary(self) -> dict[str, object]:
        track = {} if self.tracking is None else self.tracking.as_dict()
        planned, path = self.gait.planned_speed, self.metrics.path_speed_mm_s
        ratio = path / abs(planned) if planned != 0 and math.isfinite(path) else None
        return {"gait": self.gait.name, "planner": self.planner,
                "planned_speed_mm_s": planned,
                "speed_over_planned": ratio,
                "planned_lateral_speed_mm_s": self.gait.planned_lateral_speed,
                "planned_turn_rate_deg_s": self.gait.planned_turn_rate,
                "ik_limits": self.gait.ik_limits,
                "ik_clipped_fraction": self.ik_clipped_fraction,
                "kinematics": self.gait.kinematics, "engine_trim": self.engine_trim,
                **self.metrics.as_dict(),
                **track}


def tracking(trace: Trace, gait: GaitParams, robot: RobotDescription,
             metrics: MetricsConfig | None = None) -> PlanTracking | None:
    """How the trial's CoM and CoP follow the ZMP plan of ``gait``
    (:func:`~zmpgait.zmp.tracking.plan_tracking`), whichever planner walked it:
    for the kinematic planner, against the plan it would have walked (the
    sway the LIPM asks for); None where the gait has no ZMP plan."""
    try:
        plan = ZmpTrot(dataclasses.replace(gait, planner="zmp"), robot).plan
    except InfeasibleGait:
        return None
    cfg = metrics or MetricsConfig()
    t_gait = trace.t - trace.ramp_start
    yaw0 = float(trace.yaw[0])
    return plan_tracking(trace.t, lateral(trace.com, yaw0), lateral(trace.cop, yaw0),
                         plan.sway(t_gait)[:, 1], plan.zmp_at(t_gait)[:, 1],
                         trace.walk_start + cfg.skip, gait.timing.period)


def resolve_gait(preset_name: str | None = None, gait_file: str | Path | None = None,
                 speed: float | None = None, planner: str | None = None, *,
                 left: float | None = None, turn: float | None = None) -> GaitParams:
    """The gait from a preset or a file, with an optional walk command: forward
    ``speed`` [mm/s], ``left`` [mm/s, to the left] and ``turn`` [deg/s,
    counter-clockwise] (:meth:`~zmpgait.gait.params.GaitParams.with_command`;
    None keeps the gait's own).

    With neither, the default preset of ``planner`` (``trot`` or ``zmp-trot``).
    """
    if preset_name is not None and gait_file is not None:
        raise ParameterError("give either a preset or a gait file, not both")
    if planner is not None and planner not in DEFAULT_PRESET:
        raise ParameterError(f"unknown planner {planner!r}; known: {', '.join(DEFAULT_PRESET)}")
    if gait_file is not None:
        gait = load_gait(gait_file)
    else:
        gait = preset(preset_name or DEFAULT_PRESET[planner or "kinematic"])
    return gait.with_command(forward_mm_s=speed, left_mm_s=left, turn_deg_s=turn)


def run_walk(gait: GaitParams, planner: str | None = None, trial: TrialConfig | None = None,
             metrics: MetricsConfig | None = None, sim: Simulator | None = None,
             beacon: Beacon | None = None) -> WalkResult:
    """Simulate and measure one trial of ``gait`` with ``planner`` (default: its own);
    with ``beacon``, steered at it (:func:`zmpgait.gait.steer.steered_trial`).

    Raises:
        ParameterError: unknown planner.
        InfeasibleGait: the gait's paw targets are unreachable.
    """
    planner = planner or gait.planner
    trial = trial or TrialConfig()
    own = sim is None
    sim = sim or Simulator(nthread=0)
    try:
        plan = make_planner(gait, sim.robot, planner)
        out = (sim.run_one(plan, trial) if beacon is None
               else steered_trial(sim, gait, trial, beacon, planner))
    finally:
        if own:
            sim.close()
    if isinstance(out, TrialFailure):
        raise InfeasibleGait(out.reason)
    return WalkResult(gait, planner, out, measure(out, gait.timing.period, metrics, sim.robot,
                                                     backward=gait.locus.step_length < 0),
                      ik_clipped_fraction=plan.clipped_fraction,
                      tracking=tracking(out, gait, sim.robot, metrics),
                      engine_trim=getattr(plan, "trim", 1.0))


def walk_over_draws(gait: GaitParams, planner: str | None = None,
                    trial: TrialConfig | None = None,
                    draws: tuple[dict[str, float], ...] | None = None) -> dict[str, object]:
    """``gait`` walked on each joint posterior draw of the model's constants
    (default: the identification's recorded draws,
    :func:`zmpgait.sim.calibration.recorded_draws`), one trial each: how far
    the model's own uncertainty moves its speed.

    Returns:
        ``draws`` (how many), ``falls``, ``speed_mm_s`` and
        ``speed_over_planned``, each with ``median``, ``p5``, ``p95`` (over the
        draws that did not fall; None if all fell) and ``all`` (one per draw,
        None where it fell or the gait could not be planned).
    """
    from zmpgait.sim.calibration import recorded_draws, variant_of

    planner = planner or gait.planner
    trial = trial or TrialConfig()
    draws = draws if draws is not None else recorded_draws()
    speeds: list[float | None] = []
    ratios: list[float | None] = []
    for values in draws:
        robot, world = variant_of(values)
        with Simulator(robot=robot, world=world, nthread=0) as sim:
            try:
                r = run_walk(gait, planner, trial, sim=sim)
            except InfeasibleGait:
                speeds.append(None)
                ratios.append(None)
                continue
        fell = bool(r.metrics.fell)
        summary = r.summary()
        speeds.append(None if fell else float(r.metrics.speed_mm_s))
        ratio = summary.get("speed_over_planned")
        ratios.append(None if fell or ratio is None else float(ratio))

    def spread(values: list[float | None]) -> dict[str, object]:
        ok = np.array([v for v in values if v is not None and math.isfinite(v)], float)
        q = ([float(np.median(ok)), float(np.quantile(ok, 0.05)), float(np.quantile(ok, 0.95))]
             if ok.size else [None, None, None])
        return {"median": q[0], "p5": q[1], "p95": q[2], "all": values}
    return {"draws": len(draws), "falls": sum(v is None for v in speeds),
            "speed_mm_s": spread(speeds), "speed_over_planned": spread(ratios)}


def run_motion(motion: Motion, gait: GaitParams, duration: float | None = None,
               seed: int = 0, metrics: MetricsConfig | None = None,
               sim: Simulator | None = None) -> WalkResult:
    """Play a motion file's targets in one trial (:class:`~zmpgait.gait.motion.MotionPlayer`)
    and measure its walking part: after its ramp-in and before its ramp-out
    (the file's ``ramp_in_s`` and ``ramp_out_s``; none where it gives none),
    ``duration`` seconds of it at most; the standing time before it rounded
    down to whole motion frames (0.296 s), so that every frame played is one of
    the file's. ``gait`` gives the planned figures and
    the period of the direction window.

    Raises:
        ParameterError: the motion has no walking part left.
    """
    ramp_in = motion.number("ramp_in_s", 0.0) or 0.0
    ramp_out = motion.number("ramp_out_s", 0.0) or 0.0
    walking = motion.duration - ramp_in - ramp_out
    if walking < 2 * gait.timing.period:
        raise ParameterError(f"the motion walks {walking:.2f} s between its ramps; allowed: "
                             f"at least two cycles ({2 * gait.timing.period:.2f} s)")
    # the standing time in whole motion frames: every frame played is one of the
    # file's, as the robot's motion manager plays them on its own 8 ms clock
    settle = math.floor(TrialConfig().settle / FRAME + 1e-9) * FRAME
    trial = TrialConfig(duration=min(duration or walking, walking), ramp=ramp_in, seed=seed,
                        settle=settle)
    own = sim is None
    sim = sim or Simulator(nthread=0)
    try:
        out = sim.run_one(MotionPlayer.of(motion, sim.robot), trial)
    finally:
        if own:
            sim.close()
    if isinstance(out, TrialFailure):
        raise InfeasibleGait(out.reason)
    return WalkResult(gait, "motion", out, measure(out, gait.timing.period, metrics, sim.robot,
                                                     backward=gait.locus.step_length < 0))


WALK_FILES = ("metrics.json", "gait.toml", "trace.npz", "walk.png")
"""What :func:`write_walk` writes (``zmpgait walk --out``)."""
WALK_FOLDER = {"kind": "walk", "names": (*WALK_FILES, "*.mp4"),
               "required": ("metrics.json", "gait.toml", "trace.npz")}
"""A walk folder, for :func:`~zmpgait.io.safefs.claim_folder`: its marker's kind and
the names an older zmpgait's walk folder holds (its video, if asked for, beside)."""


def write_walk(result: WalkResult, out_dir: str | Path, force: bool = False) -> list[Path]:
    """Write metrics.json, gait.toml, trace.npz and walk.png into ``out_dir``: a new
    or empty folder, or one a walk wrote (its ``.zmpgait-walk`` marker; ``force``:
    also one an older zmpgait's walk left, holding only those files). Each is a new
    file; an entry that is a link is refused before anything is written.

    Raises:
        UnsafeWrite: ``out_dir`` holds files that are not a walk's (named), or is
            ``/`` or the home folder; nothing is written.
    """
    from zmpgait.experiments.figures import plot_walk

    check_folder(out_dir, **WALK_FOLDER, force=force)
    check_targets(out_dir, WALK_FILES)
    out = claim_folder(out_dir, **WALK_FOLDER, force=force)
    files = []
    files.append(write_json(out / "metrics.json", result.summary(), indent=2))
    p = out / "gait.toml"
    write_text(p, dump_gait(result.gait))
    files.append(p)
    p = out / "trace.npz"
    tr = result.trace
    arrays = {k: getattr(tr, k) for k in (
        "t", "accel", "gyro", "head_gyro", "trunk_pos", "trunk_quat", "com", "contact",
        "contact_force", "contact_pos", "qpos", "ctrl", "cam_t", "cam_pose",
        "shank_contact", "shank_force", "shank_pos") if getattr(tr, k) is not None}
    with atomic_file(p) as f:
        np.savez_compressed(f, **arrays, ramp_start=tr.ramp_start, walk_start=tr.walk_start,
                            frame=tr.frame)
    files.append(p)
    files.append(plot_walk(tr, result.metrics, out / "walk.png",
                           title=f"{result.gait.name} ({result.planner}):"))
    return files
