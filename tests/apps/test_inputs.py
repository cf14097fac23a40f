"""Hostile input: files that are not TOML text, strings that need escaping,
output that must stay strict JSON; one-line errors, never a hang or a traceback."""

import dataclasses
import json
import math
import os
import re
import subprocess
import sys
import tomllib

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from zmpgait.gait.io import dump_gait, load_gait
from zmpgait.gait.params import ParameterError
from zmpgait.gait.presets import trot
from zmpgait.io.jsonio import dumps as strict_json
from zmpgait.io.tomlio import MAX_BYTES, dumps, read_toml

CLI = [sys.executable, "-m", "zmpgait.cli"]


def _bad_files(tmp_path):
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    latin = tmp_path / "latin.toml"
    latin.write_bytes(b'name = "caf\xe9"\n')
    deep = tmp_path / "deep.toml"
    deep.write_text("a = " + "[" * 3000 + "]" * 3000 + "\n")
    big = tmp_path / "big.toml"
    big.write_text("# " + "x" * MAX_BYTES + "\n")
    folder = tmp_path / "folder.toml"
    folder.mkdir()
    return {fifo: "is not a regular file", latin: "is not UTF-8 text",
            deep: "nested too deeply", big: "at most", folder: "is a folder",
            tmp_path / "missing.toml": "does not exist"}


def test_a_file_too_deep_to_parse_names_its_deepest_field(tmp_path):
    f = tmp_path / "deep.toml"
    for text, field in (("[timing]\nperiod = " + "[" * 3000 + "0.4" + "]" * 3000, "timing.period"),
                        ('name = "[[[" # [[[\n[locus]\nfront_lift = 20.0\n[posture]\n'
                         "x = [\n" + "[" * 3000 + "]" * 3000 + "]\n", "posture.x"),
                        ("a = " + "{b = " * 3000 + "1" + "}" * 3000, "a")):
        f.write_text(text)
        with pytest.raises(ParameterError, match=f"{f}: field {field} holds arrays or tables "
                                                  "nested too deeply"):
            read_toml(f, "gait file")


def test_only_regular_utf8_files_of_bounded_size_are_read(tmp_path):
    for path, words in _bad_files(tmp_path).items():
        with pytest.raises(ParameterError, match=words) as exc:
            read_toml(path, "gait file")
        assert str(path) in str(exc.value) and "\n" not in str(exc.value)


@pytest.mark.e2e
def test_the_command_line_refuses_them_on_one_line_without_hanging(tmp_path):
    for path, words in _bad_files(tmp_path).items():
        for args in (["walk", "--gait", str(path), "--duration", "0.5"],
                     ["evolve", "--config", str(path), "--out", str(tmp_path / "run")]):
            res = subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=60)
            assert res.returncode == 2, (args, res.stderr)
            assert "Traceback" not in res.stderr
            last = res.stderr.strip().splitlines()[-1]
            assert words in last or "directory" in last, (args, res.stderr)
    assert not (tmp_path / "run").exists()  # a refused config leaves no run folder


@pytest.mark.parametrize("name", ["line\nbreak", 'quote " and \\ backslash', "tab\tbell\x07",
                                  "del\x7f", "ünïcødé"])
def test_strings_round_trip_through_the_toml_writer(tmp_path, name):
    assert tomllib.loads(dumps({"name": name}))["name"] == name
    gait = trot()
    gait = type(gait)(**{**gait.__dict__, "name": name})
    path = tmp_path / "g.toml"
    path.write_text(dump_gait(gait))
    assert load_gait(path) == gait


