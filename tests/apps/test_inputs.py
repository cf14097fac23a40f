"""Hostile input: files that are not TOML text, strings that need escaping,
output that must stay strict JSON; one-line errors, never a hang or a traceback."""

import json
import os
import subprocess
import sys
import tomllib

import pytest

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
