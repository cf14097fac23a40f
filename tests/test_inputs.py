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
from zmpgait.jsonio import dumps as strict_json
from zmpgait.tomlio import MAX_BYTES, dumps, read_toml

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