def test_json_out_is_strict():
    text = strict_json({"a": float("nan"), "b": [1.0, float("inf")], "c": {"d": -float("inf")}})
    assert json.loads(text) == {"a": None, "b": [1.0, None], "c": {"d": None}}
    # a trial too short to measure: its metrics are null, not NaN
    res = subprocess.run([*CLI, "walk", "--duration", "0.3", "--json"], capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 0, res.stderr

    def refuse(c):
        raise ValueError(f"not JSON: {c}")

    d = json.loads(res.stdout, parse_constant=refuse)
    assert d["fitness"] is None


@pytest.mark.parametrize("table, line, words", [
    ("run", "seed_gait = 5", "run.seed_gait = 5: must be a string"),
    ("run", "preset = [1]", "run.preset = [1]: must be a string"),
    ("run", 'free = ["timing.period", "timing.period"]', "names 'timing.period' twice"),
    ("weights", 'speed = "x"', "weights.speed = 'x': must be a number"),
    ("weights", "accel_change = -1.0", "weights.accel_change = -1.0 must be a number in"),
    ("metrics", 'skip = "x"', "metrics.skip = 'x': must be a number"),
    ("metrics", "fall_height = 5.0", "metrics.fall_height = 5.0 must be a number in"),
    ("trial", "seed = 1.5", "trial.seed = 1.5: must be an integer"),
    ("trial", "duration = true", "trial.duration = True: must be a number"),
    ("ga", "population = 8.0", "ga.population = 8.0: must be an integer"),
    ("ga", "fitness_threshold = nan", "ga.fitness_threshold = nan: must be a number"),
])
def test_every_config_field_is_checked_before_any_folder_is_made(tmp_path, table, line, words):
    from zmpgait.evolution.config import load_config

    cfg = tmp_path / "c.toml"
    cfg.write_text(f"[{table}]\n{line}\n")
    with pytest.raises(ParameterError, match="^" + str(cfg) + ": ") as exc:
        load_config(cfg)
    assert words in str(exc.value) and "\n" not in str(exc.value)
    res = subprocess.run([*CLI, "evolve", "--config", str(cfg), "--out", str(tmp_path / "run")],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 2 and words in res.stderr and "Traceback" not in res.stderr
    assert not (tmp_path / "run").exists()


def test_model_out_that_is_a_file_is_one_line(tmp_path):
    f = tmp_path / "file"
    f.write_text("mine")
    res = subprocess.run([*CLI, "model", "--out", str(f)], capture_output=True, text=True,
                         timeout=60)
    assert res.returncode == 2 and res.stderr.strip() == (
        f"zmpgait: error: --out {f} is a file; a folder is expected")
    assert f.read_text() == "mine"


@pytest.mark.parametrize("args, words", [
    (["walk", "--duration", "abc"], "Invalid value for '--duration'"),
    # float() takes these (10, 2); a number option does not
    (["walk", "--duration", "1_0"], "'1_0' is not a number: digits with one '.'"),
    (["walk", "--speed", "٢"], "'٢' is not a number"),
    (["walkk"], "No such command 'walkk'"),
    (["evolve", "--population"], "requires an argument"),
])
def test_argument_errors_are_one_line_with_status_2(args, words):
    res = subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=60)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("zmpgait: error: ") and words in lines[0]


@pytest.mark.parametrize(("kind", "text", "words"), [
    ("gait", "[locus]\nstep_length = " + "9" * 400 + "\n", "locus.step_length"),
    ("gait", "[locus]\nstep_length = " + "9" * 5000 + "\n", "not valid TOML"),
    ("config", "[ga]\nfitness_threshold = " + "9" * 400 + "\n", "ga.fitness_threshold"),
    ("config", "[run]\nthreads = 100000\n", "run.threads"),
    ("config", "[trial]\nseed = -1\n", "trial.seed"),
    ("config", "[objective]\nmax_frame_loss = -1e-6\n", "objective.max_frame_loss"),
    ("config", '[run]\nseed_gait = "a\\u0000b"\n', "run.seed_gait"),
])
def test_absurd_numbers_and_names_are_one_line_refusals(tmp_path, kind, text, words):
    f = tmp_path / "in.toml"
    f.write_text(text)
    args = (["walk", "--gait", str(f), "--duration", "1"] if kind == "gait"
            else ["evolve", "--config", str(f), "--out", str(tmp_path / "run")])
    res = subprocess.run([sys.executable, "-m", "zmpgait", *args], capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0] and str(f) in lines[0], lines
    assert not (tmp_path / "run").exists()


# -- every refusal names the field, the value and what is allowed ---------------------
# The cases come from the field tables (the config's tables, the gait's groups); what a
# message says is allowed is then checked against the field itself: the ends of a
# range it gives are accepted and values just past them refused, every choice it
# lists is accepted.

WRONG_KIND = {bool: ["x", 1, 1.5], int: ["x", 1.5, True, [1]],
              float: ["x", True, [1.0], float("nan")], str: [1, True, [1]],
              tuple: ["x", 1, [True]]}
"""Values of another kind than a field's default."""
OUT_OF_RANGE = {int: [-(10**12), 10**12], float: [-1e12, 1e12], str: ["no-such-choice"],
                bool: [], tuple: []}
"""Values of the field's kind far outside any range or choices."""
CROSS_FIELD = {"run.address": ("is for evaluator = 'ray' (the evaluator is 'process')",)}
"""Refusals by a rule between two fields, which name both and the value needed."""
INTERVAL = re.compile(r"([\[(])(-?[0-9.e+]+), (-?[0-9.e+]+)([\])])")
AT_LEAST = re.compile(r">= (-?[0-9.e+]+)")


def _kind(default):
    return bool if isinstance(default, bool) else type(default)


def config_fields():
    """(dotted name, builder of a config with that field set, default) of every config field."""
    from zmpgait.evolution.config import _OPTIONAL_TABLES, _TABLES, config_from_dict

    for table, cls in {**_TABLES, **_OPTIONAL_TABLES}.items():
        for f in dataclasses.fields(cls):
            if f.name != "weights":
                default = (f.default if f.default is not dataclasses.MISSING
                           else f.default_factory())
                if table == "robot":  # the table of the command evaluator, with its program
                    def build(v, k=f.name):
                        robot = {"command": ["robot"], k: v} if k != "command" else {k: v}
                        return config_from_dict({"run": {"evaluator": "command"},
                                                 "robot": robot})
                else:
                    def build(v, t=table, k=f.name):
                        return config_from_dict({t: {k: v}})
                yield f"{table}.{f.name}", build, default


def gait_fields():
    """The same for every gait field (groups, the ZMP genes and the top-level keys)."""
    from zmpgait.gait.params import GaitParams, gait_from_dict

    g = GaitParams()
    for group in GaitParams.GROUPS:
        for f in dataclasses.fields(getattr(g, group)):
            yield (f"{group}.{f.name}",
                   lambda v, s=group, k=f.name: gait_from_dict({s: {k: v}}),
                   getattr(getattr(g, group), f.name))
    for key in ("name", "planner", "ik_limits"):
        yield key, lambda v, k=key: gait_from_dict({k: v}), getattr(g, key)


def refusal_cases():
    """(field, value, builder, default) of every wrong-kind and out-of-range value of
    every config and gait field."""
    for name, build, default in [*config_fields(), *gait_fields()]:
        for v in WRONG_KIND[_kind(default)] + OUT_OF_RANGE[_kind(default)]:
            yield name, v, build, default


def _accepted(build, v, same_refusal: str | None = None) -> bool:
    """Whether ``build(v)`` is accepted; with ``same_refusal``, a refusal that does
    not repeat that text (another field's rule) counts as accepted."""
    try:
        build(v)
    except ParameterError as exc:
        return same_refusal is not None and same_refusal not in str(exc)
    return True


def refusal_problem(name, v, build, default) -> str | None:
    """What a refusal of ``name = v`` lacks (field, value, allowed range or choices,
    or the allowed range is not the field's), or None if it names all."""
    kind = _kind(default)
    try:
        build(v)
    except ParameterError as exc:
        msg = str(exc)
    else:
        if v in WRONG_KIND[kind]:
            return "accepted a value of another kind"
        return None  # no bound that far out: checked below to be a free field
    if "\n" in msg:
        return "more than one line"
    if name not in msg:
        return "no field name"
    value = repr(v)
    if value not in msg and f"{value[:20]}..." not in msg:
        return "no value"
    if kind is bool:
        return None if "true or false" in msg else "no 'true or false'"
    if kind is tuple:
        return None if "a list" in msg else "no 'a list'"
    if kind is str:
        if any(rule in msg for rule in CROSS_FIELD.get(name, ())):
            return None
        if f"{name} = {value}: must be a string, a" in msg:
            return None  # a string of a form (an address), described
        if "allowed: " not in msg:  # a free string: the out-of-range probe must pass
            ok = all(_accepted(build, p) for p in OUT_OF_RANGE[str])
            return None if ok and "must be a string" in msg else "no choices"
        choices = msg.rsplit("allowed: ", 1)[1].split(", ")
        bad = [c for c in choices if not _accepted(build, c)]
        return f"listed choices refused: {bad}" if bad else None
    m, low = INTERVAL.search(msg), AT_LEAST.search(msg)
    step = 1 if kind is int else None
    if m:
        lo, hi = float(m[2]), float(m[3])
        eps = step or 1e-6 * max(abs(lo), abs(hi), 1.0)
        cast = int if kind is int else float
        text = m[0]
        for end, closed, out in ((lo, m[1] == "[", lo - eps), (hi, m[4] == "]", hi + eps)):
            inside = end if closed else (end + eps if end == lo else end - eps)
            if not _accepted(build, cast(inside), text):
                return f"{cast(inside)} inside {text} refused"
            if _accepted(build, cast(out), text) and _accepted(build, cast(out)):
                return f"{cast(out)} outside {text} accepted"
        return None
    if low:
        lo = float(low[1])
        if not _accepted(build, lo) or _accepted(build, lo - 1e-6 * max(abs(lo), 1.0)):
            return f"'>= {lo:g}' is not the field's bound"
        return None
    word = "an integer" if kind is int else "a number"
    if all(_accepted(build, p) for p in OUT_OF_RANGE[kind]) and f"must be {word}" in msg:
        return None  # a free number: every value of its kind is allowed
    return "no range"


def test_every_type_and_range_refusal_names_field_value_and_what_is_allowed():
    cases = list(refusal_cases())
    assert len(cases) > 400
    problems = [(name, v, why) for name, v, build, default in cases
                if (why := refusal_problem(name, v, build, default))]
    assert problems == []


@pytest.mark.parametrize(("text", "words"), [
    ("[timing]\nduty_factor = 0.25\n",
     "timing.duty_factor = 0.25 is out of bounds; allowed [0.35, 0.85]"),
    ("[locus]\nswing_shape = 50.0\n",
     "locus.swing_shape = 50.0 is out of bounds; allowed [0.2, 10]"),
    ("ik_limits = 3\n", "ik_limits = 3 must be a string; allowed: refuse, clip"),
    ("planner = [1]\n", "planner = [1] must be a string; allowed: kinematic, zmp"),
    ("[zmp]\nx_genes = [0.5]\n", "zmp.x_genes = [0.5] has 1 values; allowed: a list of 3 to 12"),
])
def test_gait_refusals_use_the_key_the_file_holds(tmp_path, text, words):
    f = tmp_path / "g.toml"
    f.write_text(text)
    with pytest.raises(ParameterError) as exc:
        load_gait(f)
    assert str(exc.value).startswith(f"{f}: ") and words in str(exc.value), exc.value


def test_an_unknown_preset_names_the_field_and_the_file(tmp_path):
    from zmpgait.evolution.config import load_config

    f = tmp_path / "c.toml"
    f.write_text('[run]\npreset = "trott"\n')
    with pytest.raises(ParameterError) as exc:
        load_config(f)
    msg = str(exc.value)
    assert msg.startswith(f"{f}: ") and "run.preset = 'trott' is unknown; allowed: trot, " in msg


def test_infeasible_gaits_are_refused_alike_by_both_planners(tmp_path):
    from typer.testing import CliRunner

    from zmpgait.cli import app

    f = tmp_path / "g.toml"
    far = "[posture]\nfore_x = 110.0\nhind_x = -90.0\nfront_height = 140.0\n"
    for text, words in (('planner = "zmp"\n[locus]\nstep_length = 0.0\n',
                         "the ZMP curve of pair A cannot be fitted"),
                        ('planner = "zmp"\n' + far, "is outside the leg's workspace"),
                        ('planner = "kinematic"\n' + far, "is outside the leg's workspace")):
        f.write_text(text)
        res = CliRunner().invoke(app, ["walk", "--gait", str(f), "--duration", "0.5"])
        assert res.exit_code == 2 and res.output.count("\n") == 1, res.output
        assert res.output.startswith("zmpgait: error: infeasible: ") and words in res.output


# -- every reader of a user's file: FIFOs, damaged traces, any bytes ------------------

def _fifo_readers():
    from zmpgait.evolution.config import load_config
    from zmpgait.experiments.calibrate import CalibrationConfig, read_grid
    from zmpgait.outputs.view import load_trace
    from zmpgait.sim.calibration import load_bands

    return {"gait": load_gait, "config": load_config, "trace": load_trace,
            "calibration": load_bands, "grid": lambda p: read_grid(p, CalibrationConfig())}


@pytest.mark.parametrize("kind", ["gait", "config", "trace", "calibration", "grid"])
def test_a_fifo_given_as_any_input_is_refused_without_blocking(tmp_path, kind):
    from tests.base.test_readers import refused

    fifo = tmp_path / "input"
    os.mkfifo(fifo)
    refused(lambda: _fifo_readers()[kind](fifo), fifo, "is not a regular file (a FIFO)")


def test_view_refuses_damaged_traces_on_one_line(tmp_path, monkeypatch):
    import io
    import zipfile

    import numpy as np
    from typer.testing import CliRunner

    from zmpgait.cli import app

    monkeypatch.delenv("DISPLAY", raising=False)  # the trace is read before the display
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    t = np.arange(5) * 0.008
    good = tmp_path / "good.npz"
    np.savez(good, t=t, qpos=np.zeros((5, 19)))
    head = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        head, {"descr": "<f8", "fortran_order": False, "shape": (10**12, 19)})
    huge = tmp_path / "huge.npz"
    with zipfile.ZipFile(huge, "w") as z:
        z.write(good, "unused")
        buf = io.BytesIO()
        np.save(buf, t)
        z.writestr("t.npy", buf.getvalue())
        z.writestr("qpos.npy", head.getvalue() + b"\0" * 152)
    cut = tmp_path / "cut.npz"
    cut.write_bytes(good.read_bytes()[:300])
    record = tmp_path / "record.npz"
    np.savez(record, t=t, qpos=np.zeros(5, dtype=[("a", float), ("b", int)]))
    fifo = tmp_path / "fifo.npz"
    os.mkfifo(fifo)
    for path, words in ((huge, "claims shape (1000000000000, 19) of float64 (138 TiB)"),
                        (cut, "is not a readable .npz (zip) file"),
                        (record, "array qpos holds [('a', '<f8'), ('b', '<i8')] values"),
                        (fifo, "is not a regular file (a FIFO)")):
        from tests.base.test_readers import within

        res = within(lambda p=path: CliRunner().invoke(app, ["view", "--trace", str(p)]),
                     fifo)
        assert res.exit_code == 2 and res.output.count("\n") == 1, res.output
        assert res.output.startswith(f"zmpgait: error: trace {path}") and words in res.output


