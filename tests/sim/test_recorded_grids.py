"""The recorded identifications come back from their grids: each docs/calibration-grid-*.csv
that a `zmpgait calibrate` run (or a local design) walked, identified again without
walking (their own file, so that they run beside the calibrate command's test)."""

import numpy as np
import pytest

from zmpgait.sim.calibration import CONSTANTS


def test_the_recorded_identification_comes_back_from_its_grid():
    """docs/calibration-grid.csv (the design `zmpgait calibrate` walked, 2026-12-25)
    identifies the constants docs/calibration.md records: each within one step of
    the refined grid (the posterior's maximum is a grid node; another machine's
    arithmetic may tip a near tie), the error model within 1 %."""
    import dataclasses
    from pathlib import Path

    from zmpgait.experiments.calibrate import CalibrationConfig, read_grid
    from zmpgait.experiments.identification import unit_cube
    from zmpgait.experiments.table_fit import identify_tables
    from zmpgait.sim.calibration import EARLIER_NO_LOAD_PRIOR

    constants = tuple(dataclasses.replace(c, grid=EARLIER_NO_LOAD_PRIOR)
                      if c.name == "no_load_speed" else c for c in CONSTANTS)
    cfg = CalibrationConfig(constants=constants, stages=(16, 16, 8), local=0)  # as walked
    grid = Path(__file__).resolve().parents[2] / "docs" / "calibration-grid.csv"
    points, stage, figures = read_grid(grid, cfg)
    assert points.shape == (40, 4) and figures.shape == (40, 259)
    assert stage.tolist() == [1] * 16 + [2] * 16 + [3] * 8
    fit = identify_tables(cfg.axes, cfg.rows, points, stage, figures,
                          {c.name: c.hold for c in cfg.constants if not c.held}, cfg.refine,
                          cfg.local_stage)
    step = 1 / (cfg.refine - 1)
    for got, want in ((fit.nominal, [0.462, 15.14, 0.821, 0.156]),
                      (fit.alternative[0].map, [2.25, 10.95, 0.949, 0.269])):
        u = unit_cube(cfg.axes, np.array([got, want]))
        np.testing.assert_array_less(np.abs(u[0] - u[1]), step + 0.01)
    assert fit.joint.identified().all() and fit.alternative[0].identified().all()
    assert fit.errors.sigma == pytest.approx(0.265, rel=0.01)
    assert fit.errors.rho == pytest.approx(0.933, rel=0.01)


def _staged_fit(figures_file: str, want: list[float], rho: float):
    """Identify a run of the default design (16 + 12 points, a local stage of
    12) from its recorded grid: each constant within one step of the refined
    grid of ``want``, every one identified, the AR(1) correlation ``rho``.
    Returns the config, points, stages and figures."""
    from pathlib import Path

    from zmpgait.experiments.calibrate import CalibrationConfig, read_grid
    from zmpgait.experiments.identification import unit_cube
    from zmpgait.experiments.table_fit import identify_tables

    cfg = CalibrationConfig()
    grid = Path(__file__).resolve().parents[2] / "docs" / figures_file
    points, stage, figures = read_grid(grid, cfg)
    assert stage.tolist() == [1] * 16 + [2] * 12 + [3] * 12
    fit = identify_tables(cfg.axes, cfg.rows, points, stage, figures,
                          {c.name: c.hold for c in cfg.constants if not c.held}, cfg.refine,
                          cfg.local_stage)
    step = (fit.box[1] - fit.box[0]) / (cfg.refine - 1)
    u = unit_cube(cfg.axes, np.array([fit.nominal, want]))
    np.testing.assert_array_less(np.abs(u[0] - u[1]), step + 0.01)
    assert fit.joint.identified().all()
    assert fit.errors.rho == pytest.approx(rho, abs=0.01)
    return cfg, points, stage, figures


def test_the_staged_design_comes_back_from_its_grid():
    """docs/calibration-grid-staged.csv (`zmpgait calibrate` from scratch with its
    local stage, 2026-12-25: 16 + 12 points, then 12 around the best) identifies
    what docs/calibration.md records for it: the ridge's fast end, inside the
    local stage's box, each constant within one step of the refined grid."""
    _staged_fit("calibration-grid-staged.csv", [0.3676, 18.91, 1.172, 0.323], 0.929)


