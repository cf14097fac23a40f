"""Domain randomisation (zmpgait.sim.randomize): reproducible, bounded, neutral at zero."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from zmpgait.errors import ParameterError
from zmpgait.evolution.evaluate import Evaluation, evaluate_gaits
from zmpgait.evolution.evaluators import make_evaluator
from zmpgait.evolution.randomized import RandomizedEvaluator, aggregate
from zmpgait.gait.planners import make_planner
from zmpgait.gait.presets import preset
from zmpgait.measure.metrics import MetricsConfig
from zmpgait.robot.ers7 import ers7
from zmpgait.sim.calibration import CALIBRATED
from zmpgait.sim.randomize import (
    CASING_PRIORITY,
    FLOOR_PRIORITY,
    SERVO_CONSTANTS,
    RandomizationConfig,
    RandomizedSimulator,
    add_noise,
    draw,
    servo_range,
    servo_values,
)
from zmpgait.sim.trial import Simulator, TrialConfig
from zmpgait.sim.world import build_model

TRIAL = TrialConfig(duration=1.0, settle=0.2, ramp=0.4)
METRICS = MetricsConfig(cop_support=False, skip=0.1)
MODEL_ARRAYS = ("geom_friction", "body_mass", "body_inertia", "body_ipos", "actuator_gainprm",
                "actuator_biasprm", "actuator_forcerange", "dof_damping", "body_subtreemass",
                "dof_invweight0")


@pytest.fixture(scope="module")
def gait():
    return preset("zmp-trot")


@pytest.fixture(scope="module")
def rsim():
    with RandomizedSimulator(RandomizationConfig(servo_per_joint=True), nthread=0) as s:
        yield s


def test_config_validation_names_field_value_and_range():
    with pytest.raises(ParameterError, match=r"randomize\.mass = 0\.9.*\[0, 0\.5\]"):
        RandomizationConfig(mass=0.9)
    with pytest.raises(ParameterError, match=r"randomize\.trials = 0"):
        RandomizationConfig(trials=0)
    with pytest.raises(ParameterError, match=r"randomize\.trials = 2\.0"):
        RandomizationConfig(trials=2.0)  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match=r"randomize\.aggregate = 'median'"):
        RandomizationConfig(aggregate="median")
    with pytest.raises(ParameterError, match=r"randomize\.push_speed = nan"):
        RandomizationConfig(push_speed=math.nan)
    with pytest.raises(ParameterError, match=r"randomize\.servo_per_joint"):
        RandomizationConfig(servo_per_joint=1)  # type: ignore[arg-type]


def test_same_seed_same_model_arrays(rsim):
    other = RandomizedSimulator(rsim.rand, nthread=0)
    try:
        for seed in (0, 7, 2**32 - 1):
            a, b = rsim.randomized_model(seed), other.randomized_model(seed)
            for name in MODEL_ARRAYS:
                assert np.array_equal(getattr(a, name), getattr(b, name)), name
        a, b = rsim.randomized_model(1), rsim.randomized_model(2)
        assert not np.array_equal(a.body_mass, b.body_mass)
        assert rsim.model.body_mass[1] == ers7().trunk.mass  # the nominal model is untouched
    finally:
        other.close()


def test_same_seed_same_fitness_exactly(rsim, gait):
    seeds = [3, 4, 3]
    a = evaluate_gaits(rsim, [gait] * 3, seeds, TRIAL, METRICS)
    b = evaluate_gaits(rsim, [gait] * 3, seeds, TRIAL, METRICS)
    assert [e.fitness for e in a] == [e.fitness for e in b]
    assert a[0].fitness == a[2].fitness != a[1].fitness


def test_zero_ranges_bit_identical_to_plain_trial(sim, gait):
    seeds = [5, 6]
    with RandomizedSimulator(RandomizationConfig.zero(), nthread=0) as zero:
        assert zero.randomized_model(5) is zero.model
        plain = sim.run([make_planner(gait, sim.robot)] * 2, TRIAL, seeds)
        rand = zero.run([make_planner(gait, zero.robot)] * 2, TRIAL, seeds)
    for p, r in zip(plain, rand, strict=True):
        for name in ("qpos", "accel", "gyro", "head_gyro", "cam_pose", "contact_force"):
            assert np.array_equal(getattr(p, name), getattr(r, name)), name


def test_draws_stay_inside_ranges_and_bands():
    cfg = RandomizationConfig(servo_band=1.0, servo_per_joint=True, mass=0.2, com_mm=8.0,
                              friction=0.3, casing_friction=0.2, push_speed=0.3)
    bands = {b.name: b for b in CALIBRATED}
    for seed in range(300):
        r = draw(cfg, seed, 14, 12)
        assert abs(r.friction_scale - 1) <= 0.3 and abs(r.casing_scale - 1) <= 0.2
        assert np.all(np.abs(r.mass_scale - 1) <= 0.2)
        assert np.all(np.abs(r.com_offset) <= 8e-3)
        assert np.linalg.norm(r.push) <= 0.3
        for name, v in r.servo.items():
            assert np.all(np.isin(v, servo_values(name, 1.0))), name  # a joint draw's value
    # the servo constants come together from one joint draw of the posterior
    r = draw(RandomizationConfig(servo_band=1.0), 5, 14, 12)
    table = np.column_stack([servo_values(n, 1.0) for n in SERVO_CONSTANTS])
    row = np.array([r.servo[n][0] for n in SERVO_CONSTANTS])
    assert np.any(np.all(table == row, axis=1))
    # servo_band shrinks every draw towards the fit in log scale
    half = RandomizationConfig(servo_band=0.5)
    fit = bands["gain_scale"].value
    np.testing.assert_allclose(servo_values("gain_scale", 0.5),
                               fit * (servo_values("gain_scale", 1.0) / fit) ** 0.5)
    lo, hi = servo_range("gain_scale", 0.5)
    v = np.array([draw(half, s, 14, 12).servo["gain_scale"][0] for s in range(300)])
    assert lo <= v.min() and v.max() <= hi
    assert len(set(v.tolist())) == len(set(servo_values("gain_scale", 0.5).tolist()))
    shared = draw(half, 1, 14, 12).servo["stall_torque"]
    assert np.all(shared == shared[0])  # one draw for all servos unless servo_per_joint


def test_model_copy_applies_the_draw(rsim):
    nominal, r = rsim.model, rsim.randomization(11)
    m = rsim.randomized_model(11)
    floor = nominal.geom_priority == FLOOR_PRIORITY
    casing = nominal.geom_priority == CASING_PRIORITY
    assert np.allclose(m.geom_friction[floor, 0], nominal.geom_friction[floor, 0]
                       * r.friction_scale, rtol=1e-12)
    assert np.allclose(m.geom_friction[casing, 0], nominal.geom_friction[casing, 0]
                       * r.casing_scale, rtol=1e-12)
    assert np.array_equal(m.geom_friction[:, 1:], nominal.geom_friction[:, 1:])
    links = rsim.links
    assert len(links) == 14
    assert np.allclose(m.body_mass[links], nominal.body_mass[links] * r.mass_scale)
    assert np.allclose(m.body_inertia[links] / nominal.body_inertia[links],
                       r.mass_scale[:, None])
    assert np.allclose(m.body_ipos[links] - nominal.body_ipos[links], r.com_offset)
    assert m.body_subtreemass[1] == pytest.approx(m.body_mass[1:].sum())


def test_servo_mapping_matches_the_compiled_description():
    """Setting the servo constants on a copy equals compiling a robot with them."""
    cfg = RandomizationConfig.zero()
    cfg = dataclasses.replace(cfg, servo_band=1.0)
    with RandomizedSimulator(cfg, nthread=0) as s:
        r = s.randomization(42)
        values = {k: float(v[0]) for k, v in r.servo.items()}
        assert values["gain_scale"] != 0.76
        robot = ers7()
        robot = dataclasses.replace(robot, servo=dataclasses.replace(robot.servo, **values))
        compiled, ours = build_model(robot), s.randomized_model(42)
    for name in ("actuator_gainprm", "actuator_biasprm", "actuator_forcerange", "dof_damping"):
        assert np.allclose(getattr(ours, name), getattr(compiled, name), rtol=1e-10,
                           atol=1e-14), name


def test_sensor_noise_has_the_configured_std(sim, gait):
    tr = sim.run([make_planner(gait, sim.robot)], TRIAL)[0]
    cfg = dataclasses.replace(RandomizationConfig.zero(), accel_noise=0.3, gyro_noise=0.05)
    noisy = add_noise(tr, cfg, seed=9)
    assert add_noise(tr, cfg, seed=9).accel.tobytes() == noisy.accel.tobytes()
    n = tr.accel.size  # 375 frames x 3 axes: the std's own error is ~2.1 %
    for got, want, std in ((noisy.accel - tr.accel, 0, 0.3), (noisy.gyro - tr.gyro, 0, 0.05),
                           (noisy.head_gyro - tr.head_gyro, 0, 0.05)):
        assert got.size == n
        assert abs(got.std() / std - 1) < 0.1  # ~5 standard errors
        assert abs(got.mean() - want) < 5 * std / math.sqrt(n)
    assert np.array_equal(noisy.qpos, tr.qpos)
    assert add_noise(tr, RandomizationConfig.zero(), 9) is tr


def test_push_changes_the_trajectory(sim, gait):
    cfg = dataclasses.replace(RandomizationConfig.zero(), push_speed=0.3)
    with RandomizedSimulator(cfg, nthread=0) as s:
        assert s.randomized_model(3) is s.model  # a push alone leaves the model alone
        kick = s.randomization(3).push
        assert 0 < np.linalg.norm(kick) <= 0.3
        planner = make_planner(gait, s.robot)
        ctrl = s.controls(planner, TRIAL)
        x0 = s.initial_state(planner, ctrl[0], TRIAL, 3)
        base = Simulator.initial_state(s, planner, ctrl[0], TRIAL, 3)
        nq = s.model.nq
        assert np.allclose(x0[1 + nq:3 + nq] - base[1 + nq:3 + nq], kick)
        assert np.array_equal(np.delete(x0, [1 + nq, 2 + nq]), np.delete(base, [1 + nq, 2 + nq]))
        pushed = s.run([planner], TRIAL, [3])[0]
    plain = sim.run([make_planner(gait, sim.robot)], TRIAL, [3])[0]
    moved = np.abs(pushed.trunk_pos[:, :2] - plain.trunk_pos[:, :2]).max()
    assert moved > 1e-3  # [m]


def _robust(cfg: RandomizationConfig, backend: str = "serial", threads: int = 0):
    """The robust-fitness evaluator over backend ``backend``."""
    return RandomizedEvaluator(make_evaluator(backend, TRIAL, METRICS, threads, rand=cfg), cfg)


def test_aggregate_mean_and_quantile_against_numpy():
    rng = np.random.default_rng(0)
    x = rng.normal(100, 30, size=7)
    assert aggregate(x, RandomizationConfig(aggregate="mean")) == pytest.approx(np.mean(x),
                                                                                rel=1e-15)
    for q in (0.0, 0.1, 0.25, 0.5, 1.0):
        cfg = RandomizationConfig(aggregate="quantile", quantile=q)
        assert aggregate(x, cfg) == np.quantile(x, q)
    fell = np.append(x, -np.inf)
    assert aggregate(fell, RandomizationConfig(aggregate="mean")) == -math.inf
    # 8 trials, one fell: q = 0.25 sits between the 2nd and 3rd smallest, both finite.
    q = RandomizationConfig(aggregate="quantile", quantile=0.25)
    assert aggregate(fell, q) == np.quantile(np.sort(fell)[1:], (7 * 0.25 - 1) / 6)
    assert aggregate(fell, RandomizationConfig(aggregate="quantile", quantile=0.1)) == -math.inf
    assert aggregate([], q) == -math.inf


def test_evaluator_aggregates_its_trials(gait):
    for cfg in (RandomizationConfig(trials=3), RandomizationConfig(trials=4, aggregate="quantile",
                                                                   quantile=0.3)):
        ev = _robust(cfg)
        try:
            slow = dataclasses.replace(gait, name="other")
            seeds = [10, 20]
            groups = ev.evaluate_trials([gait, slow], seeds)
            evals = ev.evaluate([gait, slow], seeds)
            assert ev.plannable([gait]) == [""]
        finally:
            ev.close()
        for group, e in zip(groups, evals, strict=True):
            f = np.array([t.fitness for t in group])
            assert len(f) == cfg.trials and np.all(np.isfinite(f))
            want = np.mean(f) if cfg.aggregate == "mean" else np.quantile(f, cfg.quantile)
            assert e.valid and e.fitness == pytest.approx(want, rel=1e-12)
            assert e.metrics["randomized_trials"] == cfg.trials
            assert e.speed_mm_s == pytest.approx(np.mean([t.speed_mm_s for t in group]))
        assert len({t.fitness for t in groups[0]}) == cfg.trials  # each trial differs


def test_evaluator_counts_a_fall_as_the_worst():
    ev = _robust(RandomizationConfig(trials=3))
    ok = Evaluation(10.0, True, "", {}, 100.0, {})
    fell = Evaluation(-math.inf, False, "fell at 1.2 s")
    e = ev.combine([ok, fell, ok])
    ev.close()
    assert not e.valid and e.fitness == -math.inf
    assert "1 of 3" in e.reason and "fell" in e.reason
    assert e.metrics["trial_fitness"] == [10.0, None, 10.0]
    q = _robust(RandomizationConfig(trials=3, aggregate="quantile", quantile=0.5))
    e = q.combine([ok, fell, ok])
    q.close()
    assert e.valid and e.fitness == 10.0 and e.metrics["invalid_trials"] == 1


def test_every_backend_walks_the_same_randomised_robots_bit_for_bit(gait):
    """The randomisation is drawn from the trial seed alone, in whichever process runs
    the trial: serial, threaded and process backends give the same K fitnesses."""
    cfg = RandomizationConfig(trials=2, servo_per_joint=True)
    gaits = [gait, dataclasses.replace(gait, name="twin")]
    seeds = [5, 6]
    out = {}
    for backend in ("serial", "threaded", "process"):
        ev = _robust(cfg, backend, threads=2)
        try:
            out[backend] = [[(t.fitness, t.reason) for t in group]
                            for group in ev.evaluate_trials(gaits, seeds)]
        finally:
            ev.close()
    assert out["serial"] == out["threaded"] == out["process"]
    flat = [f for group in out["serial"] for f, _ in group]
    assert len(set(flat)) == 4 and all(np.isfinite(flat))  # four different robots
    with RandomizedSimulator(cfg, nthread=0) as rsim:  # the same draws as the simulator's own
        from zmpgait.evolution.objective import repeat_seeds

        direct = evaluate_gaits(rsim, [gait, gait], repeat_seeds([5], 2), TRIAL, METRICS)
    assert [e.fitness for e in direct] == [f for f, _ in out["serial"][0]]


@pytest.mark.e2e
def test_robust_experiment_smoke(tmp_path):
    import json

    from zmpgait.experiments.robust import RobustConfig, robust_smoke

    r = robust_smoke(tmp_path)
    from zmpgait.experiments.robust import COMPONENTS, component_only

    sens = r["sensitivity"]
    assert list(sens) == ["nominal", *COMPONENTS]
    for name in ("plain", "robust"):
        assert sens["nominal"][name]["median_drop"] == 0.0  # paired with itself
    only = component_only(RandomizationConfig(), "servo")
    assert only.servo_band == 0.5 and only.trials == 1
    assert not any(getattr(only, f) for names in COMPONENTS.values() for f in names
                   if f != "servo_band")
    assert "Sensitivity" in (tmp_path / "robust.md").read_text()
    ev = r["evolution"]
    assert ev["plain"]["trials"] <= ev["robust"]["trials"] <= 16  # equal budgets
    assert ev["robust"]["trials"] - ev["plain"]["trials"] < 4  # within one plain round
    assert r["test_seeds_unseen"]
    for name in ("plain", "robust"):
        assert r["test"][name]["randomized"]["trials"] == 4
        assert r["test"][name]["sticks"]["trials"] == 2
    d = json.loads((tmp_path / "robust.json").read_text())
    assert "provenance" in d and "comparison" in d
    assert "Mann-Whitney" in (tmp_path / "robust.md").read_text()
    with pytest.raises(ParameterError, match=r"robust\.budget = 3"):
        RobustConfig(population=4, budget=3)


@pytest.mark.e2e
def test_robust_experiment_over_seeds(tmp_path):
    import json

    from zmpgait.experiments.robust import run_robust_seeds, smoke_config

    cfg = smoke_config()
    r = run_robust_seeds(cfg, (0, 1), tmp_path)
    assert [row["seed"] for row in r["per_seed"]] == [0, 1]
    for row in r["per_seed"]:
        one = json.loads((tmp_path / f"seed{row['seed']}" / "robust.json").read_text())
        assert one["config"]["seed"] == row["seed"]
        per = [-math.inf if v is None else v
               for v in one["test"]["robust"]["randomized"]["per_trial"]]
        assert row["robust"]["median_fitness"] == float(np.median(per))
    diff = [row["robust"]["median_fitness"] - row["plain"]["median_fitness"]
            for row in r["per_seed"]]
    assert r["across_seeds"]["robust_better_seeds"] == sum(d > 0 for d in diff)
    p = r["across_seeds"]["wilcoxon"]["p"]
    assert p is None or 0.0 <= p <= 1.0
    md = (tmp_path / "robust_seeds.md").read_text()
    assert "Wilcoxon" in md and md.count("\n| 1 |") == 1 and "| servo |" in md
    assert r["across_seeds"]["sensitivity_median_drop"]["nominal"]["plain"] == 0.0
    before = (tmp_path / "seed0" / "robust.json").stat().st_mtime_ns
    again = run_robust_seeds(cfg, (0, 1), tmp_path)  # the seed folders are reused
    assert (tmp_path / "seed0" / "robust.json").stat().st_mtime_ns == before
    assert again["per_seed"] == r["per_seed"]
    with pytest.raises(ParameterError, match=r"robust seeds \[0, 0\]"):
        run_robust_seeds(cfg, (0, 0), tmp_path)


ROBUST_RUN = """
[run]
genome = "kinematic"
seed = 2
evaluator = "serial"
[ga]
population = 4
generations = 1
[trial]
duration = 1.0
settle = 0.2
ramp = 0.4
[randomize]
trials = 2
aggregate = "quantile"
quantile = 0.5
"""


@pytest.mark.e2e
def test_robust_evolution_from_a_config_file(tmp_path):
    import json

    from zmpgait.evolution.config import EvolveConfig, config_from_dict, load_config
    from zmpgait.evolution.run import Evolution
    from zmpgait.io.tomlio import read_toml

    (tmp_path / "robust.toml").write_text(ROBUST_RUN)
    cfg = load_config(tmp_path / "robust.toml")
    assert cfg.randomize == RandomizationConfig(trials=2, aggregate="quantile", quantile=0.5)
    assert cfg.rollouts_per_individual == 2
    (tmp_path / "again.toml").write_text(cfg.to_toml())
    assert load_config(tmp_path / "again.toml") == cfg  # written and read back whole
    assert EvolveConfig().randomize is None and "[randomize]" not in EvolveConfig().to_toml()
    assert EvolveConfig().replace(**{"randomize.trials": 3}).randomize == RandomizationConfig(
        trials=3)

    runs = {}
    for backend in ("serial", "process"):
        c = cfg.replace(**{"run.evaluator": backend, "run.threads": 2})
        summary = Evolution(c, tmp_path / backend).run()
        assert summary["rollouts"] == 2 * summary["trials"]
        runs[backend] = (tmp_path / backend / "individuals.jsonl").read_text()
        assert "[randomize]" in (tmp_path / backend / "config.toml").read_text()
        assert read_toml(tmp_path / backend / "config.toml", "config")["randomize"]["trials"] == 2
    assert runs["serial"] == runs["process"]
    rows = [json.loads(line) for line in runs["serial"].splitlines()]
    walked = [r for r in rows if r["valid"]]
    assert walked and all(r["metrics"]["randomized_trials"] == 2 for r in walked)
    for r in walked:  # the quantile 0.5 of two trials is their mean
        assert r["fitness"] == pytest.approx(np.mean(r["metrics"]["trial_fitness"]), rel=1e-12)

    data = read_toml(tmp_path / "robust.toml", "config")
    with pytest.raises(ParameterError, match=r"objective\.repeats = 3 must be"):
        config_from_dict(dict(data, objective={"repeats": 3}))
    with pytest.raises(ParameterError, match=r"randomize\.trials = 0"):
        config_from_dict(dict(data, randomize={"trials": 0}))
    with pytest.raises(ParameterError, match=r"unknown key randomize\.'spin'"):
        config_from_dict(dict(data, randomize={"spin": 1.0}))