GAIT_KEYS = st.sampled_from(["name", "planner", "ik_limits", "posture", "timing", "locus",
                             "zmp", "run", "ga", "trial", "weights", "randomize"])
TOML_VALUES = st.recursive(
    st.booleans() | st.integers(-10**20, 10**20) | st.floats() | st.text(max_size=8),
    lambda c: st.lists(c, max_size=3) | st.dictionaries(
        st.sampled_from(["period", "step_length", "population", "seed", "preset", "x_genes",
                         "duty_factor", "kind", "trials", "fore_shape", "x"]), c, max_size=3),
    max_leaves=6)


@settings(max_examples=60, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.one_of(st.binary(max_size=300),
                      st.dictionaries(GAIT_KEYS, TOML_VALUES, max_size=4).map(
                          lambda d: dumps(d).encode())))
def test_any_bytes_as_a_gait_or_config_file_are_read_or_refused_on_one_line(tmp_path, data):
    from zmpgait.evolution.config import load_config

    f = tmp_path / "in.toml"
    f.write_bytes(data)
    for load in (load_gait, load_config):
        try:
            load(f)
        except ParameterError as exc:
            assert "\n" not in str(exc) and str(f) in str(exc), str(exc)


def test_a_threshold_that_stops_before_the_first_generation_is_refused():
    # inf means no threshold (the default) and no objective limit; -inf would stop at once
    from zmpgait.evolution.config import config_from_dict

    with pytest.raises(ParameterError, match="-inf would stop the run before its first"):
        config_from_dict({"ga": {"fitness_threshold": -math.inf}})
    assert config_from_dict({"ga": {"fitness_threshold": math.inf}}).ga.fitness_threshold == \
        math.inf
    assert config_from_dict({"objective": {"max_frame_loss": math.inf}}).objective.plain