def test_the_quadwalk_run_comes_back_from_its_grid():
    """docs/calibration-grid-quadwalk.csv (`zmpgait calibrate` from scratch with
    the Normal walk's joint commands its engine's own, 2026-12-25) identifies
    what docs/calibration.md records for it, within one step of the refined
    grid. Its first stage walked the staged run's points, and only the Normal
    walk's rows differ: the engine's kinematics is the one change."""
    from pathlib import Path

    from zmpgait.experiments.calibrate import read_grid
    from zmpgait.gait.tables import tables

    cfg, points, stage, figures = _staged_fit("calibration-grid-quadwalk.csv",
                                              [0.382, 18.9, 1.05, 0.329], 0.93)
    grid = Path(__file__).resolve().parents[2] / "docs" / "calibration-grid-staged.csv"
    p0, s0, f0 = read_grid(grid, cfg)
    np.testing.assert_array_equal(points[stage == 1], p0[s0 == 1])
    walk = {t.name: t.walk for t in tables()}
    normal = np.array([walk[n.rpartition("@")[0]] == "normal" for n in cfg.rows.names])
    np.testing.assert_array_equal(figures[stage == 1][:, ~normal], f0[s0 == 1][:, ~normal])
    assert np.nanmax(np.abs(figures[stage == 1][:, normal] / f0[s0 == 1][:, normal] - 1)) > 0.1


def test_the_creep_run_comes_back_from_its_grid():
    """docs/calibration-grid-creep.csv (`zmpgait calibrate --creep` from scratch,
    2026-12-25) identifies, with the creep term, what docs/calibration.md records
    for it, within one step of the refined grid; its first stage is the
    speed-only run's; without the term the casing comes out lower and the
    model's emulated creep larger (the term is the only difference)."""
    from pathlib import Path

    from zmpgait.experiments.calibrate import CalibrationConfig, read_grid
    from zmpgait.experiments.identification import unit_cube
    from zmpgait.experiments.small_strides import CreepTerm
    from zmpgait.experiments.table_fit import identify_tables

    cfg = CalibrationConfig(creep=True)
    docs = Path(__file__).resolve().parents[2] / "docs"
    points, stage, figures = read_grid(docs / "calibration-grid-creep.csv", cfg)
    p0, s0, f0 = read_grid(docs / "calibration-grid-staged.csv", cfg)
    np.testing.assert_array_equal(points[stage == 1], p0[s0 == 1])
    np.testing.assert_array_equal(figures[stage == 1], f0[s0 == 1])
    term = CreepTerm.of(cfg.rows)
    holds = {c.name: c.hold for c in cfg.constants if not c.held}
    fits = [identify_tables(cfg.axes, cfg.rows, points, stage, figures, holds, cfg.refine,
                            cfg.local_stage, extra=extra) for extra in (term, None)]
    fit = fits[0]
    step = (fit.box[1] - fit.box[0]) / (cfg.refine - 1)
    u = unit_cube(cfg.axes, np.array([fit.nominal, [0.3956, 20.0, 1.0071, 0.3333]]))
    np.testing.assert_array_less(np.abs(u[0] - u[1]), step + 0.01)
    assert fit.joint.identified().all()
    creep = [term.creep(np.exp(f.emulator.log_figures(f.nominal[None, :])))[0, 0]
             for f in fits]
    assert fits[1].nominal[3] < fit.nominal[3] and creep[1] > creep[0] > 2 * term.se[0]


def test_the_slow_end_comes_back_from_the_third_local_box():
    """SLOW_END is the identification of docs/calibration-grid-local3.csv with
    its points as the local stage: the same values and 90 % intervals to the
    recorded digits, every constant identified; under independent rows the
    same no-load speed (docs/calibration.md)."""
    import csv
    from pathlib import Path

    from zmpgait.experiments.calibrate import CalibrationConfig
    from zmpgait.experiments.table_fit import identify_tables
    from zmpgait.sim.calibration import SLOW_END

    cfg = CalibrationConfig()
    path = Path(__file__).resolve().parents[2] / "docs" / "calibration-grid-local3.csv"
    with path.open() as f:
        data = np.array([[float(x) for x in r] for r in list(csv.reader(f))[1:]])
    fit = identify_tables(cfg.axes, cfg.rows, data[:, :4], data[:, 4].astype(int),
                          data[:, 5:], {c.name: c.hold for c in cfg.constants if not c.held},
                          cfg.refine, local_stage=6)
    q = fit.joint.quantiles((0.05, 0.95))
    bands = {b.name: b for b in SLOW_END}
    for j, a in enumerate(cfg.axes):
        b = bands[a.name]
        assert b.value == pytest.approx(fit.nominal[j], rel=2e-3)
        assert (b.low, b.high) == pytest.approx(tuple(q[j]), rel=2e-3)
    assert fit.joint.identified().all() and not fit.held
    alt, _ = fit.alternative
    assert alt.map[1] == pytest.approx(bands["no_load_speed"].value, rel=0.05)