def test_every_out_folder_is_new_empty_or_the_commands_own(tmp_path):
    """experiment, paper, model and calibrate --out: a folder holding someone's files
    is refused before any work, the files unchanged; an input refused leaves no folder
    and no marker behind; an older zmpgait's folder is known by its record."""
    from typer.testing import CliRunner

    from zmpgait.cli import app

    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("mine")
    for args in (["experiment", "learning"], ["paper", "--scale", "smoke"], ["model"],
                 ["calibrate", "--quick"]):
        res = CliRunner().invoke(app, [*args, "--out", str(mine)])
        assert res.exit_code == 2, (args, res.output)
        assert "holds files that are not a zmpgait" in res.output and "notes.txt" in res.output
        assert len(res.output.strip().splitlines()) == 1, res.output
    assert sorted(p.name for p in mine.iterdir()) == ["notes.txt"]
    new = tmp_path / "new"
    res = CliRunner().invoke(app, ["experiment", "learning", "--out", str(new),
                                   "--population", "1"])
    assert res.exit_code == 2 and "population" in res.output, res.output
    assert not new.exists()  # the refused input left nothing
    older = tmp_path / "older"  # an older zmpgait's learning folder: its record, no marker
    older.mkdir()
    strict = '{"genomes": {}, "provenance": {"zmpgait_version": "0.9"}}'
    (older / "learning.json").write_text(strict)
    res = CliRunner().invoke(app, ["experiment", "learning", "--out", str(older),
                                   "--population", "1"])
    assert res.exit_code == 2 and "population" in res.output, res.output  # taken, then refused
